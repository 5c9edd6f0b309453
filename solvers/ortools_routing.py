"""OR-Tools RoutingModel adapter: one vehicle from the start depot, local search.

The routing library only takes integer arc costs: the matrix is scaled inside this
adapter by the rule of :func:`covtsp.solvers._scaling.scale_costs` (integral matrices
unchanged; float matrices scaled so that the largest arc becomes ``max_value`` = 10^6 by
default, i.e. scale factor ``10^6 / max arc``, with a shift when arcs are negative), one
row at a time. The harness recomputes the returned tour's cost on the original float
matrix.

Memory: OR-Tools keeps its own int64 copy of the scaled matrix (one copy beside the
instance's). Its Python binding only takes a list of lists of Python ints, which would be
one more copy (8 bytes a cell in pointers alone); :func:`register_transit_matrix` hands it
one row list that refills itself while OR-Tools converts it, so only one row of Python
ints exists at any time (see :class:`_RowFeeder`, checked by :func:`check_registered`).

OR-Tools routing search is deterministic and takes no random seed: the harness's
generator is not used (capabilities ``seeded=False``). Under a time limit the result
still depends on how far the search got; with ``max_iterations`` (mapped to the
search's ``solution_limit``) the run is reproducible. The guided-local-search
metaheuristic never stops by itself, so the solver needs a budget.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import numpy as np

from covtsp.solver import Budget, Capabilities, SolveContext, SolverOutput, Status, StopReason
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
#: OR-Tools' int64 copy of the scaled matrix (its rows reach it one at a time, see
#: :func:`register_transit_matrix`) and the search's own tables, which grow with the run
#: (measured with ``/usr/bin/time -v`` over 10 s runs, beyond the matrix and the
#: interpreter: 1.16 x at n = 13,509, 1.55 x at n = 4,461; benchmarks/README.md)
MATRIX_COPIES = 1.5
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
        # measured on usa13509 and fnl4461 (benchmarks/README.md, "Big TSPLIB files")
        matrix_copies=MATRIX_COPIES,
        matrix_copies_reason="OR-Tools' own int64 copy of the scaled costs and its search's tables",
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
        from ortools.constraint_solver import pywrapcp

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
        routing.SetArcCostEvaluatorOfAllVehicles(register_transit_matrix(routing, instance.costs, scaled))
        search = _search_parameters(params, budget)
        routing.CloseModelWithParameters(search)
        check_registered(routing, manager, instance.costs, scaled)
        setup_s = budget.elapsed()
        if budget.time_limit is not None:  # the search gets what the setup left
            search.time_limit.FromMilliseconds(max(1, int(1000 * (budget.remaining() - _READOUT_MARGIN_S))))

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
        timing = _timing_note(setup_s, history, budget.elapsed(), budget.time_limit)
        if solution is None:
            return SolverOutput(
                tour=None,
                status=Status.NO_SOLUTION,
                stop_reason=StopReason.TIME_LIMIT if budget.time_up() else StopReason.ERROR,
                message=f"OR-Tools routing found no solution ({status_name}); {timing}",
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
            message=f"OR-Tools {status_name}; scale factor {scaled.factor:g}; deterministic (seed unused); "
            + timing,
        )


def _search_parameters(params: ORToolsRouting.Params, budget: Budget) -> Any:
    """OR-Tools' search parameters for ``params`` and the budget's iteration limit (the time
    limit is set once the model is built: the search gets what is left of it)."""
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2

    search = pywrapcp.DefaultRoutingSearchParameters()
    search.first_solution_strategy = getattr(routing_enums_pb2.FirstSolutionStrategy, params.first_solution)
    search.local_search_metaheuristic = getattr(
        routing_enums_pb2.LocalSearchMetaheuristic, params.metaheuristic
    )
    if budget.max_iterations is not None:
        search.solution_limit = int(budget.max_iterations)
    return search


def _timing_note(
    setup_s: float, history: list[tuple[float, float]], total_s: float, limit: float | None
) -> str:
    """Where the run's time went, for the result's message: building the model (the cost
    matrix handed to OR-Tools), OR-Tools' first tour, and an overrun of the time limit."""
    first = history[0][0] if history else None
    tour = "no tour" if first is None else f"first tour at {first:.2f} s"
    note = f"model built in {setup_s:.2f} s, {tour}"
    if limit is not None and total_s > limit + 1.0:
        if setup_s >= limit:
            why = "building the model took longer than the limit"
        elif first is None or first > limit:
            why = "OR-Tools' first-solution heuristic does not stop at the limit"
        else:
            why = "OR-Tools stopped late"
        note += f"; {total_s:.1f} s in all, past the {limit:g} s limit: {why}"
    return note


@dataclass(frozen=True)
class TransitScaling:
    """How :func:`transit_row` scales a matrix: ``rint((c - shift) * factor)`` off the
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


def _off_diagonal_rows(costs: np.ndarray, lo: int, hi: int) -> np.ndarray:
    """A copy of rows ``lo..hi-1`` with each diagonal cell replaced by the next cell of its
    row: an off-diagonal value, so the off-diagonal cells' min, max and integrality stay."""
    out = np.array(costs[lo:hi], dtype=np.float64)
    r = np.arange(hi - lo)
    out[r, lo + r] = out[r, (lo + r + 1) % costs.shape[0]]
    return out


def transit_scaling(costs: np.ndarray, max_value: int) -> TransitScaling:
    """:func:`~covtsp.solvers._scaling.scale_costs`' factor and shift for ``costs``, by one
    pass over blocks of rows (a second one for integrality when arcs are negative); no
    n x n temporary (at n = 13,509 scale_costs' were several copies of the 1.46 GB matrix)."""
    blocks = _row_blocks(costs.shape[0])
    low, high, integral = np.inf, -np.inf, True
    for lo, hi in blocks:
        block = _off_diagonal_rows(costs, lo, hi)
        low, high = min(low, float(block.min())), max(high, float(block.max()))
        integral = integral and bool(np.array_equal(block, np.round(block)))
    shift = min(0.0, low)
    with np.errstate(over="ignore"):
        top = max(0.0, high - shift)  # = the largest shifted arc: x - shift is monotonic in x
        if shift != 0.0:  # x - shift may be integral when x is not, and the other way round
            integral = all(
                np.array_equal(shifted, np.round(shifted))
                for shifted in (_off_diagonal(costs[lo:hi], lo, shift) - shift for lo, hi in blocks)
            )
    if not np.isfinite(top):
        raise ValueError("cost range too large to scale to integers (max - min arc overflows)")
    factor = 1.0
    if top > 0 and not (integral and top <= max_value):
        with np.errstate(over="ignore"):
            factor = max_value / top
        if not np.isfinite(factor):
            factor = 2.0**1000  # subnormal costs: every arc rounds to 0, as scale_costs does
    return TransitScaling(float(factor), shift, float(np.rint(top * factor)))


def _scaled(values: np.ndarray, scaling: TransitScaling) -> np.ndarray:
    """``values`` as OR-Tools' integers: ``rint((c - shift) * factor)``, int64."""
    with np.errstate(over="ignore"):
        return np.rint((values - scaling.shift) * scaling.factor).astype(np.int64)


def transit_row(costs: np.ndarray, scaling: TransitScaling, i: int) -> np.ndarray:
    """Row ``i`` of the scaled integer matrix (int64, 0 on the diagonal)."""
    ints = _scaled(costs[i], scaling)
    ints[i] = 0
    return ints


class _RowFeeder:
    """The first cell of the one row list that ``RegisterTransitMatrix`` is handed ``n`` times.

    OR-Tools' SWIG typemap for ``vector<vector<int64_t>>`` (ortools/util/python/vector.swig,
    the by-value ``PY_LIST_LIST_INPUT_TYPEMAP``) wants a real list of real lists and reads
    them with ``PyList_GetItem``: no lazy sequence, iterator or numpy array gets through.
    It converts row by row, cell by cell in order, each cell with ``PyLong_AsLong``, which
    calls ``__index__`` on an object that is not an int. So the outer list holds the same
    row list ``n`` times; the row's cell 0 is this object, and converting it (the first
    thing done for every row) writes the next row's Python ints into cells ``1..n-1``
    before the typemap reads them. Only one row of Python ints ever exists, instead of
    ``n^2`` pointers (1.46 GB at n = 13,509) and their int objects.
    """

    __slots__ = ("costs", "scaling", "row", "next")

    def __init__(self, costs: np.ndarray, scaling: TransitScaling, row: list[object]) -> None:
        self.costs, self.scaling, self.row, self.next = costs, scaling, row, 0

    def __index__(self) -> int:
        i, n = self.next, len(self.row)
        if i >= n:
            raise RuntimeError(f"OR-Tools read the transit matrix's first column more than n = {n} times")
        ints = transit_row(self.costs, self.scaling, i)
        self.row[1:] = ints[1:].tolist()
        self.next = i + 1
        return int(ints[0])


def register_transit_matrix(routing: object, costs: np.ndarray, scaling: TransitScaling) -> int:
    """``routing.RegisterTransitMatrix`` on the scaled ``costs``, one row of Python ints at a
    time (:class:`_RowFeeder`); returns the transit callback's index.

    Raises ``RuntimeError`` when the binding did not read the rows one by one, in order
    (a different OR-Tools typemap): the matrix it holds would then be wrong."""
    n = costs.shape[0]
    row: list[object] = [0] * n
    feeder = _RowFeeder(costs, scaling, row)
    row[0] = feeder
    try:
        transit = int(routing.RegisterTransitMatrix([row] * n))  # type: ignore[attr-defined]
    finally:
        row.clear()  # drops the feeder's reference cycle with the row
    if feeder.next != n:
        raise RuntimeError(
            f"OR-Tools' RegisterTransitMatrix read {feeder.next} rows of {n} through the row "
            "feeder: this OR-Tools version converts the matrix differently; the costs it holds "
            "are not the instance's"
        )
    return transit


def check_registered(routing: object, manager: object, costs: np.ndarray, scaling: TransitScaling) -> None:
    """Compare the arc costs the closed ``routing`` model holds with the scaled ``costs`` on
    ``2n`` cells (every row, two columns each); raise ``RuntimeError`` on the first that
    differs. A guard against a binding that read :func:`register_transit_matrix`'s rows
    otherwise than one by one (2n calls into OR-Tools: milliseconds)."""
    n = costs.shape[0]
    rows = np.repeat(np.arange(n), 2)
    cols = (rows + np.tile([1, max(1, n // 2)], n)) % n
    want = _scaled(costs[rows, cols], scaling)
    start = manager.GetStartIndex(0)  # type: ignore[attr-defined]
    depot = manager.IndexToNode(start)  # type: ignore[attr-defined]
    end = routing.End(0)  # type: ignore[attr-defined]
    for i, j, w in zip(rows.tolist(), cols.tolist(), want.tolist(), strict=True):
        to = end if j == depot else manager.NodeToIndex(j)  # type: ignore[attr-defined]
        got = routing.GetArcCostForVehicle(manager.NodeToIndex(i), to, 0)  # type: ignore[attr-defined]
        if got != w:
            raise RuntimeError(
                f"OR-Tools holds arc cost {got} for arc ({i}, {j}), the scaled matrix {w}: its "
                "RegisterTransitMatrix did not read the rows one by one as this adapter expects"
            )


def _status_name(routing: object) -> str:
    """The routing status as its enum name (ROUTING_SUCCESS, ...) for messages."""
    from ortools.constraint_solver import routing_enums_pb2

    try:
        code = int(routing.status())  # type: ignore[attr-defined]
        return routing_enums_pb2.RoutingSearchStatus.Value.Name(code)
    except Exception:  # noqa: BLE001 - only used in messages
        return "status unknown"


__all__ = [
    "MATRIX_COPIES",
    "ORToolsRouting",
    "TransitScaling",
    "check_registered",
    "register_transit_matrix",
    "transit_row",
    "transit_scaling",
]
