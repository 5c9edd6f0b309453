"""The ortools adapter's cost matrix: the integers OR-Tools holds, and what building them costs."""

from __future__ import annotations

import itertools
import tracemalloc

import numpy as np
import pytest

import covtsp
from covtsp.instance import Instance
from covtsp.solvers._scaling import scale_costs

pywrapcp = pytest.importorskip("ortools.constraint_solver.pywrapcp")

from covtsp.solvers.ortools_routing import (  # noqa: E402 - after the importorskip
    MATRIX_COPIES,
    ORToolsRouting,
    check_registered,
    register_transit_matrix,
    transit_row,
    transit_scaling,
)

MATRICES = [
    pytest.param(lambda rng: rng.random((50, 50)) * 10 - 3, id="float-negative"),  # shifted and scaled
    pytest.param(lambda rng: np.round(rng.random((40, 40)) * 100), id="integral"),  # kept
    pytest.param(lambda rng: np.round(rng.random((30, 30)) * 1e7), id="integral-above-max"),  # scaled
    pytest.param(lambda rng: np.round(rng.random((30, 30)) * 100) - 50, id="integral-negative"),
    pytest.param(lambda rng: np.round(rng.random((25, 25)) * 10) - 3.5, id="half-integral-shifted-integral"),
    pytest.param(lambda rng: rng.random((25, 25)) * 500 + 7, id="float-positive"),
    pytest.param(lambda rng: rng.random((20, 20)) * 1e-310, id="subnormal"),  # every arc rounds to 0
    pytest.param(lambda rng: np.zeros((5, 5)), id="zeros"),
    pytest.param(lambda rng: np.round(rng.random((2, 2)) * 9), id="n2"),
]


def registered(costs: np.ndarray, max_value: int, start: int) -> tuple[np.ndarray, object, object]:
    """The n x n arc costs a closed OR-Tools model holds after register_transit_matrix
    (diagonal 0), read back one arc at a time, and the model and its manager."""
    n = costs.shape[0]
    scaling = transit_scaling(costs, max_value)
    manager = pywrapcp.RoutingIndexManager(n, 1, start)
    routing = pywrapcp.RoutingModel(manager)
    routing.SetArcCostEvaluatorOfAllVehicles(register_transit_matrix(routing, costs, scaling))
    routing.CloseModel()
    held = np.zeros((n, n), dtype=np.int64)
    for i in range(n):
        for j in range(n):
            if i != j:
                to = routing.End(0) if j == start else manager.NodeToIndex(j)
                held[i, j] = routing.GetArcCostForVehicle(manager.NodeToIndex(i), to, 0)
    return held, routing, manager


@pytest.mark.parametrize("make", MATRICES)
@pytest.mark.parametrize("max_value", [1000, 10**6])
def test_rows_are_scale_costs_built_row_by_row(make, max_value: int) -> None:
    """transit_scaling + transit_row give scale_costs' factor, shift and integers, row by row
    (without its n x n temporaries)."""
    c = make(np.random.default_rng(3))
    ref = scale_costs(c, max_value=max_value)
    scaling = transit_scaling(c, max_value)
    assert (scaling.factor, scaling.shift) == (ref.factor, ref.shift)
    assert scaling.top == ref.ints.max()
    rows = np.array([transit_row(c, scaling, i) for i in range(c.shape[0])])
    assert rows.dtype == np.int64
    assert np.array_equal(rows, ref.ints)


@pytest.mark.parametrize("make", MATRICES)
@pytest.mark.parametrize("start", [0, 1])
def test_ortools_holds_exactly_the_scaled_matrix(make, start: int) -> None:
    """Every arc cost OR-Tools holds after the row-at-a-time registration is the scaled
    matrix's entry (read back through the model, arc by arc)."""
    c = make(np.random.default_rng(5))
    held, routing, manager = registered(c, 10**6, start)
    assert np.array_equal(held, scale_costs(c, max_value=10**6).ints)
    check_registered(routing, manager, c, transit_scaling(c, 10**6))  # and the guard agrees


def test_the_python_lists_of_the_matrix_never_exist() -> None:
    """Registration allocates one row of Python ints at a time: at n = 600 its peak traced
    (Python) allocation is far below the 2.9 MB of the n^2 list pointers alone."""
    n = 600
    c = np.round(np.random.default_rng(1).random((n, n)) * 1e6)
    scaling = transit_scaling(c, 10**6)
    manager = pywrapcp.RoutingIndexManager(n, 1, 0)
    routing = pywrapcp.RoutingModel(manager)
    tracemalloc.start()
    try:
        register_transit_matrix(routing, c, scaling)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 8 * n * n / 10, f"peak {peak} bytes"


def test_the_guard_refuses_a_model_that_holds_other_costs() -> None:
    """check_registered compares the model with the scaled matrix: a model registered with a
    different matrix (as a binding that read the rows otherwise would produce) is an error."""
    rng = np.random.default_rng(2)
    c = np.round(rng.random((12, 12)) * 50) + 1
    manager = pywrapcp.RoutingIndexManager(12, 1, 0)
    routing = pywrapcp.RoutingModel(manager)
    wrong = np.roll(c, 1, axis=0)  # every row is the previous row's
    np.fill_diagonal(wrong, 0)
    routing.SetArcCostEvaluatorOfAllVehicles(routing.RegisterTransitMatrix(wrong.astype(np.int64).tolist()))
    routing.CloseModel()
    with pytest.raises(RuntimeError, match="did not read the rows one by one"):
        check_registered(routing, manager, c, transit_scaling(c, 10**6))


def test_an_error_while_building_a_row_reaches_the_caller() -> None:
    """An exception raised while a row is produced (inside OR-Tools' conversion) surfaces from
    the registration as itself."""

    class Broken(np.ndarray):
        def __getitem__(self, key):  # type: ignore[override]
            if isinstance(key, int) and key == 3:
                raise ValueError("row 3 unreadable")
            return super().__getitem__(key)

    c = np.ones((6, 6)).view(Broken)
    manager = pywrapcp.RoutingIndexManager(6, 1, 0)
    routing = pywrapcp.RoutingModel(manager)
    with pytest.raises(ValueError, match="row 3 unreadable"):
        register_transit_matrix(routing, c, transit_scaling(np.ones((6, 6)), 10**6))


def test_the_memory_estimate_has_no_python_lists() -> None:
    """The declared copies are OR-Tools' int64 copy and its search's tables (under 2), not the
    n^2 list pointers beside them (the 2.0 of the lists' path)."""
    assert ORToolsRouting.capabilities.matrix_copies == MATRIX_COPIES
    assert 1.0 <= MATRIX_COPIES < 2.0


def test_a_solve_reports_its_phases_and_finds_the_optimum() -> None:
    """End to end through the harness on a float instance: the optimum (brute force over the
    5! tours of a 6-node instance) and the model-building time in the message."""
    rng = np.random.default_rng(11)
    c = rng.random((6, 6)) * 10
    np.fill_diagonal(c, 0)
    res = covtsp.solve(Instance(costs=c, name="r6"), "ortools", max_iterations=50, time_limit=30.0, seed=0)
    best = min(
        sum(c[a, b] for a, b in zip((0, *p), (*p, 0), strict=True))
        for p in itertools.permutations(range(1, 6))
    )
    assert res.cost == pytest.approx(best)
    assert "model built in" in res.message and "first tour at" in res.message
