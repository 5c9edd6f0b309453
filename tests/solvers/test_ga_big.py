"""ga's automatic choices above 2,000 nodes on symmetric costs (solvers/ga.py): the 2-opt
Lin-Kernighan chains in the generations up to LK2_BIG_UP_TO nodes (the initial tours
keep the reversal-free chains), the larger population there, and restarts that keep the
best member. Below 2,000 nodes the recorded tours (test_ga.py) pin the old behaviour."""

from __future__ import annotations

import pytest

import covtsp
from covtsp import generators
from covtsp.solvers import ga

N = 2100  # above LK2_UP_TO / KEEP_BEST_ABOVE, below LK2_BIG_UP_TO


@pytest.fixture(scope="module", autouse=True)
def _compiled():
    covtsp.registry.get("ga").warmup()


@pytest.fixture(scope="module")
def big():
    return generators.random_euclidean(N, 7)


def _solve(inst, seed=1, iterations=2, **params):
    return covtsp.solve(inst, "ga", seed=seed, max_iterations=iterations, bound=False, params=params)


def test_the_thresholds_bracket_the_test_instance():
    assert ga.LK2_UP_TO < N <= ga.LK2_BIG_UP_TO
    assert ga.KEEP_BEST_ABOVE < N


def test_auto_population_above_2000_nodes(big):
    r = _solve(big, iterations=1)
    assert r.message.startswith(f"population {ga.SYM_LK_POPULATION_BIG},")
    assert len(set(r.tour)) == N


def test_auto_chains_initial_tours_reversal_free_generations_2opt(big):
    """The "auto" chains build the initial population as "or" does (the same best initial
    cost, the history's first entry) but improve the offspring as "2opt" does (a tour
    other than "or"'s after the generations); "2opt" given explicitly also builds the
    initial tours with the 2-opt chains."""
    auto = _solve(big, population=4, iterations=3)
    rev_free = _solve(big, population=4, iterations=3, sym_move="or")
    two_opt = _solve(big, population=4, iterations=3, sym_move="2opt")
    assert auto.history[0][1] == rev_free.history[0][1]
    assert two_opt.history[0][1] != auto.history[0][1]
    assert auto.tour != rev_free.tour
    for r in (auto, rev_free, two_opt):
        assert sorted(r.tour) == list(range(N))
        assert r.cost <= r.history[0][1]


def test_restarts_keep_the_best_member_above_2000_nodes(big):
    """``restart_keeps_best=None`` is True above KEEP_BEST_ABOVE nodes: the same run as
    with True, restarts included. Dropping the best instead, the same run up to the first
    restart, after which the independent population finds nothing better in the few
    generations left, while the kept best member goes on improving."""
    kw = dict(population=3, restart_generations=1, mutation=False, iterations=12)
    auto = _solve(big, **kw)
    keep = _solve(big, restart_keeps_best=True, **kw)
    drop = _solve(big, restart_keeps_best=False, **kw)
    assert "0 restarts" not in auto.message
    assert auto.tour == keep.tour and auto.message == keep.message
    gains_auto = [c for _, c in auto.history]
    gains_drop = [c for _, c in drop.history]
    assert gains_auto[: len(gains_drop)] == gains_drop
    assert auto.cost < drop.cost


def test_restarts_drop_the_best_member_up_to_2000_nodes():
    small = generators.random_euclidean(120, 3)
    kw = dict(population=4, restart_generations=1, mutation=False, iterations=8)
    auto = _solve(small, **kw)
    assert "0 restarts" not in auto.message
    assert auto.tour == _solve(small, restart_keeps_best=False, **kw).tour
