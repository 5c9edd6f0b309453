"""EAX offspring built in time proportional to the change (solvers/_eax_kernels.py)."""

from __future__ import annotations

import numpy as np
import pytest

import covtsp
from covtsp.instance import read_only
from covtsp.solvers import _eax_kernels as ek
from covtsp.solvers import _ga_kernels as gk
from covtsp.solvers import _local_search as ls


@pytest.fixture(scope="module", autouse=True)
def _compiled():
    covtsp.registry.get("ga").warmup()


def euclid(n: int, seed: int) -> np.ndarray:
    xy = np.random.default_rng(seed).random((n, 2)) * 1000
    return read_only(np.sqrt(((xy[:, None, :] - xy[None, :, :]) ** 2).sum(-1)))  # as an Instance's


def local_optimum(c: np.ndarray, space: ls.SearchSpace, seed: int) -> np.ndarray:
    n = c.shape[0]
    tour = np.zeros(n, dtype=np.int64)
    state = np.array([seed], dtype=np.uint64)
    gk.random_nn_tour(c, space.nbr_out, state, 3, tour, np.zeros(n, dtype=np.bool_))
    t, _, _ = ls.LocalSearch(c, 6, ls.TWO_OPT, neighbours=(space.nbr_out, space.nbr_in)).run(tour)
    succ = np.zeros(n, dtype=np.int64)
    gk.tour_to_succ(t, succ)
    return succ


def is_tour(succ: np.ndarray) -> bool:
    v, seen = 0, set()
    for _ in range(len(succ)):
        seen.add(v)
        v = int(succ[v])
    return v == 0 and len(seen) == len(succ)


def subtours(succ: np.ndarray) -> list[int]:
    """Sizes of the cycles of a successor array."""
    seen = np.zeros(len(succ), dtype=bool)
    sizes = []
    for v0 in range(len(succ)):
        if not seen[v0]:
            v, m = v0, 0
            while not seen[v]:
                seen[v] = True
                v, m = int(succ[v]), m + 1
            sizes.append(m)
    return sizes


def cheapest_join(c: np.ndarray, succ: np.ndarray) -> float:
    """The cheapest exchange (a -> a1), (b -> b1) -> (a -> b1), (b -> a1) over all pairs of arcs
    on different cycles of ``succ`` (a lower bound on every merge step's cost change)."""
    n = len(succ)
    label = np.full(n, -1)
    for v0 in range(n):
        if label[v0] < 0:
            v = v0
            while label[v] < 0:
                label[v] = v0
                v = int(succ[v])
    a = np.arange(n)
    # d[i, j]: the exchange of arcs (i -> succ i) and (j -> succ j)
    d = c[a[:, None], succ[None, :]] + c[a[None, :], succ[:, None]]
    d = d - c[a, succ][:, None] - c[a, succ][None, :]
    d[label[:, None] == label[None, :]] = np.inf
    return float(d.min())


@pytest.mark.parametrize("n", [40, 300])
def test_local_offspring_are_tours_at_their_stated_cost_and_leave_parent_a(n):
    c = euclid(n, n)
    out, inn = ls.neighbour_lists(c, 6, symmetric=True)
    space = ls.SearchSpace(c, out, inn, ls.TWO_OPT, 3, True, ls.move_eps(c))
    a, b = local_optimum(c, space, 1), local_optimum(c, space, 2)
    ew = gk.EaxWork.empty(n)._replace(seg=ek.SegWork.empty(n))
    ncyc = gk.ab_cycles(a, b, ew.pB, ew.mark, ew.cyc_nodes, ew.cyc_ptr)
    assert ncyc >= 3
    cost_a = gk.succ_cost(c, a)
    ek.prepare_local(a, ew.work, ew.seg)
    rng = np.random.default_rng(n)
    same = 0
    for trial in range(3 * ncyc):
        chosen = [trial] if trial < ncyc else np.flatnonzero(rng.random(ncyc) < 0.5).tolist()
        ew.chosen[: len(chosen)] = chosen
        cost = ek.local_child(space, a, cost_a, ew, len(chosen), np.inf)
        assert np.array_equal(ew.work, a)  # parent A restored for the next offspring
        assert is_tour(ew.child)
        assert cost == pytest.approx(gk.succ_cost(c, ew.child), rel=1e-12)
        # the E-set alone gives the same subtours as applying it by hand
        raw = a.copy()
        for q in chosen:
            for t in range(ew.cyc_ptr[q], ew.cyc_ptr[q + 1]):
                u = ew.cyc_nodes[t]
                raw[ew.pB[a[u]]] = a[u]
        sizes = subtours(raw)
        if len(sizes) == 1:  # nothing to merge: the offspring is the E-set applied
            same += 1
            assert np.array_equal(ew.child, raw)
        elif len(sizes) == 2:  # one merge, no cheaper than the cheapest exchange of all
            assert cost >= gk.succ_cost(c, raw) + cheapest_join(c, raw) - 1e-9
    assert same > 0


def test_a_best_offspring_is_only_replaced_by_a_cheaper_one():
    n = 120
    c = euclid(n, 5)
    out, inn = ls.neighbour_lists(c, 6, symmetric=True)
    space = ls.SearchSpace(c, out, inn, ls.TWO_OPT, 3, True, ls.move_eps(c))
    a, b = local_optimum(c, space, 3), local_optimum(c, space, 4)
    ew = gk.EaxWork.empty(n)._replace(seg=ek.SegWork.empty(n))
    ncyc = gk.ab_cycles(a, b, ew.pB, ew.mark, ew.cyc_nodes, ew.cyc_ptr)
    cost_a = gk.succ_cost(c, a)
    ek.prepare_local(a, ew.work, ew.seg)
    costs = []
    for q in range(ncyc):
        ew.chosen[0] = q
        costs.append(ek.local_child(space, a, cost_a, ew, 1, np.inf))
    order = np.argsort(costs)
    best = np.inf
    ew.child[:] = -1
    for q in order[::-1]:  # dearest first: every offspring is the new best
        ew.chosen[0] = q
        best = ek.local_child(space, a, cost_a, ew, 1, best)
        assert best == pytest.approx(gk.succ_cost(c, ew.child), rel=1e-12)
    assert best == pytest.approx(min(costs), rel=1e-12)
    kept = ew.child.copy()
    ew.chosen[0] = order[-1]
    assert ek.local_child(space, a, cost_a, ew, 1, best) == best
    assert np.array_equal(ew.child, kept)


def test_crossover_above_the_threshold_builds_tours_locally():
    n = ek.LOCAL_ABOVE + 50
    c = euclid(n, 9)
    out, inn = ls.neighbour_lists(c, 6, symmetric=True)
    space = ls.SearchSpace(c, out, inn, ls.TWO_OPT, 3, True, ls.move_eps(c))
    a, b = local_optimum(c, space, 5), local_optimum(c, space, 6)
    ew = gk.EaxWork.empty(n)
    assert ew.seg.pos_a.shape == (n,)
    cost_a = gk.succ_cost(c, a)
    cost = gk.eax_crossover(space, a, cost_a, b, 30, np.array([11], dtype=np.uint64), ew)
    assert is_tour(ew.child)
    assert cost == pytest.approx(gk.succ_cost(c, ew.child), rel=1e-12)
    assert cost < cost_a  # two independent local optima: some E-set improves A
    assert np.array_equal(ew.work, a)
