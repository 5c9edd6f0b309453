"""OR-Tools RoutingModel adapter: one vehicle from the start depot, local search.

The routing library only takes integer arc costs: the matrix is scaled inside this
adapter with :func:`covtsp.solvers._scaling.scale_costs` (integral matrices unchanged;
float matrices scaled so that the largest arc becomes ``max_value`` = 10^6 by default,
i.e. scale factor ``10^6 / max arc``, with a shift when arcs are negative). The
harness recomputes the returned tour's cost on the original float matrix.

OR-Tools routing search is deterministic and takes no random seed: the harness's
generator is not used (capabilities ``seeded=False``). Under a time limit the result
still depends on how far the search got; with ``max_iterations`` (mapped to the
search's ``solution_limit``) the run is reproducible. The guided-local-search
metaheuristic never stops by itself, so the solver needs a budget.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np

from covtsp.solver import Capabilities, SolveContext, SolverOutput, Status, StopReason
from covtsp.solvers._scaling import DEFAULT_MAX_VALUE, MAX_VALUE_LIMIT

FirstSolution = Literal[
    "AUTOMATIC",
    "PATH_CHEAPEST_ARC",
    "PATH_MOST_CONSTRAINED_ARC",
    "SAVINGS",
    "PARALLEL_SAVINGS",
    "CHRISTOFIDES",
    "BEST_INSERTION",
    "PARALLEL_CHEAPEST_INSERTION",
    "SEQUENTIAL_CHEAPEST_INSERTION",
    "LOCAL_CHEAPEST_INSERTION",
    "LOCAL_CHEAPEST_COST_INSERTION",
    "GLOBAL_CHEAPEST_ARC",
    "LOCAL_CHEAPEST_ARC",
    "FIRST_UNBOUND_MIN_VALUE",
]
Metaheuristic = Literal[
    "AUTOMATIC",
    "GREEDY_DESCENT",
    "GUIDED_LOCAL_SEARCH",
    "SIMULATED_ANNEALING",
    "TABU_SEARCH",
    "GENERIC_TABU_SEARCH",
]

#: time kept back from the routing search for reading the solution out
_READOUT_MARGIN_S = 0.02

#: the routing library sums arc costs in int64 (saturating): keep every tour's scaled
#: cost, at most n * max_value, below this
MAX_TOUR_SUM = 2**62


#: what a run holds beyond the instance's matrix (:attr:`Capabilities.matrix_copies`):
#: the row lists (a pointer a cell) and OR-Tools' int64 copy, alive together during
#: RegisterTransitMatrix
MATRIX_COPIES = 2.0
#: the Python int objects of the scaled costs are shared per value through a table of
#: ``top + 1`` entries when ``top`` (the largest scaled arc) is at most this; above,
#: every cell gets its own int (28 bytes more a cell)
SHARED_INTS_MAX = 1 << 22
_BLOCK = 1 << 20  # entries per block of the scans below: bounds their temporaries


class ORToolsRouting:
    """OR-Tools routing (first-solution strategy + local-search metaheuristic)."""

    name: ClassVar[str] = "ortools"
    capabilities: ClassVar[Capabilities] = Capabilities(
        exact=False,
        seeded=False,
        honours_time_limit=True,
        uses_iterations=True,
        needs_budget=True,
        uses_initial_tour=True,
        summary="OR-Tools routing, PATH_CHEAPEST_ARC + GUIDED_LOCAL_SEARCH by default "
        "(deterministic, no seed)",
        # measured on usa13509 (benchmarks/README.md, "Big TSPLIB files"): RegisterTransitMatrix
        # takes a list of lists of Python ints and keeps an int64 copy
        matrix_copies=MATRIX_COPIES,
        matrix_copies_reason="the Python lists OR-Tools reads the scaled costs from (8 bytes a "
        "cell, the ints shared per value) and OR-Tools' own int64 copy",
    )

    @dataclass(frozen=True)
    class Params:
        """Parameters.

        first_solution
            ``FirstSolutionStrategy`` name (ignored when an initial tour is given).
        metaheuristic
            ``LocalSearchMetaheuristic`` name.
        max_value
            Largest scaled arc cost for non-integral matrices.
        """

        first_solution: FirstSolution = "PATH_CHEAPEST_ARC"
        metaheuristic: Metaheuristic = "GUIDED_LOCAL_SEARCH"
        max_value: int = DEFAULT_MAX_VALUE

        def __post_init__(self) -> None:
            if not 1 <= self.max_value <= MAX_VALUE_LIMIT:
                raise ValueError(f"max_value must be in 1..2^53, got {self.max_value}")

    def warmup(self) -> None:
        from ortools.constraint_solver import pywrapcp  # noqa: F401 - loaded before the clock

    def solve(self, ctx: SolveContext) -> SolverOutput:
        instance, budget, initial_tour = ctx.instance, ctx.budget, ctx.initial_tour
        params: ORToolsRouting.Params = ctx.params
        from ortools.constraint_solver import pywrapcp, routing_enums_pb2

        n = instance.n
        start = instance.start
        scaled = transit_scaling(instance.costs, params.max_value)
        if n * scaled.top > MAX_TOUR_SUM:
            return SolverOutput(
                tour=None,
                status=Status.ERROR,
                stop_reason=StopReason.ERROR,
                message=f"max_value={params.max_value} is too large for n = {n}: OR-Tools needs every "
                f"tour's scaled cost <= 2^62; use max_value <= {MAX_TOUR_SUM // n}",
            )
        manager = pywrapcp.RoutingIndexManager(n, 1, start)
        routing = pywrapcp.RoutingModel(manager)
        rows = transit_rows(instance.costs, scaled)
        transit = routing.RegisterTransitMatrix(rows)
        del rows  # OR-Tools holds its own int64 copy now: the lists' memory is free for the search
        routing.SetArcCostEvaluatorOfAllVehicles(transit)

        search = pywrapcp.DefaultRoutingSearchParameters()
        search.first_solution_strategy = getattr(
            routing_enums_pb2.FirstSolutionStrategy, params.first_solution
        )
        search.local_search_metaheuristic = getattr(
            routing_enums_pb2.LocalSearchMetaheuristic, params.metaheuristic
        )
        if budget.max_iterations is not None:
            search.solution_limit = int(budget.max_iterations)
        if budget.time_limit is not None:
            ms = int(1000 * max(0.001, budget.remaining() - _READOUT_MARGIN_S))
            search.time_limit.FromMilliseconds(max(1, ms))

        history: list[tuple[float, float]] = []

        def record() -> None:
            value = routing.CostVar().Value() / scaled.factor + n * scaled.shift
            history.append((budget.elapsed(), float(value)))

        routing.AddAtSolutionCallback(record)

        if initial_tour is not None:
            t = np.asarray(initial_tour, dtype=np.int64)
            k = int(np.flatnonzero(t == start)[0])
            route = np.roll(t, -k)[1:].tolist()  # the depot is implicit at both ends
            assignment = routing.ReadAssignmentFromRoutes([route], True)
            if assignment is None:
                raise RuntimeError("OR-Tools rejected the initial tour")
            solution = routing.SolveFromAssignmentWithParameters(assignment, search)
        else:
            solution = routing.SolveWithParameters(search)

        status_name = _status_name(routing)
        if solution is None:
            return SolverOutput(
                tour=None,
                status=Status.NO_SOLUTION,
                stop_reason=StopReason.TIME_LIMIT if budget.time_up() else StopReason.ERROR,
                message=f"OR-Tools routing found no solution ({status_name})",
            )
        tour = []
        index = routing.Start(0)
        while not routing.IsEnd(index):
            tour.append(manager.IndexToNode(index))
            index = solution.Value(routing.NextVar(index))
        if budget.max_iterations is not None and len(history) >= budget.max_iterations:
            stop = StopReason.ITERATION_LIMIT
        elif budget.time_limit is not None and budget.elapsed() >= 0.95 * budget.time_limit:
            stop = StopReason.TIME_LIMIT
        else:
            stop = StopReason.COMPLETED  # a local optimum (no metaheuristic) or an exhausted search
        return SolverOutput(
            tour=np.asarray(tour, dtype=np.int64),
            status=Status.FEASIBLE,
            stop_reason=stop,
            iterations=len(history),
            history=history,
            message=f"OR-Tools {status_name}; scale factor {scaled.factor:g}; deterministic (seed unused)",
        )


@dataclass(frozen=True)
class TransitScaling:
    """How :func:`transit_rows` scales a matrix: ``rint((c - shift) * factor)`` off the
    diagonal, 0 on it; the same numbers as :func:`covtsp.solvers._scaling.scale_costs`
    (its rule for ``factor`` and ``shift``), found without its n x n temporaries."""

    factor: float
    shift: float
    top: float
    """the largest scaled off-diagonal arc"""


def _row_blocks(n: int) -> list[tuple[int, int]]:
    step = max(1, _BLOCK // max(n, 1))
    return [(lo, min(n, lo + step)) for lo in range(0, n, step)]


def _off_diagonal(block: np.ndarray, lo: int, fill: float) -> np.ndarray:
    """A copy of the row block ``block`` (rows ``lo..``) with its diagonal cells set to ``fill``."""
    out = np.array(block, dtype=np.float64)
    r = np.arange(out.shape[0])
    out[r, lo + r] = fill
    return out


def transit_scaling(costs: np.ndarray, max_value: int) -> TransitScaling:
    """:func:`~covtsp.solvers._scaling.scale_costs`' factor and shift for ``costs``, by
    passes over blocks of rows (no n x n temporary; at n = 13,509 its temporaries were
    several copies of the 1.46 GB matrix)."""
    n = costs.shape[0]
    blocks = _row_blocks(n)
    low = min(float(_off_diagonal(costs[lo:hi], lo, np.inf).min()) for lo, hi in blocks) if n > 1 else 0.0
    shift = min(0.0, low)
    top, integral = 0.0, True
    with np.errstate(over="ignore"):
        for lo, hi in blocks:
            shifted = _off_diagonal(costs[lo:hi], lo, shift) - shift
            top = max(top, float(shifted.max()))
            integral = integral and bool(np.array_equal(shifted, np.round(shifted)))
    if not np.isfinite(top):
        raise ValueError("cost range too large to scale to integers (max - min arc overflows)")
    factor = 1.0
    if top > 0 and not (integral and top <= max_value):
        with np.errstate(over="ignore"):
            factor = max_value / top
        if not np.isfinite(factor):
            factor = 2.0**1000  # subnormal costs: every arc rounds to 0, as scale_costs does
    return TransitScaling(float(factor), shift, float(np.rint(top * factor)))


def transit_rows(costs: np.ndarray, scaling: TransitScaling) -> list[list[int]]:
    """The scaled costs as the list of lists of Python ints ``RegisterTransitMatrix`` takes
    (it refuses numpy arrays and lazy sequences), built row by row from the float matrix.

    The ints are shared per value (a table of ``top + 1`` int objects, when ``top <=``
    :data:`SHARED_INTS_MAX`), so the lists cost a pointer a cell, not a pointer and a
    28-byte int: at n = 13,509, 1.46 GB instead of 6.6 GB."""
    n = costs.shape[0]
    table = None
    if scaling.top <= SHARED_INTS_MAX:
        table = np.empty(int(scaling.top) + 1, dtype=object)
        table[:] = range(int(scaling.top) + 1)
    rows: list[list[int]] = []
    with np.errstate(over="ignore"):
        for i in range(n):
            ints = np.rint((costs[i] - scaling.shift) * scaling.factor).astype(np.int64)
            ints[i] = 0
            rows.append(table[ints].tolist() if table is not None else ints.tolist())
    return rows


def _status_name(routing: object) -> str:
    """The routing status as its enum name (ROUTING_SUCCESS, ...) for messages."""
    from ortools.constraint_solver import routing_enums_pb2

    try:
        code = int(routing.status())  # type: ignore[attr-defined]
        return routing_enums_pb2.RoutingSearchStatus.Value.Name(code)
    except Exception:  # noqa: BLE001 - only used in messages
        return "status unknown"


__all__ = ["MATRIX_COPIES", "ORToolsRouting", "TransitScaling", "transit_rows", "transit_scaling"]
