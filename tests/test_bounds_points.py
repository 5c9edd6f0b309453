"""The 1-tree bound from a coordinate file's points (bounds.point_bound) and the reader that
skips the matrix (tsplib.read_lazy): the same bound as on the reader's matrix, never above
the optimum, and the same answers and errors as tsplib.read."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from covtsp import bounds, tsplib
from covtsp.errors import TSPLIBError
from covtsp.tsplib.metrics import KERNEL_METRICS


def write_points(path: Path, xy: np.ndarray, weight_type: str = "EUC_2D", extra: str = "") -> Path:
    lines = [f"NAME: {path.stem}", "TYPE: TSP", f"DIMENSION: {len(xy)}", f"EDGE_WEIGHT_TYPE: {weight_type}"]
    lines += [extra] if extra else []
    lines += ["NODE_COORD_SECTION", *(f"{i + 1} {x!r} {y!r}" for i, (x, y) in enumerate(xy.tolist())), "EOF"]
    path.write_text("\n".join(lines) + "\n")
    return path


def brute_force(c: np.ndarray) -> float:
    n = c.shape[0]
    return min(
        sum(c[t[i], t[(i + 1) % n]] for i in range(n))
        for t in ((0, *p) for p in itertools.permutations(range(1, n)))
    )


def points(n: int, seed: int) -> np.ndarray:
    return np.round(np.random.default_rng(seed).uniform(0, 500, (n, 2)), 1)


@pytest.mark.parametrize("weight_type", sorted(KERNEL_METRICS))
@pytest.mark.parametrize("dense_max", [bounds._DENSE_MAX_N, 4])
def test_point_bound_is_at_most_the_optimum(weight_type, dense_max, tmp_path, monkeypatch):
    """n = 8, every metric: both paths (the dense ascent on the small matrix, and, with the
    dense limit lowered, the sparse ascent whose dense 1-trees are Prim on the points)."""
    monkeypatch.setattr(bounds, "_DENSE_MAX_N", dense_max)
    for seed in range(3):
        xy = points(8, seed)
        inst = tsplib.read(write_points(tmp_path / f"p{seed}.tsp", xy, weight_type))
        lb = bounds.point_bound(weight_type, xy)
        assert lb.kind == "held-karp" and not lb.cut_short
        assert lb.value == math.ceil(lb.value)  # integer metrics: rounded up
        assert lb.value <= brute_force(inst.costs)
        # a 1-tree bound at its best is far above zero on spread points
        assert lb.value >= 0.7 * brute_force(inst.costs)


def test_the_sparse_path_on_points_is_the_sparse_path_on_the_matrix(monkeypatch):
    """Without a budget both ascents are deterministic: the same steps on the same costs give
    the same w, which point_bound rounds up (the matrix path does not know it is integral)."""
    monkeypatch.setattr(bounds, "_DENSE_MAX_N", 10)
    xy = points(40, 5)
    c = np.empty((40, 40))
    from covtsp import _tsplib_kernels as tk

    tk.metric_rows(tk.EUC_2D, xy[:, 0].copy(), xy[:, 1].copy(), c)
    np.fill_diagonal(c, 0.0)
    on_matrix = bounds.held_karp_ascent(c, coords=xy)
    on_points = bounds.point_bound("EUC_2D", xy)
    assert on_points.value == math.ceil(on_matrix.value)
    assert np.array_equal(on_points.penalties, on_matrix.penalties)


def test_point_bound_refuses_what_it_does_not_compute():
    with pytest.raises(ValueError, match="GEO"):
        bounds.point_bound("GEO", points(5, 1))
    with pytest.raises(ValueError, match="n >= 3"):
        bounds.point_bound("EUC_2D", points(2, 1))


def test_a_budget_cuts_the_points_ascent_short_and_the_bound_stays_valid(monkeypatch):
    monkeypatch.setattr(bounds, "_DENSE_MAX_N", 10)
    xy = points(400, 9)
    full = bounds.point_bound("EUC_2D", xy)
    short = bounds.point_bound("EUC_2D", xy, time_budget=1e-3)
    assert short.cut_short and short.value <= full.value


@pytest.mark.parametrize("weight_type", sorted(KERNEL_METRICS))
def test_read_lazy_holds_what_read_holds(weight_type, tmp_path):
    path = write_points(tmp_path / "a.tsp", points(30, 2), weight_type, "COMMENT : start_node=4")
    lazy, inst = tsplib.read_lazy(path), tsplib.read(path)
    assert isinstance(lazy, tsplib.CoordinateFile)
    assert (lazy.name, lazy.n, lazy.start, lazy.comment) == (inst.name, inst.n, inst.start, inst.comment)
    assert dict(lazy.meta) == dict(inst.meta) and lazy.weight_type == weight_type
    assert np.array_equal(lazy.points, inst.coords) and not lazy.has_display
    assert lazy.is_symmetric is inst.is_symmetric is True and lazy.is_integral is inst.is_integral is True
    again = lazy.instance()
    assert np.array_equal(again.costs, inst.costs)


def test_read_lazy_reads_other_files_whole(tmp_path):
    c = np.array([[0, 3, 4], [3, 0, 5], [4, 5, 0]])
    text = "NAME: e\nTYPE: TSP\nDIMENSION: 3\nEDGE_WEIGHT_TYPE: EXPLICIT\nEDGE_WEIGHT_FORMAT: FULL_MATRIX\n"
    text += "EDGE_WEIGHT_SECTION\n" + "\n".join(" ".join(map(str, r)) for r in c) + "\nEOF\n"
    (tmp_path / "e.tsp").write_text(text)
    got = tsplib.read_lazy(tmp_path / "e.tsp")
    assert not isinstance(got, tsplib.CoordinateFile) and np.array_equal(got.costs, c)
    geo = tsplib.read_lazy(write_points(tmp_path / "g.tsp", points(5, 3) / 10, "GEO"))
    assert not isinstance(geo, tsplib.CoordinateFile) and geo.n == 5


def test_read_lazy_leaves_costs_too_large_to_read(tmp_path):
    """A bounding box beyond the cost limit: read() decides, and refuses as it always did."""
    xy = np.array([[0.0, 0.0], [1e307, 0.0], [0.0, 1e307]])
    path = write_points(tmp_path / "big.tsp", xy)
    with pytest.raises(TSPLIBError) as lazy_error:
        tsplib.read_lazy(path)
    with pytest.raises(TSPLIBError) as read_error:
        tsplib.read(path)
    assert str(lazy_error.value) == str(read_error.value)


def test_read_lazy_reports_bad_files_as_read_does(tmp_path):
    path = tmp_path / "bad.tsp"
    head = "NAME: b\nTYPE: TSP\nDIMENSION: 3\nEDGE_WEIGHT_TYPE: EUC_2D\n"
    path.write_text(head + "NODE_COORD_SECTION\n1 0 0\n2 x 1\n3 1 1\nEOF\n")
    with pytest.raises(TSPLIBError) as lazy_error:
        tsplib.read_lazy(path)
    with pytest.raises(TSPLIBError) as read_error:
        tsplib.read(path)
    assert str(lazy_error.value) == str(read_error.value) and ":7:" in str(lazy_error.value)
