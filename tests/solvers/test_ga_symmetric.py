"""ga on symmetric costs: alpha-nearness candidates, the lk memetic step priced by the
Held-Karp penalties (with the or-opt / 2-opt polish), and the TSPLIB optima."""

from __future__ import annotations

import csv

import numpy as np
import pytest

import covtsp
from covtsp import generators
from covtsp.bounds import held_karp_ascent
from covtsp.instance import read_only
from covtsp.solvers import _ga_kernels as gk
from covtsp.solvers import _local_search as ls
from covtsp.solvers._candidates import alpha_candidates, by_cost
from covtsp.solvers._lk_kernels import ChainSpace
from covtsp.solvers.held_karp import held_karp
from covtsp.tour import tour_cost
from tests.shared_data import SHARED_TSPLIB


@pytest.fixture(scope="module", autouse=True)
def _compiled():
    covtsp.registry.get("ga").warmup()


def _one_tree_cost(d: np.ndarray) -> float:
    """Minimum 1-tree by brute force (Kruskal on nodes 1..n-1, two cheapest edges at 0)."""
    n = d.shape[0]
    root = list(range(n))

    def find(x: int) -> int:
        while root[x] != x:
            x = root[x]
        return x

    total = 0.0
    edges = sorted((d[u, v], u, v) for u in range(1, n) for v in range(u + 1, n))
    for w, i, j in edges:
        a, b = find(i), find(j)
        if a != b:
            root[a] = b
            total += w
    return total + sum(sorted(d[0, 1:])[:2])


def _symmetric(rng: np.random.Generator, n: int, high: int) -> np.ndarray:
    c = rng.integers(0, high, (n, n)).astype(float)
    c = c + c.T
    np.fill_diagonal(c, 0.0)
    return read_only(c)  # as an Instance's (numba compiles a writable twin of every kernel apart)


@pytest.mark.parametrize("seed", range(12))
def test_alpha_is_the_cost_of_the_one_tree_forced_to_hold_the_edge(seed):
    """alpha(i, j) = (minimum 1-tree containing (i, j)) - (minimum 1-tree), both under the
    penalised costs c[i, j] + pi[i] + pi[j], for every edge of small instances (ties
    included: integer costs from a small range)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 13))
    c = _symmetric(rng, n, 12 if seed % 2 else 1000)
    pi = rng.integers(-6, 6, n).astype(float)
    d = c + pi[:, None] + pi[None, :]
    base = _one_tree_cost(d)
    cand, alpha = alpha_candidates(c, pi, n - 1)
    big = 1e6
    for i in range(n):
        assert sorted(cand[i]) == [j for j in range(n) if j != i]
        for q in range(n - 1):
            j = cand[i, q]
            forced = d.copy()
            forced[i, j] -= big  # the cheapest edge by far: every minimum 1-tree takes it
            forced[j, i] -= big
            assert alpha[i, q] == pytest.approx(_one_tree_cost(forced) + big - base, abs=1e-6)
        assert list(alpha[i]) == sorted(alpha[i])  # rows in alpha order


def test_short_lists_are_the_alpha_nearest_and_by_cost_reorders_them():
    rng = np.random.default_rng(5)
    c = _symmetric(rng, 30, 100)
    pi = rng.normal(size=30)
    full, alpha_full = alpha_candidates(c, pi, 29)
    short, alpha_short = alpha_candidates(c, pi, 6)
    assert (short == full[:, :6]).all() and (alpha_short == alpha_full[:, :6]).all()
    cheap = by_cost(c, short)
    for i in range(30):
        assert sorted(cheap[i]) == sorted(short[i])
        assert list(c[i, cheap[i]]) == sorted(c[i, cheap[i]])


@pytest.mark.parametrize("family", ["random_euclidean", "tsmat", "smat"])
def test_alpha_lists_hold_nearly_every_optimal_edge(family):
    """Soft property, measured: the share of optimal-tour edges (n = 12, 20 instances) that
    are among the 5 alpha-nearest neighbours of one of their ends, under converged
    Held-Karp penalties. Measured: random_euclidean 1.0, tsmat 0.996, smat 1.0; the 5
    cheapest neighbours: 0.988, 0.933, 0.996. Asserted: >= 0.98 and never below the
    cheapest neighbours' share."""
    held = near = total = 0
    for seed in range(20):
        c = np.asarray(getattr(generators, family)(12, seed).costs, dtype=float)
        tour = list(held_karp(c)[1])
        cand, _ = alpha_candidates(c, held_karp_ascent(c).penalties, 5)
        nearest, _ = ls.neighbour_lists(c, 5)
        for a, b in zip(tour, tour[1:] + tour[:1], strict=True):
            total += 1
            held += b in cand[a] or a in cand[b]
            near += b in nearest[a] or a in nearest[b]
    assert held / total >= 0.98
    assert held >= near


def _symmetric_step(c: np.ndarray, lk2: bool = True) -> tuple[gk.Memetic, gk.MemeticWork]:
    """ga's symmetric memetic step: lk on the alpha lists (the 2-opt chains when ``lk2``,
    else the reversal-free ones priced by the penalties), then the or-opt / or-3opt / 2-opt
    search on the same lists by cost."""
    pi = held_karp_ascent(c, max_iter=100).penalties
    cand, _ = alpha_candidates(c, pi, 6)
    nbr = by_cost(c, cand)
    eps = ls.move_eps(c)
    moves = ls.OR_OPT | ls.OR_3OPT | ls.TWO_OPT
    search = ls.SearchSpace(c, nbr, nbr, moves, 3, True, eps)
    prices = -pi
    prices.flags.writeable = False
    chain = ChainSpace(c, prices, prices, cand, eps, 10)
    work = gk.MemeticWork.empty(c.shape[0], 10, 10, cand.shape[1])
    return gk.Memetic(True, search, chain, 5, 3, True, lk2, 10), work


@pytest.mark.parametrize("lk2", [True, False])
@pytest.mark.parametrize("family,seed", [("random_euclidean", 1), ("tsmat", 2), ("smat", 3)])
def test_symmetric_lk_step_never_worsens_and_keeps_one_tour(family, seed, lk2):
    c = np.ascontiguousarray(getattr(generators, family)(80, seed).costs, dtype=float)
    m, w = _symmetric_step(c, lk2)
    rng = np.random.default_rng(seed)
    state = np.array([12345 + seed], dtype=np.uint64)
    tour = np.zeros(80, dtype=np.int64)
    for trial in range(6):
        start = rng.permutation(80).astype(np.int64)
        succ = np.zeros(80, dtype=np.int64)
        gk.tour_to_succ(start, succ)
        parent = succ.copy()
        if trial % 2:  # from a kicked local optimum, searched from the changed arcs only
            gk.memetic_step(m, succ, parent, True, w)
            parent = succ.copy()
            gk.double_bridge(succ, state, tour)
            full = False
        else:
            full = True
        before = gk.succ_cost(c, succ)
        after = gk.memetic_step(m, succ, parent, full, w)
        gk.succ_to_tour(succ, tour, 0)
        assert sorted(tour) == list(range(80))  # one Hamiltonian cycle
        assert after == pytest.approx(tour_cost(c, tour))
        assert after <= before + 1e-9


def _lk2(c: np.ndarray, cand: np.ndarray, tour: np.ndarray, depth: int = 10, moves: int = 3) -> float:
    """The 2-opt Lin-Kernighan chains on ``cand`` from every node of ``tour`` (in place);
    their gain."""
    from covtsp.solvers._lk2_kernels import Lk2Work, lk2_run

    sw = ls.SearchWork.empty(c.shape[0])
    ls.fill_pos(tour, sw.pos)
    ls.queue_nodes(tour.copy(), sw.queue, sw.inq, sw.qs)
    work = Lk2Work.empty(depth, cand.shape[1])
    return lk2_run(c, cand, tour, sw, work, depth, 5, 3, 1e-7, moves)


@pytest.mark.parametrize("moves", [2, 3])
@pytest.mark.parametrize("family", ["smat", "tsmat", "random_euclidean"])
def test_lk2_chains_gain_what_they_say_and_beat_two_opt_or_opt(family, moves):
    """The Lin-Kernighan chains (2-opt steps, or 2-opt and 3-opt steps) keep one tour,
    their reported gain is the exact cost change, and from the same random tours they end
    below the local optima of the or-opt / or-3opt / 2-opt search on the same candidate
    lists (the reason ga uses them on symmetric costs)."""
    n = 150
    c = np.ascontiguousarray(getattr(generators, family)(n, 7).costs, dtype=float)
    cand, _ = alpha_candidates(c, held_karp_ascent(c, max_iter=100).penalties, 5)
    moves = ls.OR_OPT | ls.OR_3OPT | ls.TWO_OPT
    search = ls.SearchSpace(c, by_cost(c, cand), by_cost(c, cand), moves, 3, True, ls.move_eps(c))
    work = gk.MemeticWork.empty(n, 1)
    rng = np.random.default_rng(8)
    lk2_total = ls_total = 0.0
    for _ in range(6):
        start = rng.permutation(n).astype(np.int64)
        tour = start.copy()
        gain = _lk2(c, cand, tour, moves=moves)
        assert sorted(tour) == list(range(n))
        assert tour_cost(c, start) - tour_cost(c, tour) == pytest.approx(gain)
        lk2_total += tour_cost(c, tour)
        succ = np.zeros(n, dtype=np.int64)
        gk.tour_to_succ(start, succ)
        ls_total += gk.improve_succ(search, succ, succ.copy(), True, work)
    assert lk2_total < ls_total


@pytest.mark.parametrize("family,n", [("smat", 200), ("tsmat", 200), ("smat", 31)])
def test_lk2_three_opt_steps_reach_deeper_optima(family, n):
    """With the sequential 3-opt steps the chains end, from the same random tours, below
    the 2-opt-step chains (summed over the tours; on uniform random matrices the 2-opt
    steps alone stop far above the optimum), and each chain gains what it says."""
    c = np.ascontiguousarray(getattr(generators, family)(n, 11).costs, dtype=float)
    cand, _ = alpha_candidates(c, held_karp_ascent(c, max_iter=100).penalties, 5)
    rng = np.random.default_rng(12)
    totals = {2: 0.0, 3: 0.0}
    for _ in range(5):
        start = rng.permutation(n).astype(np.int64)
        for moves in (2, 3):
            tour = start.copy()
            gain = _lk2(c, cand, tour, moves=moves)
            assert tour_cost(c, start) - tour_cost(c, tour) == pytest.approx(gain)
            assert sorted(tour) == list(range(n))
            totals[moves] += tour_cost(c, tour)
    assert totals[3] < totals[2]


def test_symmetric_merging_takes_the_cheapest_of_both_reconnections():
    """Two cycles joined with full neighbour lists: the change is the cheapest over every
    pair of arcs of both reconnections, (a -> b1, b -> a1) and, walking one cycle
    backwards, (a, b) + (a1, b1); the directed merge (asymmetric costs) only the first."""
    rng = np.random.default_rng(3)
    for trial in range(20):
        n = int(rng.integers(6, 14))
        c = _symmetric(rng, n, 1000)
        cut = int(rng.integers(3, n - 2))
        perm = rng.permutation(n)
        succ = np.zeros(n, dtype=np.int64)
        for part in (perm[:cut], perm[cut:]):
            for i, v in enumerate(part):
                succ[v] = part[(i + 1) % len(part)]
        full = np.array([[j for j in np.argsort(c[i], kind="stable") if j != i] for i in range(n)])
        u, v = perm[:cut], perm[cut:]
        directed = min(c[a, succ[b]] + c[b, succ[a]] - c[a, succ[a]] - c[b, succ[b]] for a in u for b in v)
        flipped = min(c[a, b] + c[succ[a], succ[b]] - c[a, succ[a]] - c[b, succ[b]] for a in u for b in v)
        for sym, want in ((False, directed), (True, min(directed, flipped))):
            s = succ.copy()
            delta = gk.patch_cycles(c, s, full, full, gk.SubtourWork.empty(n), sym)
            tour = np.zeros(n, dtype=np.int64)
            gk.succ_to_tour(s, tour, 0)
            assert sorted(tour) == list(range(n)), trial
            assert delta == pytest.approx(want)
            assert gk.succ_cost(c, s) == pytest.approx(gk.succ_cost(c, succ) + delta)


def test_symmetric_runs_use_the_lk_step_and_are_deterministic():
    inst = generators.tsmat(220, 4)
    a = covtsp.solve(inst, "ga", seed=3, max_iterations=3, bound=False)
    b = covtsp.solve(inst, "ga", seed=3, max_iterations=3, bound=False)
    old = {"memetic": "or-opt", "candidates": "nearest"}
    c = covtsp.solve(inst, "ga", seed=3, max_iterations=3, params=old)
    # the patched assignment exists on asymmetric costs only: nearest neighbour instead
    d = covtsp.solve(inst, "ga", seed=3, max_iterations=2, bound=False, params={"init": "patch"})
    assert "lk memetic step" in a.message and "lk memetic step" not in c.message
    assert a.tour == b.tour and a.ok and c.ok and d.ok


def _tsp_optima() -> dict[str, int]:
    path = SHARED_TSPLIB / "OPTIMA.csv"
    if not path.exists():
        return {}
    with path.open() as f:
        return {r["name"]: int(r["optimum"]) for r in csv.DictReader(f) if r["type"] == "TSP"}


@pytest.mark.parametrize("name", ["eil51", "berlin52", "kroA100", "a280"])
def test_ga_reaches_the_symmetric_tsplib_optima(name):
    """The symmetric TSPLIB files of ../shared/tsplib at their proven optima, with the
    harness's Held-Karp bound (its penalties give the alpha lists) and a certified tour."""
    optima = _tsp_optima()
    if name not in optima:
        pytest.skip("../shared/tsplib not present")
    from covtsp import tsplib

    inst = tsplib.read(SHARED_TSPLIB / f"{name}.tsp")
    r = covtsp.solve(inst, "ga", seed=1, max_iterations=60, bound="held-karp", bound_time=5.0)
    assert r.ok and r.cost == optima[name]
    assert r.lower_bound is not None and r.lower_bound <= r.cost


def test_lk2_tentative_tours_follow_the_array_tour():
    """The chains' tentative tours (a list of segments of the array tour) give, after any
    sequence of 2-opt moves, the same tour as the moves made on the array: every node has
    the same two neighbours, and the tentative offsets run along it (the tentative tour
    may be the array tour read backwards or rotated)."""
    from covtsp.solvers import _lk2_kernels as k

    rng = np.random.default_rng(21)
    for n in (9, 40, 301):
        tour = rng.permutation(n).astype(np.int64)
        pos = np.empty(n, dtype=np.int64)
        ls.fill_pos(tour, pos)
        base = tour.copy()
        w = k.Lk2Work.empty(10, 5)
        w.sn[1], w.slo[1, 0], w.shi[1, 0], w.srev[1, 0], w.soff[1, 0] = 1, 0, n - 1, 0, 0
        arr, arr_pos = tour.copy(), pos.copy()
        for move in range(25):  # up to 25 moves: 51 segments of the 68 the work holds
            t1, t4 = (int(v) for v in rng.choice(n, 2, replace=False))
            t2, t3 = k._vnext(w, tour, pos, 1, t1, 1), k._vnext(w, tour, pos, 1, t4, 1)
            if t4 == t2 or t3 == t1:
                continue
            k._step_moves(tour, pos, w, 1, t1, t2, t3, t4, -1, -1, 0)
            k._step_moves(arr, arr_pos, w, -1, t1, t2, t3, t4, -1, -1, 0)
            assert (tour == base).all(), "the tentative moves leave the array tour alone"
            assert w.sn[1] <= 2 * move + 3
            for v in range(n):
                nxt, prv = arr[(arr_pos[v] + 1) % n], arr[(arr_pos[v] - 1) % n]
                got = {k._vnext(w, tour, pos, 1, v, 1), k._vnext(w, tour, pos, 1, v, -1)}
                assert got == {nxt, prv}
                after = k._vnext(w, tour, pos, 1, v, 1)
                assert k._vpos(w, pos, 1, after) == (k._vpos(w, pos, 1, v) + 1) % n
            assert sorted(k._vpos(w, pos, 1, v) for v in range(n)) == list(range(n))
