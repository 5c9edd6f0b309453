"""The genetic algorithm: determinism, optimality on small instances, budget handling."""

from __future__ import annotations

import time

import numpy as np
import pytest

import covtsp
from covtsp.generators import clustered_atsp, random_euclidean, random_uniform_atsp, stilt
from covtsp.instance import Instance
from covtsp.solver import StopReason
from covtsp.solvers import _ga_kernels as gk
from covtsp.solvers import _local_search as ls
from covtsp.solvers.held_karp import held_karp
from tests.shared_data import SHARED_TSPLIB
from tests.solvers.data import reference_tours


@pytest.fixture(scope="module", autouse=True)
def _compiled():
    covtsp.registry.get("ga").warmup()


def test_same_seed_and_iterations_give_the_same_tour():
    inst = random_uniform_atsp(60, seed=4)
    a = covtsp.solve(inst, "ga", seed=123, max_iterations=15, bound=False)
    b = covtsp.solve(inst, "ga", seed=123, max_iterations=15, bound=False)
    c = covtsp.solve(inst, "ga", seed=124, max_iterations=15, bound=False, params={"population": 20})
    assert a.tour == b.tour and a.cost == b.cost
    assert a.stop_reason is StopReason.ITERATION_LIMIT and a.iterations == 15
    assert c.ok  # another seed still gives a valid tour (it may or may not be the same)


@pytest.mark.parametrize(
    "make",
    [
        lambda s: random_uniform_atsp(11, seed=s),
        lambda s: clustered_atsp(12, seed=s),
        lambda s: random_euclidean(12, seed=s),
    ],
    ids=["uniform-atsp", "clustered-atsp", "euclidean"],
)
@pytest.mark.parametrize("seed", [1, 2])
def test_finds_the_held_karp_optimum_on_small_instances(make, seed):
    inst = make(seed)
    opt, _ = held_karp(inst.costs)
    r = covtsp.solve(inst, "ga", seed=seed, max_iterations=20, params={"population": 20}, bound=False)
    assert r.cost == pytest.approx(opt)


def test_finds_br17_optimum():
    path = SHARED_TSPLIB / "br17.atsp"
    if not path.is_file():
        pytest.skip(f"br17.atsp not found in {SHARED_TSPLIB}")
    inst = covtsp.read(path)
    r = covtsp.solve(inst, "ga", seed=0, max_iterations=30, bound=True)
    assert r.cost == 39.0


def test_time_limit_is_respected_and_history_is_anytime():
    inst = random_uniform_atsp(150, seed=9)
    t0 = time.perf_counter()
    r = covtsp.solve(inst, "ga", seed=1, time_limit=1.0, bound=False)
    assert time.perf_counter() - t0 < 1.0 + 5.0  # generous sanity bound only
    assert r.stop_reason is StopReason.TIME_LIMIT
    costs = [c for _, c in r.history]
    times = [t for t, _ in r.history]
    assert costs == sorted(costs, reverse=True) and times == sorted(times)
    assert costs[-1] == r.cost


def test_stall_generations_stops_with_no_improvement():
    inst = random_euclidean(20, seed=3)
    r = covtsp.solve(inst, "ga", seed=2, params={"stall_generations": 5}, max_iterations=100, bound=False)
    assert r.stop_reason is StopReason.NO_IMPROVEMENT and r.iterations < 100


def test_initial_tour_is_kept_when_it_is_best():
    inst = random_uniform_atsp(10, seed=6)
    _, opt_tour = held_karp(inst.costs)
    r = covtsp.solve(
        inst,
        "ga",
        seed=0,
        max_iterations=1,
        params={"population": 2, "local_search": False},
        initial_tour=opt_tour,
        bound=False,
    )
    assert r.cost == pytest.approx(held_karp(inst.costs)[0])


def test_ab_cycles_are_the_arcs_where_parents_differ():
    rng = np.random.default_rng(5)
    n = 30
    for _ in range(20):
        sa = np.zeros(n, dtype=np.int64)
        sb = np.zeros(n, dtype=np.int64)
        gk.tour_to_succ(rng.permutation(n), sa)
        gk.tour_to_succ(rng.permutation(n), sb)
        nodes = np.zeros(n, dtype=np.int64)
        ptr = np.zeros(n + 1, dtype=np.int64)
        k = gk.ab_cycles(sa, sb, np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.bool_), nodes, ptr)
        # the A arcs leaving the cycles' nodes are exactly the A arcs missing from B
        in_cycles = [int(u) for u in nodes[: ptr[k]]]
        assert len(in_cycles) == len(set(in_cycles))
        a_only = {(u, int(sa[u])) for u in range(n)} - {(u, int(sb[u])) for u in range(n)}
        assert {(u, int(sa[u])) for u in in_cycles} == a_only
        # and each cycle alternates: u -> sA[u] <- pB[sA[u]] = next u
        pb = np.empty(n, dtype=np.int64)
        pb[sb] = np.arange(n)
        for c in range(k):
            cyc = [int(u) for u in nodes[ptr[c] : ptr[c + 1]]]
            assert all(pb[sa[u]] == cyc[(i + 1) % len(cyc)] for i, u in enumerate(cyc))


def test_eax_offspring_are_tours_built_from_parent_arcs_mostly():
    inst = random_uniform_atsp(40, seed=8)
    c = np.ascontiguousarray(inst.costs)
    nb_out, nb_in = ls.neighbour_lists(c, 8)
    space = ls.SearchSpace(c, nb_out, nb_in, ls.OR_OPT, 3, False, ls.move_eps(c))
    rng = np.random.default_rng(1)
    state = np.array([12345], dtype=np.uint64)
    n = inst.n
    for _ in range(10):
        sa = np.zeros(n, dtype=np.int64)
        sb = np.zeros(n, dtype=np.int64)
        gk.tour_to_succ(rng.permutation(n), sa)
        gk.tour_to_succ(rng.permutation(n), sb)
        cost_a = gk.succ_cost(c, sa)
        work = gk.EaxWork.empty(n)
        cc = gk.eax_crossover(space, sa, cost_a, sb, 10, state, work)
        child = work.child
        if not np.isfinite(cc):
            continue
        tour = np.zeros(n, dtype=np.int64)
        gk.succ_to_tour(child, tour, 0)
        assert sorted(tour) == list(range(n))  # one Hamiltonian cycle: subtours were merged
        assert cc == pytest.approx(gk.succ_cost(c, child))  # the incremental cost is exact


def test_tiny_instances():
    for c in ([[0, 1], [2, 0]], [[0, 1, 5], [5, 0, 1], [1, 5, 0]]):
        inst = Instance("tiny", np.array(c, dtype=float))
        r = covtsp.solve(inst, "ga", seed=0, max_iterations=3, bound=False)
        assert r.cost == pytest.approx(held_karp(inst.costs)[0])


def test_memetic_step_is_lk_on_larger_asymmetric_instances_and_can_be_switched():
    inst = random_uniform_atsp(220, seed=11)
    a = covtsp.solve(inst, "ga", seed=1, max_iterations=2, bound=False)
    b = covtsp.solve(inst, "ga", seed=1, max_iterations=2, bound=False, params={"memetic": "or-opt"})
    small = random_uniform_atsp(50, seed=11)
    c = covtsp.solve(small, "ga", seed=1, max_iterations=2, bound=False)
    d = covtsp.solve(small, "ga", seed=1, max_iterations=2, bound=False, params={"memetic": "lk"})
    sym = covtsp.solve(random_euclidean(30, seed=2), "ga", seed=1, max_iterations=3, bound=False)
    assert "lk memetic step" in a.message and "lk memetic step" in d.message
    assert not any("lk memetic step" in r.message for r in (b, c, sym))
    assert all(r.ok for r in (a, b, c, d, sym))


def test_lk_memetic_step_same_seed_same_tour():
    inst = clustered_atsp(80, seed=3)
    a = covtsp.solve(inst, "ga", seed=5, max_iterations=8, bound=False, params={"memetic": "lk"})
    b = covtsp.solve(inst, "ga", seed=5, max_iterations=8, bound=False, params={"memetic": "lk"})
    assert a.tour == b.tour and a.iterations == 8


def test_default_budget_stops_small_instances_when_they_stall():
    inst = random_uniform_atsp(40, seed=7)
    r = covtsp.solve(inst, "ga", seed=1, bound=False)  # the harness's default budget
    assert r.time_limit == covtsp.solver.DEFAULT_TIME_LIMIT
    assert r.stop_reason in (StopReason.NO_IMPROVEMENT, StopReason.COMPLETED)
    # max(20, n // 10) = 20 generations without gain after the last gain
    assert r.iterations <= 20 + len(r.history) * 20
    opt, _ = held_karp(random_uniform_atsp(12, seed=7).costs)
    small = covtsp.solve(random_uniform_atsp(12, seed=7), "ga", seed=1, bound=False)
    assert small.cost == pytest.approx(opt) and small.stop_reason is not StopReason.TIME_LIMIT


def test_explicit_budgets_still_hold():
    inst = random_uniform_atsp(40, seed=7)
    r = covtsp.solve(inst, "ga", seed=1, bound=False, max_iterations=60, time_limit=60.0)
    if r.lower_bound is not None and r.cost <= r.lower_bound:
        pytest.skip("the assignment bound is the optimum here: the run ends when it meets it")
    assert r.stop_reason is StopReason.ITERATION_LIMIT and r.iterations == 60
    t = covtsp.solve(inst, "ga", seed=1, bound=False, time_limit=0.5)
    assert t.stop_reason is StopReason.TIME_LIMIT


def test_run_ends_when_the_best_tour_meets_the_assignment_bound():
    # a matrix whose optimal assignment is a single tour (arc i -> i+1 cheap): bound = optimum
    n = 30
    rng = np.random.default_rng(3)
    c = rng.integers(50, 100, size=(n, n)).astype(float)
    for i in range(n):
        c[i, (i + 1) % n] = 1.0
    np.fill_diagonal(c, 0.0)
    r = covtsp.solve(Instance("ring", c), "ga", seed=1, bound=False, time_limit=30.0, max_iterations=500)
    assert r.cost == n and r.lower_bound == n
    assert r.stop_reason is StopReason.COMPLETED and r.iterations == 0


def _patched_is_one_tour_at_its_cost(c: np.ndarray, nb_out: np.ndarray, nb_in: np.ndarray) -> None:
    """Patch the assignment's cycles over these lists: one tour, at the cost patch_cycles states."""
    from covtsp.assignment import solve_assignment

    n = c.shape[0]
    succ = np.array(solve_assignment(c).cols, dtype=np.int64)
    before = gk.succ_cost(c, succ)
    delta = gk.patch_cycles(c, succ, nb_out, nb_in, gk.SubtourWork.empty(n), False)
    tour = np.zeros(n, dtype=np.int64)
    gk.succ_to_tour(succ, tour, 0)
    assert sorted(tour) == list(range(n))
    assert gk.succ_cost(c, succ) == pytest.approx(before + delta)


def test_patching_joins_the_assignment_cycles_into_one_tour_at_the_stated_cost():
    for seed in range(5):
        c = np.ascontiguousarray(random_uniform_atsp(60, seed=seed).costs)
        _patched_is_one_tour_at_its_cost(c, *ls.neighbour_lists(c, 6))


@pytest.mark.parametrize("init", ["nn", "patch"])
def test_both_initial_populations_reach_the_optimum_on_small_instances(init):
    inst = random_uniform_atsp(12, seed=4)
    opt, _ = held_karp(inst.costs)
    r = covtsp.solve(
        inst, "ga", seed=3, max_iterations=20, params={"init": init, "population": 20}, bound=False
    )
    assert r.cost == pytest.approx(opt)


def test_lk_and_patched_population_same_seed_same_tour():
    inst = random_uniform_atsp(230, seed=8)  # n >= 200: lk step and patched population by default
    a = covtsp.solve(inst, "ga", seed=9, max_iterations=3, time_limit=60.0, bound=False)
    b = covtsp.solve(inst, "ga", seed=9, max_iterations=3, time_limit=60.0, bound=False)
    assert "lk memetic step" in a.message
    assert a.tour == b.tour
    assert a.stop_reason in (StopReason.ITERATION_LIMIT, StopReason.COMPLETED)


_GA_REFERENCE = [c for c in reference_tours.load() if c["solver"] == "ga"]


@pytest.mark.parametrize(
    "case",
    _GA_REFERENCE,
    ids=[
        f"{c['instance']}-{'-'.join(f'{k}={v}' for k, v in c['params'].items()) or 'default'}"
        for c in _GA_REFERENCE
    ],
)
def test_same_seed_and_iterations_give_the_recorded_tour(case):
    """The tour, cost, generation count and message equal those recorded in
    tests/solvers/data/reference_tours.json from the code before the kernels took typed
    workspaces (issue 16 item 4): same seed and max_iterations, same tour. The cases cover
    symmetric and asymmetric instances with n = 12, 60 and 250, both memetic steps (or-opt
    and lk), no local search, restarts, nearest-neighbour and patched populations, a given
    start tour and a run without mutation. Re-record only for a deliberate change of the
    algorithm (see tests/solvers/data/reference_tours.py)."""
    r = reference_tours.solve_case(case)
    assert list(r.tour) == case["tour"]
    assert r.cost == case["cost"]
    assert (r.iterations, r.message) == (case["iterations"], case["message"])


def test_the_generation_kernels_have_one_numba_type_for_both_memetic_steps():
    """The or-opt step hands the kernels a stand-in lk space of the lk step's numba type
    (read-only duals included), so warmup (both steps, symmetric and asymmetric) compiles
    the kernels the driver calls once, not once per step."""
    for memetic in ("or-opt", "lk"):
        covtsp.solve(
            random_uniform_atsp(20, seed=1), "ga", seed=0, max_iterations=3, params={"memetic": memetic}
        )
    assert len(gk.generation.signatures) == 1
    assert len(gk.mutate_population.signatures) == 1


def test_patching_reads_the_in_lists_to_their_own_length():
    """The out-lists may be longer than the in-lists (ga patches with lk's ``lk_candidates``
    reduced-cost arcs out and the local search's ``neighbours`` arcs in; ``lk_candidates=12``
    crashed the run by reading past the in-lists): still one tour at the stated cost."""
    for seed in range(4):
        c = np.ascontiguousarray(random_uniform_atsp(80, seed=seed).costs)
        _patched_is_one_tour_at_its_cost(c, ls.neighbour_lists(c, 12)[0], ls.neighbour_lists(c, 2)[1])
    r = covtsp.solve(
        stilt(220, seed=1), "ga", seed=1, max_iterations=2, bound=False, params={"lk_candidates": 12}
    )
    assert r.ok and "lk memetic step" in r.message


def _asymmetric_steps(inst):
    """ga's asymmetric lk memetic step three ways: lk alone, lk + or-opt / or-3opt, and
    lk + or-opt / or-3opt + the re-costed 2-opt moves (the default up to
    ASYM_POLISH_UP_TO nodes), with the same candidates and spaces as ga builds them."""
    from covtsp.context import assignment_of
    from covtsp.instance import read_only
    from covtsp.solvers._lk_kernels import ChainSpace
    from covtsp.solvers.lk import reduced_cost_candidates

    costs = np.ascontiguousarray(inst.costs)
    nb_out, nb_in = ls.neighbour_lists(costs, 10, symmetric=False)
    orm = ls.OR_OPT | ls.OR_3OPT
    search = ls.SearchSpace(costs, nb_out, nb_in, orm, 3, False, ls.move_eps(costs))
    du, dv, cand, _ = reduced_cost_candidates(assignment_of(inst), 8)
    chain = ChainSpace(costs, read_only(du), read_only(dv), cand, search.eps, 10)
    lk_only = gk.Memetic(True, search, chain, 5, 3, False, False, 1)
    or_polish = lk_only._replace(polish=True)
    full = or_polish._replace(search=search._replace(moves=orm | ls.TWO_OPT))
    return costs, (lk_only, or_polish, full)


def test_asymmetric_lk_step_polish_reverses_paths_where_that_pays():
    """On stilt (sup norm: symmetric wherever the horizontal move decides) the 2-opt moves
    of the polish, re-costed in the reversed direction, take lk's local optima lower than
    the reversal-free or-moves can; every returned cost is the tour's cost."""
    inst = stilt(300, seed=3)
    costs, steps = _asymmetric_steps(inst)
    n = inst.n
    work = gk.MemeticWork.empty(n, 10)
    rng_state = np.array([12345], dtype=np.uint64)
    lower_by_two_opt = 0
    for _ in range(6):
        start = np.zeros(n, dtype=np.int64)
        gk.tour_to_succ(np.arange(n), start)
        for _ in range(40):
            gk.double_bridge(start, rng_state, work.tour)
        found = []
        for m in steps:
            succ = start.copy()
            cost = gk.memetic_step(m, succ, start, True, work)
            tour = np.zeros(n, dtype=np.int64)
            gk.succ_to_tour(succ, tour, 0)
            assert sorted(tour) == list(range(n))
            assert cost == pytest.approx(gk.succ_cost(costs, succ))
            found.append(cost)
        lk_alone, with_or, with_two_opt = found
        # each polish starts from lk's tour (lk is deterministic) and only improves it
        assert with_or <= lk_alone and with_two_opt <= lk_alone
        lower_by_two_opt += with_two_opt < with_or
    assert lower_by_two_opt >= 4
