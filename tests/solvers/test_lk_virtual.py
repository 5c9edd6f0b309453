"""lk's chains on a segment list (large tours): the same chain as the block-exchange version."""

from __future__ import annotations

import numpy as np
import pytest

import covtsp
from covtsp.instance import read_only
from covtsp.solvers import _ga_kernels as gk
from covtsp.solvers import _lk_kernels as lkk
from covtsp.solvers._local_search import cheapest, fill_pos, queue_nodes


@pytest.fixture(scope="module", autouse=True)
def _compiled():
    covtsp.registry.get("lk").warmup()


def space(n: int, seed: int, *, symmetric: bool, depth: int = 8) -> lkk.ChainSpace:
    rng = np.random.default_rng(seed)
    c = rng.integers(1, 1000, size=(n, n)).astype(float)
    if symmetric:
        c = np.triu(c, 1) + np.triu(c, 1).T
    np.fill_diagonal(c, np.inf)
    cand = cheapest(c, 6)
    np.fill_diagonal(c, 0.0)
    du = rng.normal(0.0, 20.0, n)
    dv = du.copy() if symmetric else rng.normal(0.0, 20.0, n)
    # read-only, as the solvers hand them in (numba compiles a writable twin apart)
    return lkk.ChainSpace(read_only(c), read_only(du), read_only(dv), cand, 1e-9, depth)


def cycle(tour: np.ndarray) -> np.ndarray:
    succ = np.zeros(len(tour), dtype=np.int64)
    gk.tour_to_succ(tour, succ)
    return succ


def plain_cost(c: np.ndarray, tour: np.ndarray) -> float:
    return float(sum(c[tour[k], tour[(k + 1) % len(tour)]] for k in range(len(tour))))


@pytest.mark.parametrize("symmetric", [True, False])
@pytest.mark.parametrize("n", [9, 60, 250])
def test_segment_list_chain_is_the_block_exchange_chain(symmetric, n):
    sp = space(n, 100 + n, symmetric=symmetric)
    rng = np.random.default_rng(n)
    found = 0
    for _ in range(6):
        tour = rng.permutation(n).astype(np.int64)
        for s in range(n):
            ws = [lkk.ChainWork.empty(n, sp.max_depth) for _ in range(2)]
            tours = [tour.copy(), tour.copy()]
            infos = [np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64)]
            gains = []
            for virtual in (False, True):
                k = int(virtual)
                fill_pos(tours[k], ws[k].pos)
                gains.append(lkk.best_chain(sp, tours[k], ws[k], s, 5, 3, infos[k], virtual))
            assert gains[0] == gains[1]
            assert infos[0][0] == infos[1][0] or gains[0] == 0.0
            assert np.array_equal(cycle(tours[0]), cycle(tours[1]))
            assert np.array_equal(ws[1].pos[tours[1]], np.arange(n))  # pos kept the inverse
            if gains[1] > 0:
                found += 1
                assert plain_cost(sp.costs, tours[1]) == pytest.approx(plain_cost(sp.costs, tour) - gains[1])
                tour = tours[1]
    assert found > n  # the comparison covered many applied chains, not only failed ones


def test_large_tours_search_on_the_segment_list_with_exact_bookkeeping():
    n = lkk.VIRTUAL_ABOVE + 101
    rng = np.random.default_rng(7)
    xy = rng.random((n, 2)) * 10_000
    c = np.floor(np.sqrt(((xy[:, None, :] - xy[None, :, :]) ** 2).sum(-1)) + 0.5)
    np.fill_diagonal(c, np.inf)
    cand = cheapest(c, 6)
    np.fill_diagonal(c, 0.0)
    c = read_only(c)
    zero = read_only(np.zeros(n))
    sp = lkk.ChainSpace(c, zero, zero, cand, 1e-9, 10)
    w = lkk.ChainWork.empty(n, 10)
    tour = np.zeros(n, dtype=np.int64)
    gk.random_nn_tour(c, cand, np.array([3], dtype=np.uint64), 3, tour, np.zeros(n, dtype=np.bool_))
    before = plain_cost(c, tour)
    fill_pos(tour, w.pos)
    queue_nodes(tour, w.queue, w.inq, w.qs)
    gain = np.zeros(1)
    moves = lkk.lk_run(sp, tour, w, 5, 3, 1 << 40, gain, np.zeros(1, dtype=np.int64))
    assert moves > 100
    assert sorted(tour.tolist()) == list(range(n))
    assert np.array_equal(w.pos[tour], np.arange(n))
    after = plain_cost(c, tour)
    assert after == before - gain[0]
    assert after < 0.9 * before  # nearest neighbour is ~25 % above a local optimum
