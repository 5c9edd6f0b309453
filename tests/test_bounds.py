"""Lower bounds: the Held-Karp bounds (1-tree and 1-arborescence) are valid and tight, anytime
under a budget, and instance_bound routes by symmetry."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.sparse.csgraph import minimum_spanning_tree

from covtsp import bounds
from covtsp.generators import random_euclidean, random_uniform_atsp
from covtsp.instance import Instance, read_only
from covtsp.solvers.held_karp import held_karp
from tests.solvers.conftest import brute_force


def _symmetric(n: int, seed: int, kind: str) -> np.ndarray:
    rng = np.random.default_rng(seed)
    if kind == "int":
        c = rng.integers(1, 100, size=(n, n)).astype(float)
    elif kind == "float":
        c = rng.random((n, n)) * 1e-3
    elif kind == "ties":
        c = rng.integers(0, 3, size=(n, n)).astype(float)
    else:  # euclidean, float
        xy = rng.random((n, 2)) * 100
        c = np.sqrt(((xy[:, None, :] - xy[None, :, :]) ** 2).sum(-1))
        return c
    c = np.triu(c, 1)
    return c + c.T


def _plain_one_tree(c: np.ndarray) -> float:
    """The 1-tree at zero penalties, independently: scipy's MST of nodes 1.. + two cheapest at 0."""
    sub = c[1:, 1:].copy()
    # scipy reads 0 as "no edge": shift every edge by a constant and take it off again
    shift = float(np.abs(c).max()) + 1.0
    mst = minimum_spanning_tree(sub + shift).sum() - shift * (c.shape[0] - 2)
    return float(mst + np.sort(c[0, 1:])[:2].sum())


@pytest.mark.parametrize("kind", ["int", "float", "ties", "euclid"])
@pytest.mark.parametrize("seed", range(6))
def test_held_karp_bound_is_valid_against_brute_force(kind: str, seed: int) -> None:
    n = 4 + seed % 5  # 4..8
    c = _symmetric(n, seed, kind)
    opt = brute_force(c)
    b = bounds.held_karp_bound(c)
    assert b <= opt, (b, opt)
    # never below the plain 1-tree it starts from (minus the float safety margin)
    assert b >= _plain_one_tree(c) - 1e-9 * max(1.0, abs(opt)) - (1.0 if kind in ("int", "ties") else 0.0)


@pytest.mark.parametrize("seed", range(4))
def test_held_karp_bound_is_valid_and_close_against_the_held_karp_solver(seed: int) -> None:
    c = _symmetric(12, 100 + seed, "euclid")
    opt = held_karp(c, 0)[0]
    b = bounds.held_karp_bound(c)
    assert b <= opt
    # the 1-tree bound is close on small Euclidean instances (a few percent at most)
    assert b >= 0.9 * opt


def test_held_karp_bound_is_the_optimum_when_the_one_tree_becomes_a_tour() -> None:
    # a ring: the cheapest 1-tree is the ring tour itself (cost n), which is optimal
    n = 9
    c = np.full((n, n), 5.0)
    for i in range(n):
        c[i, (i + 1) % n] = c[(i + 1) % n, i] = 1.0
    np.fill_diagonal(c, 0.0)
    assert bounds.held_karp_bound(c) == 9.0


def test_held_karp_bound_is_far_tighter_than_the_assignment_bound_on_euclidean_costs() -> None:
    inst = random_euclidean(150, seed=3)
    hk = bounds.held_karp_bound(inst.costs)
    ap = bounds.assignment_bound(inst.costs)
    tour = bounds._upper_estimate(inst.costs, bounds._check_matrix(inst.costs, "t", 8)[1])[0]
    assert ap < hk <= tour
    assert (tour - hk) / tour < 0.05  # a 2-opt tour is a few percent above optimal


def test_more_iterations_never_give_a_weaker_bound_than_the_first() -> None:
    c = random_euclidean(60, seed=1).costs
    one = bounds.held_karp_bound(c, max_iter=1)
    assert one == pytest.approx(np.ceil(_plain_one_tree(c) - 1e-6), abs=1.0)
    assert bounds.held_karp_bound(c) >= one


@pytest.mark.parametrize(
    "bad", [np.zeros((2, 2)), np.zeros((3, 4)), np.array([[0, np.inf, 1], [1, 0, 1], [1, 1, 0]])]
)
def test_held_karp_bound_rejects_bad_matrices(bad: np.ndarray) -> None:
    with pytest.raises(ValueError):
        bounds.held_karp_bound(bad)


def test_bound_kind_and_instance_bound_route_by_symmetry() -> None:
    sym = random_euclidean(20, seed=2)
    asym = random_uniform_atsp(20, seed=2)
    two = Instance("two", np.array([[0.0, 1.0], [1.0, 0.0]]))
    assert bounds.bound_kind(sym) == "held-karp"
    assert bounds.bound_kind(asym) == "assignment"
    assert bounds.bound_kind(two) == "assignment"
    lb = bounds.instance_bound(sym)
    assert lb.kind == "held-karp" and lb.value == bounds.held_karp_bound(sym.costs)
    lb = bounds.instance_bound(asym, kind="assignment")
    assert lb.kind == "assignment" and lb.value == bounds.assignment_bound(asym.costs)
    assert bounds.instance_bound(sym, kind="assignment").kind == "assignment"
    assert bounds.instance_bound(two) == bounds.LowerBound(2.0, "assignment")
    assert bounds.instance_bound(two, kind="held-karp").kind == "assignment"


# ---------------------------------------------------------------- budget and the sparse path


def test_an_iteration_cap_cuts_the_ascent_short_with_a_valid_bound() -> None:
    c = random_euclidean(80, seed=4).costs
    short = bounds.held_karp_ascent(c, max_iter=3)
    full = bounds.held_karp_ascent(c)
    assert short.cut_short and not full.cut_short
    assert short.iterations == 3
    assert short.value <= full.value


def test_a_time_budget_returns_a_bound_and_refuses_nonsense() -> None:
    c = random_euclidean(60, seed=5).costs
    lb = bounds.held_karp_ascent(c, time_budget=30.0)
    assert lb.value == bounds.held_karp_ascent(c).value  # converges long before 30 s
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="time_budget"):
            bounds.held_karp_ascent(c, time_budget=bad)


def _sparse(monkeypatch: pytest.MonkeyPatch, candidates: int) -> None:
    monkeypatch.setattr(bounds, "_DENSE_MAX_N", 3)
    monkeypatch.setattr(bounds, "_CANDIDATES", candidates)


@pytest.mark.parametrize("kind", ["int", "float", "ties", "euclid"])
@pytest.mark.parametrize("seed", range(5))
def test_the_sparse_path_is_valid_even_on_a_thin_candidate_graph(
    monkeypatch: pytest.MonkeyPatch, kind: str, seed: int
) -> None:
    # two candidates a node: the candidate graph misses edges the optimum needs, the
    # dense evaluation still makes the bound valid
    _sparse(monkeypatch, 2)
    n = 5 + seed % 4
    c = _symmetric(n, 40 + seed, kind)
    assert bounds.held_karp_bound(c) <= brute_force(c) + 1e-9


def test_the_sparse_path_returns_the_dense_one_tree_at_its_penalties(monkeypatch: pytest.MonkeyPatch) -> None:
    _sparse(monkeypatch, 8)
    c = random_euclidean(300, seed=7, rounding="none").costs
    sparse = bounds.held_karp_ascent(c)
    w, _ = bounds._dense_w(c, sparse.penalties)
    assert sparse.value == bounds._safe(w, 300, float(c.max()), sparse.penalties, False)
    monkeypatch.undo()
    dense = bounds.held_karp_ascent(c)
    # both valid; the sparse steps reach nearly the same bound
    assert abs(sparse.value - dense.value) <= 0.002 * dense.value


def test_held_karp_reads_the_matrix_in_place() -> None:
    inst = random_euclidean(40, seed=8)
    c, _, big, integral = bounds._check_matrix(inst.costs, "t", 4)
    assert c is inst.costs and integral and big == float(inst.costs.max())


# ---------------------------------------------------------------- the asymmetric bound


def _asym(n: int, seed: int, kind: str) -> np.ndarray:
    rng = np.random.default_rng(seed)
    if kind == "int":
        c = rng.integers(1, 100, size=(n, n)).astype(float)
    elif kind == "ties":
        c = rng.integers(0, 3, size=(n, n)).astype(float)
    else:
        c = rng.random((n, n)) * 10.0
    np.fill_diagonal(c, 0.0)
    return c


def _arborescence_brute_force(c: np.ndarray) -> float:
    n = c.shape[0]
    best = np.inf
    for preds in itertools.product(range(n), repeat=n - 1):
        p = (-1, *preds)
        if any(p[v] == v for v in range(1, n)):
            continue
        ok = True
        for v in range(1, n):
            seen, x = set(), v
            while x != 0 and x not in seen:
                seen.add(x)
                x = p[x]
            ok = ok and x == 0
        if ok:
            best = min(best, sum(c[p[v], v] for v in range(1, n)))
    return float(best + min(c[x, 0] for x in range(1, n)))


@pytest.mark.parametrize("seed", range(40))
def test_the_arborescence_kernel_is_the_minimum_1_arborescence(seed: int) -> None:
    from covtsp import _arborescence_kernels as ak

    rng = np.random.default_rng(seed)
    n = 2 + seed % 5
    c = _asym(n, seed, ["int", "ties", "float"][seed % 3])
    a = rng.normal(size=n) if seed % 2 else np.zeros(n)
    b = rng.normal(size=n) if seed % 4 == 1 else np.zeros(n)
    pred = np.empty(n, dtype=np.int64)
    got = ak.arborescence(
        read_only(np.ascontiguousarray(c.T)), a, b, np.empty((n, n)), np.empty((n, n), dtype=np.int32), pred
    )
    penalised = c + a[:, None] + b[None, :]
    assert got == pytest.approx(_arborescence_brute_force(penalised), abs=1e-9)
    # pred is a 1-arborescence of that length: every node reaches the root
    assert got == pytest.approx(sum(penalised[pred[y], y] for y in range(n)), abs=1e-9)
    for v in range(1, n):
        seen, x = set(), v
        while x != 0 and x not in seen:
            seen.add(x)
            x = int(pred[x])
        assert x == 0


def _dfj_lp(c: np.ndarray) -> float:
    """The DFJ LP by enumerating every subtour cut (n <= 9)."""
    n = c.shape[0]
    arcs = [(i, j) for i in range(n) for j in range(n) if i != j]
    eq = np.zeros((2 * n, len(arcs)))
    for k, (i, j) in enumerate(arcs):
        eq[i, k] = eq[n + j, k] = 1.0
    cuts = []
    for size in range(1, n - 1):
        for rest in itertools.combinations(range(1, n), size):
            s = {0, *rest}
            cuts.append([-1.0 if i in s and j not in s else 0.0 for i, j in arcs])
    res = linprog(
        [c[i, j] for i, j in arcs],
        A_ub=np.array(cuts),
        b_ub=-np.ones(len(cuts)),
        A_eq=eq,
        b_eq=np.ones(2 * n),
    )
    assert res.status == 0
    return float(res.fun)


@pytest.mark.parametrize("kind", ["int", "float", "ties"])
@pytest.mark.parametrize("seed", range(5))
def test_atsp_held_karp_is_valid_above_the_assignment_and_at_the_dfj_lp(kind: str, seed: int) -> None:
    n = 4 + seed % 4  # 4..7
    c = _asym(n, 200 + seed, kind)
    opt = brute_force(c)
    lp = _dfj_lp(c)
    ap = bounds.assignment_bound(c)
    hk = bounds.atsp_held_karp(c)
    assert hk.value <= opt + 1e-9
    assert hk.value >= ap - 1e-9 * max(1.0, abs(ap))
    # the ascent reaches the LP value (Lagrangian dual = LP), rounded up on integers
    assert hk.value >= lp - 0.005 * abs(lp) - 1e-9
    assert hk.value <= (np.ceil(lp - 1e-6) if kind != "float" else lp) + 1e-9
    assert hk.in_penalties is not None and hk.penalties.shape == (n,)
    if kind != "float":
        assert hk.value == int(hk.value)


def test_atsp_held_karp_closes_most_of_the_assignment_gap_on_a_tilted_drilling_instance() -> None:
    rng = np.random.default_rng(3)
    xy = rng.uniform(0, 1000, size=(9, 2))
    dx = np.abs(xy[:, None, 0] - xy[None, :, 0])
    dy = xy[None, :, 1] - xy[:, None, 1]
    c = np.floor(dx + np.where(dy > 0, 2 * dy, -dy) + 0.5)
    np.fill_diagonal(c, 0.0)
    lp = _dfj_lp(c)
    hk = bounds.atsp_held_karp(c)
    assert bounds.assignment_bound(c) < lp
    assert lp - 0.005 * lp <= hk.value <= brute_force(c)


def test_instance_bound_on_asymmetric_costs_returns_the_better_bound_with_its_kind() -> None:
    c = _asym(7, 300, "int")
    inst = Instance("a", c)
    ap = bounds.assignment_bound(c)
    hk = bounds.atsp_held_karp(c).value
    assert bounds.instance_bound(inst).kind == "assignment"  # no budget: no ascent under auto
    auto = bounds.instance_bound(inst, time_budget=30.0)
    assert auto.value == max(ap, hk)
    assert auto.kind == ("held-karp" if hk > ap else "assignment")
    forced = bounds.instance_bound(inst, kind="held-karp")
    assert forced.kind == "held-karp" and forced.value == hk
    assert forced.penalties is not None and forced.in_penalties is not None
    ap_lb = bounds.instance_bound(inst, kind="assignment")
    assert ap_lb.kind == "assignment" and ap_lb.value == ap
    # the assignment's duals price it: sum(-p) + sum(-q) = the bound
    assert ap_lb.penalties is not None and ap_lb.in_penalties is not None
    assert -(ap_lb.penalties.sum() + ap_lb.in_penalties.sum()) == pytest.approx(ap)


def test_atsp_held_karp_refuses_bad_matrices() -> None:
    with pytest.raises(ValueError):
        bounds.atsp_held_karp(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="finite"):
        bounds.atsp_held_karp(np.array([[0, np.nan, 1], [1, 0, 1], [1, 1, 0.0]]))


def _atsp_sparse(monkeypatch: pytest.MonkeyPatch, candidates: int) -> None:
    monkeypatch.setattr(bounds, "_ATSP_DENSE_MAX_N", 3)
    monkeypatch.setattr(bounds, "_ATSP_CANDIDATES", candidates)


@pytest.mark.parametrize("kind", ["int", "float", "ties"])
@pytest.mark.parametrize("seed", range(5))
def test_the_sparse_asymmetric_path_is_valid_on_thin_candidate_arcs(
    monkeypatch: pytest.MonkeyPatch, kind: str, seed: int
) -> None:
    # one candidate arc each way: the ascent steps on a graph that misses the optimum's
    # arcs, the dense 1-arborescence keeps the bound valid
    _atsp_sparse(monkeypatch, 1)
    n = 5 + seed % 3
    c = _asym(n, 400 + seed, kind)
    hk = bounds.atsp_held_karp(c)
    assert hk.value <= brute_force(c) + 1e-9
    assert hk.value >= bounds.assignment_bound(c) - 1e-9 * max(1.0, abs(hk.value))


def test_the_sparse_arborescence_over_all_arcs_is_the_dense_one() -> None:
    from covtsp import _arborescence_kernels as ak

    rng = np.random.default_rng(11)
    for trial in range(30):
        n = 3 + trial % 6
        c = _asym(n, 500 + trial, ["int", "ties", "float"][trial % 3])
        a, b = rng.normal(size=n), rng.normal(size=n)
        ct = read_only(np.ascontiguousarray(c.T))  # as the bound's transposed copy
        ptr, tails = ak.in_candidates(ct, a, n)
        size = 4 * tails.size + 8
        pools = (np.empty(size, dtype=np.int64), np.empty(size), np.empty(size, dtype=np.int64))
        pred = np.empty(n, dtype=np.int64)
        sparse = ak.sparse_arborescence(ct, ptr, tails, a, b, *pools, pred)
        dense = ak.arborescence(ct, a, b, np.empty((n, n)), np.empty((n, n), dtype=np.int32), pred)
        assert sparse == pytest.approx(dense, abs=1e-9)


def test_the_sparse_asymmetric_path_returns_the_dense_bound_at_its_penalties(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    _atsp_sparse(monkeypatch, 6)
    c = _asym(120, 600, "int")
    hk = bounds.atsp_held_karp(c)
    ct = read_only(np.ascontiguousarray(c.T))  # as the bound's own transposed copy
    w, _ = bounds._atsp_w(ct, hk.penalties, hk.in_penalties, bounds._atsp_work(120))
    assert hk.in_penalties is not None
    scale = np.concatenate([hk.penalties, hk.in_penalties])
    assert hk.value == bounds._safe(w, 120, float(c.max()), scale, True)
    monkeypatch.undo()
    dense = bounds.atsp_held_karp(c)
    assert abs(hk.value - dense.value) <= 0.005 * dense.value


def test_the_coordinate_path_is_the_dense_one_tree_at_its_penalties(monkeypatch: pytest.MonkeyPatch) -> None:
    # above the dense size, an instance with coordinates takes its candidates from a k-d tree
    monkeypatch.setattr(bounds, "_DENSE_MAX_N", 50)
    inst = random_euclidean(200, seed=9)
    lb = bounds.instance_bound(inst, time_budget=20.0)
    asc = bounds.held_karp_ascent(inst.costs, coords=inst.coords)
    w, parent = bounds._dense_w(inst.costs, asc.penalties)
    assert asc.value == bounds._safe(w, 200, bounds._tree_max(inst.costs, parent), asc.penalties, False)
    assert lb.kind == "held-karp" and lb.value <= bounds._upper_estimate(inst.costs, _nbr(inst.costs))[0]
    monkeypatch.undo()
    assert abs(asc.value - bounds.held_karp_bound(inst.costs)) <= 0.003 * asc.value


def test_coordinates_with_duplicate_points_give_candidates_other_than_the_node() -> None:
    xy = np.array([[0.0, 0.0]] * 12 + [[1.0, 1.0]] * 3)
    nbr = bounds._coordinate_candidates(xy)
    assert nbr.shape == (15, bounds._CANDIDATES)
    assert not (nbr == np.arange(15)[:, None]).any()


def _nbr(c: np.ndarray) -> np.ndarray:
    return bounds._check_matrix(c, "t", 8)[1]
