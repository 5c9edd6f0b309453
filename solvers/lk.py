"""``lk``: a variable-depth local search for asymmetric costs (reversal-free, exact deltas).

Chains of reversal-free 3-opt steps (Kanellakis-Papadimitriou style, see
:mod:`covtsp.solvers._lk_kernels`) to ``max_depth`` steps, on candidate lists of the
arcs with the smallest reduced costs of the assignment problem, with don't-look bits.
From nearest neighbour (or a given tour) it runs to a local optimum; with ``kicks``
it then keeps kicking the tour with short random double bridges and repairing it
with the same search around the kick, keeping a kicked tour only when it is not
worse (iterated LK, as in Johnson and McGeoch's ILK), until the budget or the kick
count ends the run.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, Literal

import numpy as np

from covtsp.context import make_context
from covtsp.instance import Instance
from covtsp.solver import Capabilities, SolveContext, SolverOutput, Status, StopReason

if TYPE_CHECKING:
    from covtsp.assignment import AssignmentResult


def reduced_cost_candidates(ap: AssignmentResult, k: int, *, cols: bool = False) -> tuple:
    """Assignment duals ``(u, v)``, the ``k`` out-arcs of smallest reduced cost per node and
    the assignment bound, from the assignment solution ``ap`` the harness handed in
    (:attr:`covtsp.solver.SolveContext.assignment`; ``ap.costs`` is the matrix).

    The reduced cost of arc ``(i, j)`` is ``c[i, j] - u[i] - v[j] >= 0``, zero on the
    optimal assignment's arcs; ``cand[i]`` lists ``j != i`` by increasing reduced cost
    (ties by node id); the bound is the optimal assignment's cost (a lower bound on
    every tour). With ``cols``, the assignment itself (successor of each node) is
    returned fifth.
    """
    from covtsp.solvers import _neighbour_kernels as nk
    from covtsp.solvers._local_search import IN_PLACE_LISTS_N, cheapest

    costs = np.ascontiguousarray(ap.costs, dtype=np.float64)
    n = costs.shape[0]
    u = np.ascontiguousarray(ap.u, dtype=np.float64)
    v = np.ascontiguousarray(ap.v, dtype=np.float64)
    k = max(1, min(int(k), n - 1))
    if n <= IN_PLACE_LISTS_N:  # as recorded (see _local_search.neighbour_lists)
        rc = costs - u[:, None]
        rc -= v[None, :]
        np.fill_diagonal(rc, np.inf)
        cand = cheapest(rc, k)
    else:
        cand = np.empty((n, k), dtype=np.int64)
        nk.cheapest_reduced(costs, u, v, cand)  # no n x n matrix of reduced costs
    if cols:
        return u, v, cand, float(ap.value), ap.cols
    return u, v, cand, float(ap.value)


class LKWork:
    """The search's read-only inputs (:class:`~covtsp.solvers._lk_kernels.ChainSpace`) and
    work arrays (:class:`~covtsp.solvers._lk_kernels.ChainWork`) for one instance, reused
    across calls, built on its assignment solution ``ap`` (the matrix is ``ap.costs``)."""

    def __init__(self, ap: AssignmentResult, candidates: int, max_depth: int) -> None:
        from covtsp.solvers._lk_kernels import ChainSpace, ChainWork
        from covtsp.solvers._local_search import move_eps

        self.costs = np.ascontiguousarray(ap.costs, dtype=np.float64)
        n = self.costs.shape[0]
        self.n = n
        self.u, self.v, self.cand, self.bound, self.cols = reduced_cost_candidates(ap, candidates, cols=True)
        self.eps = move_eps(self.costs)
        self.max_depth = max(1, int(max_depth))
        self.space = ChainSpace(self.costs, self.u, self.v, self.cand, self.eps, self.max_depth)
        self.work = ChainWork.empty(n, self.max_depth)
        self.pos, self.queue, self.inq, self.qs = self.work.pos, self.work.queue, self.work.inq, self.work.qs
        self.gain = np.zeros(1)
        self.info = np.zeros(1, dtype=np.int64)

    def call(self, kernel: Callable[..., Any], tour: np.ndarray, *rest: Any) -> Any:
        """``kernel`` (:func:`lk_run` or :func:`lk_kicks`) on ``tour``: the space, ``tour``,
        the work arrays (with ``tour``'s position array), then ``rest``."""
        return kernel(self.space, tour, self.work, *rest)


class LK:
    """Variable-depth reversal-free local search for the ATSP (see the module docstring)."""

    name: ClassVar[str] = "lk"
    capabilities: ClassVar[Capabilities] = Capabilities(
        seeded=True,
        honours_time_limit=True,
        uses_iterations=True,
        uses_initial_tour=True,
        assignment="always",
        summary="variable-depth ATSP local search (reversal-free 3-opt chains, reduced-cost candidates)",
    )

    @dataclass(frozen=True)
    class Params:
        #: candidate out-arcs per node (smallest assignment reduced costs)
        candidates: int = 8
        #: longest chain, in 3-opt steps (a chain of d steps is a (2d + 1)-opt move)
        max_depth: int = 10
        #: first-step alternatives tried: t among the first breadth1 candidates ...
        breadth1: int = 5
        #: ... and u1 among the first breadth2
        breadth2: int = 3
        #: construction used when no initial tour is given ("patch": the optimal assignment's
        #: cycles patched into one tour, Karp's method)
        start: Literal["greedy", "greedy-edge", "patch"] = "greedy"
        #: kicks after the first local optimum (-1: until the time limit when one is given,
        #: else none; 0: none)
        kicks: int = -1
        #: longest segment moved by a kick
        kick_segment: int = 50

        def __post_init__(self) -> None:
            for key in ("candidates", "max_depth", "breadth1", "breadth2", "kick_segment"):
                if getattr(self, key) < 1:
                    raise ValueError(f"{key} must be >= 1, got {getattr(self, key)}")
            if self.kicks < -1:
                raise ValueError(f"kicks must be -1 (until the time limit), 0 or more, got {self.kicks}")

    def warmup(self) -> None:
        from covtsp import assignment

        assignment.warmup()
        rng = np.random.default_rng(0)
        for writeable in (True, False):
            c = rng.random((12, 12))
            np.fill_diagonal(c, 0.0)
            c.flags.writeable = writeable
            inst = Instance("warmup", c)
            for start in ("greedy", "patch"):
                self.solve(make_context(inst, self.Params(kicks=3, start=start), rng=rng, assignment=True))

    def solve(self, ctx: SolveContext) -> SolverOutput:
        instance, budget, rng, initial_tour = ctx.instance, ctx.budget, ctx.rng, ctx.initial_tour
        params: LK.Params = ctx.params
        from covtsp.solvers import _lk_kernels as lk
        from covtsp.solvers.two_opt import start_tour
        from covtsp.tour import tour_cost

        assert ctx.assignment is not None  # declared: Capabilities(assignment="always")
        costs = np.ascontiguousarray(instance.costs)
        w = LKWork(ctx.assignment, params.candidates, params.max_depth)
        if initial_tour is None and params.start == "patch":
            from covtsp.solvers import _ga_kernels as gk
            from covtsp.solvers._local_search import neighbour_lists

            succ = np.array(w.cols, dtype=np.int64)
            nbr_in = neighbour_lists(w.costs, params.candidates)[1]
            gk.patch_cycles(w.costs, succ, w.cand, nbr_in, gk.SubtourWork.empty(w.n), False)
            tour = np.zeros(w.n, dtype=np.int64)
            gk.succ_to_tour(succ, tour, instance.start)
        else:
            tour = np.array(start_tour(instance, params.start, initial_tour), dtype=np.int64)
        history = [(budget.elapsed(), tour_cost(costs, tour))]
        state = np.array([rng.integers(1, 2**63 - 1)], dtype=np.uint64)
        deadline = budget.deadline()
        cap = budget.max_iterations
        moves = 0
        kicks = 0
        stop = StopReason.COMPLETED

        def run(chunk: int = 500) -> bool:
            """Search from the queued nodes; False when the budget cut it short."""
            nonlocal moves
            while w.qs[1] > 0:
                if (cap is not None and moves >= cap) or time.perf_counter() >= deadline:
                    return False
                step = chunk if cap is None else min(chunk, cap - moves)
                moves += w.call(
                    lk.lk_run,
                    tour,
                    params.breadth1,
                    params.breadth2,
                    step,
                    w.gain,
                    w.info,
                )
            return True

        from covtsp.solvers._local_search import fill_pos, queue_nodes

        fill_pos(tour, w.pos)
        finished = True
        while True:  # sweeps over every node until one applies no move (a true local optimum)
            before = moves
            queue_nodes(tour, w.queue, w.inq, w.qs)
            if not run():
                finished = False
                break
            if moves == before:
                break
        cost = tour_cost(costs, tour)
        history.append((budget.elapsed(), cost))
        if not finished:
            stop = StopReason.TIME_LIMIT if time.perf_counter() >= deadline else StopReason.ITERATION_LIMIT
        elif params.kicks != 0 and instance.n >= 8 and not (params.kicks < 0 and budget.time_limit is None):
            stop, kicks, moves = _kick_phase(ctx, w, tour, cost, moves, state, history)
        return SolverOutput(
            tour=tour,
            status=Status.FEASIBLE,
            stop_reason=stop,
            history=history,
            iterations=moves + kicks,
            message=f"{moves} improving chains, {kicks} kicks",
        )


def _kick_phase(
    ctx: SolveContext,
    w: LKWork,
    tour: np.ndarray,
    cost: float,
    moves: int,
    state: np.ndarray,
    history: list[tuple[float, float]],
) -> tuple[StopReason, int, int]:
    """Kick ``tour`` (a local optimum of cost ``cost`` after ``moves`` chains) and repair it
    until the kick count or the budget ends the run; returns (why, kicks, chains)."""
    from covtsp.solvers import _lk_kernels as lk
    from covtsp.tour import tour_cost

    params: LK.Params = ctx.params
    deadline = ctx.budget.deadline()
    cap = ctx.budget.max_iterations
    # kicks in chunks so that the clock is checked every few milliseconds
    chunk = max(1, 20_000 // w.n)
    steps_cap = np.iinfo(np.int64).max if cap is None else cap
    kick = lk.Kicks(
        state=state,
        segment=params.kick_segment,
        max_steps=steps_cap,
        best=np.empty_like(tour),
        kicked=np.zeros(6, dtype=np.int64),
        counts=np.array([0, moves], dtype=np.int64),
    )
    counts = kick.counts
    stop = StopReason.COMPLETED
    while True:
        if params.kicks >= 0 and counts[0] >= params.kicks:
            break
        if counts[0] + counts[1] >= steps_cap or time.perf_counter() >= deadline:
            stop = StopReason.TIME_LIMIT if time.perf_counter() >= deadline else StopReason.ITERATION_LIMIT
            break
        todo = chunk if params.kicks < 0 else min(chunk, params.kicks - int(counts[0]))
        new = w.call(lk.lk_kicks, tour, params.breadth1, params.breadth2, w.gain, w.info, kick, todo, cost)
        if new < cost - w.eps:
            history.append((ctx.budget.elapsed(), tour_cost(ctx.instance.costs, tour)))
        cost = new
    return stop, int(counts[0]), int(counts[1])


__all__ = ["LK", "LKWork", "reduced_cost_candidates"]
