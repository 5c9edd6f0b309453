"""Back-end adapters: float -> int scaling, cpsat's converted bound, ortools and lkh."""

from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import covtsp
from covtsp import registry
from covtsp.errors import ParameterError
from covtsp.generators import random_uniform_atsp
from covtsp.instance import Instance
from covtsp.solver import Status
from covtsp.solvers._scaling import scale_costs
from covtsp.tour import tour_cost
from tests.solvers.conftest import brute_force, close, fixture_instance, load_solver, recompute_cost


def test_integral_matrices_are_kept_exactly() -> None:
    c = np.array([[0, 3, 7], [2, 0, 9], [4, 1, 0]], dtype=float)
    s = scale_costs(c)
    assert s.exact and s.factor == 1.0 and s.shift == 0.0
    assert np.array_equal(s.ints, c.astype(np.int64))
    assert s.lower_bound(12, 3) == 12.0


def test_negative_costs_are_shifted_to_non_negative_integers() -> None:
    c = np.array([[0, -3.0, 2], [1, 0, -1], [4, 5, 0]])
    s = scale_costs(c)
    assert s.ints.min() == 0 and s.shift == -3.0 and s.exact
    tour = np.array([0, 1, 2])
    assert s.lower_bound(tour_cost(s.ints, tour), 3) == recompute_cost(c, [0, 1, 2])


@settings(max_examples=100, deadline=None)
@given(
    arrays(np.float64, (5, 5), elements=st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)),
    st.integers(1, 10**7),
    st.permutations(list(range(5))),
)
def test_converted_bound_never_exceeds_the_float_cost(c: np.ndarray, max_value: int, perm: list[int]) -> None:
    # the integer cost of any tour is a valid integer bound on that tour; converted back
    # it must not exceed the tour's float cost, whatever the rounding did
    s = scale_costs(c, max_value=max_value)
    assert s.ints.min() >= 0 and s.ints.max() <= max(max_value, int(np.abs(c).max() * 2) + 1)
    tour = np.array(perm)
    float_cost = recompute_cost(np.where(np.eye(5, dtype=bool), 0.0, c), perm)
    assert s.lower_bound(tour_cost(s.ints, tour), 5) <= float_cost + 1e-9 * max(1.0, abs(float_cost))


def test_cpsat_bound_accounts_for_rounding() -> None:
    # every arc 1.0 except one 1.4: the scale maps 1.4 -> 1 and 1.0 -> 0.714 -> 1, so
    # CP-SAT's optimum is 4 scaled units; read back naively (4 * 1.4 = 5.6) it would
    # exceed the true optimum 4.0
    c = np.ones((4, 4))
    c[0, 2] = 1.4
    inst = Instance("rounding", c)
    res = covtsp.solve(inst, "cpsat", params={"max_value": 1}, seed=0, bound=False)
    assert res.ok
    assert res.lower_bound is not None and res.lower_bound <= 4.0 + 1e-12
    assert res.cost == 4.0
    naive = 4 * 1.4
    assert naive > brute_force(c)


def test_cpsat_float_matrix_is_reported_feasible_with_a_tight_bound() -> None:
    inst = fixture_instance("floats")
    best = brute_force(inst.costs, inst.start)
    res = covtsp.solve(inst, "cpsat", seed=0, bound=False)
    assert res.status is Status.FEASIBLE and "scaled" in res.message
    assert res.lower_bound <= best <= res.cost
    assert res.bound_gap < 1e-5


def test_cpsat_seed_is_passed_and_recorded() -> None:
    inst = fixture_instance("rand12")
    a = covtsp.solve(inst, "cpsat", seed=7, max_iterations=5)
    b = covtsp.solve(inst, "cpsat", seed=7, max_iterations=5)
    assert a.seed == b.seed == 7 and a.tour == b.tour


@pytest.mark.parametrize("strategy", ["PATH_CHEAPEST_ARC", "SAVINGS", "CHRISTOFIDES", "GLOBAL_CHEAPEST_ARC"])
@pytest.mark.parametrize("meta", ["GUIDED_LOCAL_SEARCH", "GREEDY_DESCENT", "TABU_SEARCH"])
def test_ortools_strategies(strategy: str, meta: str) -> None:
    inst = fixture_instance("floats")
    res = covtsp.solve(
        inst,
        "ortools",
        params={"first_solution": strategy, "metaheuristic": meta},
        max_iterations=30,
        seed=1,
    )
    assert res.ok and res.tour[0] == inst.start
    assert res.cost >= brute_force(inst.costs, inst.start) - 1e-12
    assert res.params["first_solution"] == strategy


def test_ortools_declares_itself_deterministic_and_needs_a_budget() -> None:
    solver = registry.get("ortools")
    assert solver.capabilities.seeded is False and solver.capabilities.needs_budget is True
    res = covtsp.solve(
        fixture_instance("asym4"), "ortools", seed=1, max_iterations=5
    )  # n <= 3 never reaches it
    assert res.ok and "deterministic" in res.message


def test_ortools_rejects_unknown_strategy() -> None:
    with pytest.raises(ParameterError, match="first_solution"):
        covtsp.solve(fixture_instance("n3"), "ortools", params={"first_solution": "NO_SUCH_STRATEGY"})


def test_ortools_scales_float_costs_and_finds_the_optimum_on_a_small_instance() -> None:
    inst = fixture_instance("floats")
    res = covtsp.solve(inst, "ortools", max_iterations=200, time_limit=60.0, seed=0)
    assert "scale factor" in res.message
    assert close(res.cost, brute_force(inst.costs, inst.start))


def test_lkh_seed_and_runs() -> None:
    load_solver("lkh")
    inst = fixture_instance("rand12")
    a = covtsp.solve(inst, "lkh", seed=11, params={"runs": 1})
    b = covtsp.solve(inst, "lkh", seed=11, params={"runs": 1})
    assert a.tour == b.tour and a.iterations == 1
    assert a.cost >= covtsp.solve(inst, "held-karp").cost


def test_lkh_rejects_an_overflowing_scale() -> None:
    load_solver("lkh")
    with pytest.raises(ParameterError, match="max_value"):
        covtsp.solve(fixture_instance("n3"), "lkh", params={"max_value": 10**9})


def test_lkh_is_listed_unavailable_without_elkai() -> None:
    code = (
        "import sys; sys.modules['elkai'] = None\n"
        "from covtsp import registry\n"
        "info = {i.name: i for i in registry.describe()}['lkh']\n"
        "assert not info.available and 'elkai' in info.problem, info\n"
        "try:\n    registry.get('lkh')\nexcept Exception as exc:\n    print(type(exc).__name__)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "RegistryError"


def test_backends_are_not_imported_by_covtsp() -> None:
    code = (
        "import importlib.util, sys, covtsp, covtsp.solvers.milp, covtsp.solvers.cpsat, "
        "covtsp.solvers.ortools_routing\n"
        "if importlib.util.find_spec('elkai'):\n    import covtsp.solvers.lkh\n"
        "bad = [m for m in ('ortools', 'cvxpy', 'highspy', 'elkai') if m in sys.modules]\n"
        "print(bad)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize(
    "solver,params,fragment",
    [
        ("cpsat", {"num_workers": 0}, "num_workers must be in 1..10000"),
        ("cpsat", {"num_workers": 10**6}, "num_workers must be in 1..10000"),
        ("cpsat", {"max_value": 0}, "max_value must be in 1..2^53"),
        ("cpsat", {"max_value": 2**53 + 1}, "max_value must be in 1..2^53"),
        ("ortools", {"max_value": 0}, "max_value must be in 1..2^53"),
        ("ortools", {"max_value": 10**18}, "max_value must be in 1..2^53"),
    ],
)
def test_out_of_range_backend_params_are_refused_before_solving(
    solver: str, params: dict[str, int], fragment: str
) -> None:
    # they used to reach the back-end and come back as MODEL_INVALID or a pybind TypeError
    with pytest.raises(ParameterError, match=re.escape(f"solver '{solver}': {fragment}")):
        covtsp.solve(fixture_instance("floats"), solver, params=params, max_iterations=5)


@pytest.mark.parametrize("solver,n", [("cpsat", 40), ("ortools", 600)])
def test_a_scale_too_large_for_the_instance_is_an_error_naming_max_value(solver: str, n: int) -> None:
    # 2^53 is a valid max_value, but n such arcs overflow the back-end's int64 sums: CP-SAT
    # needs all n(n-1) objective terms to sum to <= 2^62, OR-Tools each tour (n arcs)
    base = random_uniform_atsp(n, seed=1)
    inst = base.replace(costs=base.costs + 0.25)  # non-integral, so max_value sets the scale
    res = covtsp.solve(inst, solver, params={"max_value": 2**53}, max_iterations=5)
    assert res.status is Status.ERROR, res.message
    assert f"max_value=9007199254740992 is too large for n = {n}" in res.message
    found = re.search(r"use max_value <= (\d+)", res.message)
    assert found, res.message
    limit = int(found.group(1))
    assert limit * (n * (n - 1) if solver == "cpsat" else n) <= 2**62
    ok = covtsp.solve(inst, solver, params={"max_value": limit}, max_iterations=5, time_limit=5.0)
    assert ok.ok, ok.message
