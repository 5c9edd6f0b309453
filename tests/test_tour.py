import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from covtsp import Instance
from covtsp.errors import TourError
from covtsp.tour import PathTransform, rotate_to, tour_cost, validate_tour


def test_tour_cost_closed_and_open():
    c = np.array([[0, 1, 10], [10, 0, 2], [3, 10, 0]], dtype=float)
    assert tour_cost(c, [0, 1, 2]) == 6
    assert tour_cost(c, [0, 1, 2], closed=False) == 3
    assert tour_cost(c, [0, 2, 1]) == 30


@pytest.mark.parametrize(
    "tour, match",
    [
        ([0, 1], "3 nodes"),
        ([0, 1, 1], "more than once"),
        ([0, 1, 3], "outside"),
        ([0, -1, 2], "outside"),
        ([0.0, 1.5, 2.0], "integer"),
        ([[0, 1, 2]], "one-dimensional"),
        (["a", "b", "c"], "integer"),
    ],
)
def test_validate_tour_rejects(tour, match):
    with pytest.raises(TourError, match=match):
        validate_tour(tour, 3)


def test_validate_accepts_integral_floats_and_rotate():
    t = validate_tour([2.0, 0.0, 1.0], 3)
    assert t.dtype == np.int64
    assert list(rotate_to(t, 0)) == [0, 1, 2]


def brute_force_path(c, start, end=None):
    n = c.shape[0]
    best = None
    for perm in itertools.permutations([v for v in range(n) if v != start]):
        if end is not None and perm[-1] != end:
            continue
        path = (start, *perm)
        cost = sum(c[path[k], path[k + 1]] for k in range(n - 1))
        if best is None or cost < best:
            best = cost
    return best


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(3, 7),
    seed=st.integers(0, 2**32 - 1),
    data=st.data(),
)
def test_path_transforms_preserve_every_path_cost(n, seed, data):
    """Each closed tour of the transformed instance costs what its original path costs."""
    rng = np.random.default_rng(seed)
    c = rng.integers(0, 50, (n, n)).astype(float)
    start = data.draw(st.integers(0, n - 1))
    end = data.draw(st.one_of(st.none(), st.integers(0, n - 1).filter(lambda k: k != start)))
    inst = Instance("p", c, start=start)
    tr = PathTransform.build(inst, open_path=True, end_node=end)
    assert tr is not None
    w = tr.transformed
    best_closed = None
    for perm in itertools.permutations([v for v in range(w.n) if v != w.start]):
        tour = np.array((w.start, *perm))
        closed = tour_cost(w.costs, tour)
        path = tr.tour_to_original(tour)
        assert sorted(path) == list(range(n)) and path[0] == start
        if end is not None:
            assert path[-1] == end
        assert closed == pytest.approx(tour_cost(c, path, closed=False))
        assert list(tr.tour_to_transformed(path)) == list(rotate_to(tour, w.start))
        best_closed = closed if best_closed is None else min(best_closed, closed)
    assert best_closed == pytest.approx(brute_force_path(inst.costs, start, end))


def test_end_node_equal_to_start_is_closed_tour():
    inst = Instance("x", np.ones((4, 4)), start=1)
    assert PathTransform.build(inst, open_path=False, end_node=1) is None
    assert PathTransform.build(inst, open_path=False, end_node=None) is None
    with pytest.raises(TourError, match="out of range"):
        PathTransform.build(inst, open_path=False, end_node=4)
