"""The paper's solver: a memetic genetic algorithm for the (A)TSP.

Population of tours built by randomised nearest neighbour + local search;
each generation pairs the members along a random permutation and lets every pair
(A, B) produce offspring by edge assembly crossover for directed tours (EAX,
see :mod:`covtsp.solvers._ga_kernels`); the best offspring gets a local search
started at the arcs that changed (the memetic step) and replaces A when it is
cheaper (selection by local replacement; the best member is only ever replaced
by a cheaper tour, i.e. elitism). When a whole generation improves nothing the
population has converged: every member but the best is mutated by a random
double bridge (a reversal-free 4-opt kick) followed by local search, which
restores diversity around good tours. After a long stall the population is rebuilt (above
2,000 nodes around the best member, which it keeps).

The memetic step (and the search that builds the initial population) is by default,
from n = 200 on, the variable-depth reversal-free search of :mod:`covtsp.solvers.lk`:
on asymmetric costs on the arcs of smallest assignment reduced cost (the initial tours
are then the patched optimal assignment with random double bridges), each tour it leaves
(up to 2,000 nodes) polished by or-opt / or-3opt and 2-opt moves re-costed in the
reversed direction; on symmetric costs
on the alpha-nearest neighbours of the 1-tree (:mod:`covtsp.solvers._candidates`): up to
2,000 nodes the Lin-Kernighan chains of 2-opt and sequential 3-opt moves
(:mod:`covtsp.solvers._lk2_kernels`), up to 5,000 nodes the chains of 2-opt moves in the
generations and the reversal-free chains priced by the Held-Karp penalties for the initial
tours, beyond them the reversal-free chains alone, each tour it leaves polished by the
or-opt / or-3opt / 2-opt search; the population is then small (20 members with the 2-opt /
3-opt chains, 50 from 2,001 to 5,000 nodes, 30 beyond: each child's step is dear, and more
generations win). EAX's subtours are
merged by 2-arc exchanges, on symmetric costs also with one subtour walked backwards.
Below n = 200 the step is or-opt + or-3opt (+ 2-opt on symmetric costs);
``memetic="or-opt"`` / ``"lk"`` choose one whatever the instance. On symmetric costs the
local search's neighbour lists are the alpha-nearest neighbours too
(``candidates="nearest"``: the cheapest ones). The penalties are those of the harness's
Held-Karp bound when it brings them, else ga runs a short ascent of its own inside its
budget.
A lower bound also ends a run whose best tour meets it (nothing left to gain): the
assignment bound on asymmetric costs (computed for the candidates anyway), the
harness's Held-Karp bound on symmetric ones.

Default stopping rule (``stall_generations=-1``): when the budget is the harness's
default (``Budget.default``: the caller gave no time limit and no ``max_iterations``, as
``covtsp plan`` runs ga) or there is no budget at all, a run also ends after
``max(20, n // 10)`` generations without a better tour, so small instances return at
once; a budget given explicitly (any time limit, even the default's 10 s, or
``max_iterations``) runs to the end of that budget.

Everything random runs in the compiled kernels on a generator seeded from the
``rng`` the harness passes in, and only the generation count decides when a run
with ``max_iterations`` alone stops, so the same seed and ``max_iterations``
give the identical tour.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar, Literal, NamedTuple

import numpy as np

from covtsp.context import make_context
from covtsp.instance import Instance, read_only
from covtsp.solver import Budget, Capabilities, SolveContext, SolverOutput, Status, StopReason

if TYPE_CHECKING:
    from covtsp.solvers._ga_kernels import Memetic
    from covtsp.solvers._local_search import SearchSpace

#: smallest n at which ``memetic="auto"`` uses lk (asymmetric costs) and ``init="auto"`` builds
#: the population from the patched assignment. Below it or-opt + NN find the TSPLIB optima
#: sooner (p43 0.01 s against 0.09 s with lk, kro124p 0.05 s against 0.15 s), and kicked copies
#: of one patched tour are too alike (ftv35 / ftv38 stalled 0.13 % above the optimum); from it
#: on lk + patching are ahead (rbg323: 0.19 s to the optimum against 0.72 s)
LK_FROM = 200
#: whether ``memetic="auto"`` uses lk on symmetric costs too (from LK_FROM nodes)
SYM_LK = True
#: largest n at which ``sym_move="auto"`` uses the 2-opt Lin-Kernighan chains: each step
#: reverses a path on the array tour (O(n)); measured at n = 1,000 (smat, at 25 CPU s:
#: +3.3 % over the Held-Karp bound against +6.8 % with the reversal-free chains; tsmat
#: +0.25-0.38 % against +0.60-0.66 %), not above 2,000 nodes, where the reversal-free
#: chains stay
LK2_UP_TO = 2000
#: above LK2_UP_TO and up to this many nodes ``sym_move="auto"`` uses the 2-opt chains in
#: the generations too: a reversal of the shorter side is at most n / 2 = 2,500 entries,
#: cheap beside the offspring's own O(n) conversions (fnl4461, 60 s, one core, seed 1:
#: +0.36 % over the optimum against +0.49 % with the reversal-free chains); the initial
#: tours (and the rebuilt ones of a restart) still take the reversal-free chains, five
#: times cheaper from a nearest-neighbour tour (0.04 s against 0.2 s per member). Not at
#: usa13509 (n = 13,509, reversals of up to 6,750 entries: not measured)
LK2_BIG_UP_TO = 5000
#: asymmetric costs: up to this many nodes the lk step's tours are polished by the or-opt /
#: or-3opt search and 2-opt moves whose reversed path is re-costed in its new direction
#: (prefix sums, O(n) per applied move); lk's chains never reverse a path, and on costs
#: that are symmetric on many arcs (stilt: the sup norm of the horizontal and the tilted
#: vertical move) a reversal is often cheap. stilt n = 1,000 (instance seed 301, 30 s,
#: seeds 1-3): 24,845,275 / 24,810,756 / 24,805,655 without, 24,720,762 / 24,733,060 /
#: 24,696,001 with (lkh 24,719,156); amat the same tour, coin 450,126 -> 449,732. Not
#: measured above 2,000 nodes, where the O(n) refresh per move grows
ASYM_POLISH_UP_TO = 2000
#: population of the lk step on symmetric costs (at most; n = 1,000 at 25 CPU s, tsmat
#: instance seeds 1 / 2: 100 members +0.81 / +0.45 % over the bound, 50: +0.44 / +0.25 %,
#: 30: +0.38 / +0.25 %, 20: +0.23 / +0.36 %; smat 100: +4.7 %, 30: +3.3 %, 20: +3.0 %)
SYM_LK_POPULATION = 30
#: the same between LK2_UP_TO and LK2_BIG_UP_TO nodes (fnl4461, 60 s, one core each,
#: 2-opt chains, restarts keeping the best: seed 2 50 members +0.27 %, 30: +0.35 %; seed 3
#: 50: +0.31 %, 30: +0.27 %, a wash; 30 members converge after 15-30 s of the 60, 50 keep
#: gaining until 55-58 s)
SYM_LK_POPULATION_BIG = 50
#: ``restart_keeps_best=None`` keeps the best member in a rebuilt population above this
#: many nodes: there a population converges long before the limit (fnl4461, 30 members,
#: 60 s: the last gain at 14.6 s, then 10 restarts whose independent populations never
#: came near the best tour kept aside), while a rebuilt population around the best tour
#: brings it fresh edges (seed 1: +0.28 % against +0.36 %)
KEEP_BEST_ABOVE = 2000
#: the 2-opt / 3-opt Lin-Kernighan chains (up to LK2_UP_TO nodes): population and the
#: breadth of the chains' first two steps. The 3-opt steps make each child's step dear
#: (smat n = 1,000, breadth 5 / 3: ~60 ms a child, 2 generations in 12 s after the initial
#: population); at 30 s, instance seed 301, gaps over the Held-Karp bound (one solver seed,
#: a shared machine): breadth 5 / 3 and 30 members +2.35 % (at 20 s), 5 / 1 and 30
#: +2.2-2.4 %, 5 / 1 and 20 +2.1 %, 3 / 1 and 20 +1.6-2.0 % (3 seeds), 3 / 1 and 14
#: +1.8-1.9 %, 2 / 1 and 20 +2.0 %; the 2-opt steps alone (breadth 5 / 3, 30 members):
#: +3.5 % (beside lkh)
LK2_POPULATION = 20
LK2_BREADTH = (3, 1)
#: ga's own Held-Karp ascent for the alpha-nearness candidates (when the harness's bound
#: brings no penalties): this share of the time limit, at most this many seconds; without a
#: time limit this many iterations
OWN_ASCENT_SHARE = 0.05
OWN_ASCENT_SECONDS = 3.0
OWN_ASCENT_ITERATIONS = 100


class GeneticAlgorithm:
    """Memetic GA with directed EAX crossover, double-bridge mutation and local search."""

    name: ClassVar[str] = "ga"
    capabilities: ClassVar[Capabilities] = Capabilities(
        seeded=True,
        uses_initial_tour=True,
        honours_time_limit=True,
        uses_iterations=True,
        needs_budget=True,
        assignment="asymmetric",
        summary="memetic GA: directed EAX + lk (ATSP) or or-opt/2-opt local search (the paper's solver)",
    )

    @dataclass(frozen=True)
    class Params:
        #: population size (0: automatic, from n)
        population: int = 0
        #: offspring evaluated per pair (E-sets tried)
        children: int = 30
        #: neighbour-list length for local search and subtour merging (nearest neighbours)
        neighbours: int = 10
        #: candidate lists on symmetric costs: "alpha" the alpha-nearest neighbours of the
        #: 1-tree under the Held-Karp penalties (:mod:`covtsp.solvers._candidates`), "nearest"
        #: the ``neighbours`` cheapest; "auto" alpha on symmetric costs (asymmetric: nearest)
        candidates: Literal["auto", "alpha", "nearest"] = "auto"
        #: alpha-nearest neighbours per node
        alpha_neighbours: int = 5
        #: local search on the initial tours and on every pair's best offspring
        local_search: bool = True
        #: randomised nearest neighbour picks among this many cheapest unvisited successors
        greed: int = 3
        #: stop after this many generations without a better best tour (0: never; -1: automatic,
        #: max(20, n // 10) under the harness's default budget, else never)
        stall_generations: int = -1
        #: memetic step: "lk" the variable-depth search, "or-opt" the or-opt + or-3opt (+ 2-opt
        #: on symmetric costs) search, "auto" lk on asymmetric costs with n >= 200, else or-opt
        memetic: Literal["auto", "lk", "or-opt"] = "auto"
        #: lk: candidate arcs per node and longest chain (3-opt steps)
        lk_candidates: int = 8
        lk_depth: int = 10
        #: the or-opt / or-3opt / 2-opt search after every lk step (lk's chains never
        #: reverse a path, 2-opt moves do; on asymmetric costs the reversed path is
        #: re-costed in its new direction, up to ASYM_POLISH_UP_TO nodes)
        lk_polish: bool = True
        #: symmetric costs, the lk step's chains: "2opt" Lin-Kernighan chains of 2-opt moves
        #: (paths reversed, :mod:`covtsp.solvers._lk2_kernels`), "or" the reversal-free
        #: chains of the asymmetric lk priced by the Held-Karp penalties; "auto": "2opt" up
        #: to LK2_UP_TO nodes (and in the generations up to LK2_BIG_UP_TO), else "or"
        sym_move: Literal["auto", "2opt", "or"] = "auto"
        #: longest "2opt" chain (steps)
        lk2_depth: int = 10
        #: the steps of the "2opt" chains: 2 the 2-opt moves only, 3 the sequential 3-opt
        #: moves too (LKH's basic 3-opt move); 0 automatic: 3 up to LK2_UP_TO nodes, 2 above
        lk2_moves: int = 0
        #: initial tours: "nn" randomised nearest neighbour; "patch" the optimal assignment
        #: patched into a tour plus max(3, n // 20) random double bridges each (lk on
        #: asymmetric costs only; elsewhere "nn");
        #: "auto": "patch" when the memetic step is lk and n >= 200
        init: Literal["auto", "nn", "patch"] = "auto"
        #: mutate the population after a generation that replaced nobody
        mutation: bool = True
        #: rebuild every member but the best after this many generations without a better
        #: best tour (0: never)
        restart_generations: int = 100
        #: the rebuilt population keeps the best member (None: automatic, above
        #: KEEP_BEST_ABOVE nodes)
        restart_keeps_best: bool | None = None

        def __post_init__(self) -> None:
            if self.population != 0 and self.population < 2:
                raise ValueError(f"population must be 0 (automatic) or >= 2, got {self.population}")
            for key in (
                "children",
                "neighbours",
                "alpha_neighbours",
                "greed",
                "lk_candidates",
                "lk_depth",
                "lk2_depth",
            ):
                if getattr(self, key) < 1:
                    raise ValueError(f"{key} must be >= 1, got {getattr(self, key)}")
            if self.restart_generations < 0:
                raise ValueError(f"restart_generations must be >= 0, got {self.restart_generations}")
            if self.lk2_moves not in (0, 2, 3):
                raise ValueError(f"lk2_moves must be 0 (automatic), 2 or 3, got {self.lk2_moves}")
            if self.stall_generations < -1:
                raise ValueError(f"stall_generations must be >= -1, got {self.stall_generations}")

    def warmup(self) -> None:
        from covtsp.solvers import _local_search

        _local_search.warmup()
        rng = np.random.default_rng(0)
        for sym in (True, False):
            c = rng.random((12, 12))
            if sym:
                c = c + c.T
            np.fill_diagonal(c, 0.0)
            inst = Instance("warmup", c)
            for memetic in ("auto", "lk"):
                params = self.Params(population=4, memetic=memetic)
                ap = self.uses_assignment(params, inst)
                self.solve(
                    make_context(inst, params, budget=Budget(max_iterations=2), rng=rng, assignment=ap)
                )

    def uses_assignment(self, params: Params, instance: Instance) -> bool:
        """The assignment solution is read on asymmetric costs only (the bound that ends a
        run, the lk memetic step's candidates); symmetric costs use the Held-Karp penalties."""
        return not instance.is_symmetric

    def solve(self, ctx: SolveContext) -> SolverOutput:
        """Initial population, generations (crossover, memetic step, replacement; mutation
        after a generation without a replacement, a rebuild after a long stall), the best
        tour (see the module docstring)."""
        run = _Run(ctx)
        run.initial_population()
        stop = run.evolve()
        return run.output(stop)


class _Run:
    """One run of the GA: the instance as the kernels read it, their work arrays, the
    population and the counters of the driver."""

    def __init__(self, ctx: SolveContext) -> None:
        from covtsp.solvers import _ga_kernels as gk
        from covtsp.solvers import _local_search as ls

        self.gk = gk
        self.params: GeneticAlgorithm.Params = ctx.params
        self.budget = ctx.budget
        self.ctx = ctx
        params = self.params
        costs = np.ascontiguousarray(ctx.instance.costs)
        n = self.n = ctx.instance.n
        sym = ctx.instance.is_symmetric
        self.deadline = self.budget.deadline()
        self.timed = self.budget.time_limit is not None
        self.use_lk = params.local_search and (
            params.memetic == "lk" or (params.memetic == "auto" and n >= LK_FROM and (not sym or SYM_LK))
        )
        #: alpha-nearness lists (symmetric costs: for the local search unless "nearest", for lk)
        alpha = sym and n >= 5 and (params.candidates != "nearest" or self.use_lk)
        self.sym_lists = _symmetric_lists(ctx, costs, self.timed) if alpha else None
        if self.sym_lists is not None and params.candidates != "nearest":
            nbr_out = nbr_in = self.sym_lists.by_cost
        else:
            nbr_out, nbr_in = ls.neighbour_lists(costs, params.neighbours, symmetric=sym)
        moves = ls.OR_OPT | ls.OR_3OPT | (ls.TWO_OPT if sym else 0)
        search = ls.SearchSpace(costs, nbr_out, nbr_in, moves, 3, sym, ls.move_eps(costs))
        self.eps = search.eps
        self.state = np.array([ctx.rng.integers(1, 2**63 - 1)], dtype=np.uint64)
        #: the memetic step of the generations, and of the initial tours (2-opt always)
        self.step, self.bound, ap_cols = _memetic_step(ctx, search, self.use_lk, self.sym_lists)
        self.init_step = self.step._replace(
            search=search._replace(moves=moves | ls.TWO_OPT),
            lk2=self.step.lk2 and (params.sym_move == "2opt" or n <= LK2_UP_TO),
        )
        self.eax = gk.EaxWork.empty(n)
        self.work = gk.MemeticWork.empty(
            n, self.step.chain.max_depth, self.step.lk2_depth, self.step.chain.cand.shape[1]
        )
        self.tour = np.zeros(n, dtype=np.int64)
        self.visited = np.zeros(n, dtype=np.bool_)
        size = params.population or _auto_population(n, self.use_lk, sym, self.step.lk2)
        keep = params.restart_keeps_best
        self.keeps_best = n > KEEP_BEST_ABOVE if keep is None else keep
        self.pop = gk.Population(np.zeros((size, n), dtype=np.int64), np.zeros(size))
        self.patched = None
        if (
            self.use_lk
            and n >= 8
            and ap_cols is not None  # the assignment: asymmetric costs only
            and (params.init == "patch" or (params.init == "auto" and n >= LK_FROM and not sym))
        ):
            # Karp's patching of the optimal assignment: on the DIMACS families a far better
            # start than nearest neighbour (amat n = 1,000: AP + 6 % against + 280 %), so the
            # search that follows takes milliseconds instead of a tenth of a second
            self.patched = np.ascontiguousarray(ap_cols, dtype=np.int64).copy()
            gk.patch_cycles(costs, self.patched, self.step.chain.cand, nbr_in, self.eax.sub, False)
        self.kicks = max(3, n // 20)
        # the assignment bound met: no tour can be cheaper (integral costs: exact; floats: to rounding)
        self.bound_tol = 1e-9 * max(1.0, abs(self.bound)) if np.isfinite(self.bound) else 0.0
        self.stall = _stall_generations(params.stall_generations, self.budget, n)
        self.made = 0
        self.history: list[tuple[float, float]] = []
        self.gen = self.last_gain = self.last_restart = self.mutations = self.restarts = 0

    def fresh(self, i: int, given: np.ndarray | None = None) -> None:
        """A new member ``i``: the given tour, a kicked copy of the patched assignment or a
        randomised nearest-neighbour tour, taken to a local optimum."""
        gk, succ = self.gk, self.pop.succ
        parent = succ[i]
        full = True
        if given is not None:
            self.tour[:] = given
            gk.tour_to_succ(self.tour, succ[i])
        elif self.patched is not None:
            # the patched tour, then (but for the first member) random double bridges
            # for diversity; the search starts at the arcs they changed
            succ[i] = self.patched
            if i > 0 or self.made > 0:
                for _ in range(self.kicks):
                    gk.double_bridge(succ[i], self.state, self.tour)
                parent = self.patched
                full = False
        else:
            space = self.step.search
            gk.random_nn_tour(
                space.costs, space.nbr_out, self.state, self.params.greed, self.tour, self.visited
            )
            gk.tour_to_succ(self.tour, succ[i])
        if self.params.local_search:
            self.pop.cost[i] = gk.memetic_step(self.init_step, succ[i], parent, full, self.work)
        else:
            self.pop.cost[i] = gk.succ_cost(self.step.search.costs, succ[i])

    def initial_population(self) -> None:
        """The given tour (if any) and fresh members, each taken to a local optimum; the
        clock may cut the population short (>= 2 members)."""
        size = len(self.pop.cost)
        for i in range(size):
            if self.made >= 2 and time.perf_counter() >= self.deadline:
                break
            self.fresh(i, self.ctx.initial_tour if i == 0 else None)
            self.made += 1
        self.pop = self.gk.Population(self.pop.succ[: self.made], self.pop.cost[: self.made])
        best = int(np.argmin(self.pop.cost))
        self.best_cost = float(self.pop.cost[best])
        self.best_succ = self.pop.succ[best].copy()
        self.history.append((self.budget.elapsed(), self.best_cost))

    def stop_reason(self) -> StopReason | None:
        """Why the run ends before the next generation, or None."""
        if self.budget.iterations_up(self.gen):
            return StopReason.ITERATION_LIMIT
        if self.budget.time_up():
            return StopReason.TIME_LIMIT
        if self.stall and self.gen - self.last_gain >= self.stall:
            return StopReason.NO_IMPROVEMENT
        if self.best_cost <= self.bound + self.bound_tol:
            return StopReason.COMPLETED  # the best tour meets the assignment bound
        return None

    def generation(self) -> tuple[int, bool]:
        """One generation, in slices of pairs between which the clock is checked (only a
        time limit may cut a generation short: determinism); returns (replacements, cut)."""
        size = len(self.pop.cost)
        # pairs per kernel call: a generation on a large instance can take a second (1000-node
        # random ATSP: ~0.5 s), so the clock is checked between slices of ~20 000 / n pairs
        chunk = max(1, min(size, 20_000 // self.n)) if self.timed else size
        r = self.gk.pairing(self.state, size)
        replaced = 0
        for first in range(0, size, chunk):
            if self.timed and first > 0 and time.perf_counter() >= self.deadline:
                return replaced, True
            last = min(first + chunk, size)
            replaced += self.gk.generation(
                self.pop, r, first, last, self.params.children, self.params.local_search,
                self.step, self.state, self.eax, self.work,
            )  # fmt: skip
        return replaced, False

    def evolve(self) -> StopReason:
        """Generations until the budget, the stall rule or the bound ends the run; after a
        generation that replaced nobody the population is mutated, and after
        ``restart_generations`` without a better tour it is rebuilt."""
        params = self.params
        while (stop := self.stop_reason()) is None:
            replaced, cut = self.generation()
            self.gen += 1
            i = int(np.argmin(self.pop.cost))
            if self.pop.cost[i] < self.best_cost - self.eps:
                self.best_cost = float(self.pop.cost[i])
                self.best_succ = self.pop.succ[i].copy()
                self.last_gain = self.gen
                self.history.append((self.budget.elapsed(), self.best_cost))
            if cut:
                return StopReason.TIME_LIMIT
            if (
                params.restart_generations
                and self.gen - max(self.last_gain, self.last_restart) >= params.restart_generations
            ):
                self.restart(keep=i)
            elif replaced == 0 and params.mutation:
                self.gk.mutate_population(self.pop, i, self.step, self.state, self.work, self.eax.child)
                self.mutations += 1
        return stop

    def restart(self, keep: int) -> None:
        """Converged for long: start an independent population (the best tour so far is kept
        aside, not in the population, so it cannot take over the new one again; when
        ``restart_keeps_best`` (by default above KEEP_BEST_ABOVE nodes) member ``keep``
        stays)."""
        for j in range(len(self.pop.cost)):
            if self.timed and time.perf_counter() >= self.deadline:
                break  # the members not rebuilt stay as they were
            if j != keep or not self.keeps_best:
                self.fresh(j)
        self.restarts += 1
        self.last_restart = self.gen

    def output(self, stop: StopReason) -> SolverOutput:
        self.gk.succ_to_tour(self.best_succ, self.tour, self.ctx.instance.start)
        return SolverOutput(
            tour=self.tour.copy(),
            status=Status.FEASIBLE,
            stop_reason=stop,
            lower_bound=float(self.bound) if np.isfinite(self.bound) else None,
            iterations=self.gen,
            history=self.history,
            message=f"population {self.made}, {self.gen} generations, {self.mutations} mutation rounds, "
            f"{self.restarts} restarts" + (", lk memetic step" if self.use_lk else ""),
        )


class SymmetricLists(NamedTuple):
    """Candidate lists of a symmetric instance: the alpha-nearest neighbours of every node
    in alpha order (lk's candidates) and by cost (the local search's neighbour lists, whose
    gain pruning needs them cheapest first), and the node penalties they were taken under."""

    by_alpha: np.ndarray
    by_cost: np.ndarray
    penalties: np.ndarray


def _symmetric_lists(ctx: SolveContext, costs: np.ndarray, timed: bool) -> SymmetricLists:
    """The alpha-nearest ``alpha_neighbours`` of every node (see :class:`SymmetricLists`)."""
    from covtsp.solvers._candidates import alpha_candidates, by_cost

    params: GeneticAlgorithm.Params = ctx.params
    pi = _penalties(ctx, costs, timed)
    cand, _ = alpha_candidates(costs, pi, params.alpha_neighbours)
    return SymmetricLists(cand, by_cost(costs, cand), read_only(pi))


def _penalties(ctx: SolveContext, costs: np.ndarray, timed: bool) -> np.ndarray:
    """The Held-Karp node penalties of the harness's bound when it has them, else those of
    a short ascent of ga's own: a share of the time limit, or (no time limit) a fixed
    iteration count, so that a run with ``max_iterations`` alone stays deterministic. The
    harness's penalties serve an untimed run only when its ascent converged (a cut-short
    one depends on the clock)."""
    from covtsp.bounds import held_karp_ascent

    n = costs.shape[0]
    lb = ctx.lower_bound
    if (
        lb is not None
        and lb.kind == "held-karp"
        and lb.penalties is not None
        and np.shape(lb.penalties) == (n,)
        and (timed or not lb.cut_short)
    ):
        return np.asarray(lb.penalties, dtype=np.float64)
    if timed:
        assert ctx.budget.time_limit is not None
        share = min(OWN_ASCENT_SHARE * ctx.budget.time_limit, OWN_ASCENT_SECONDS)
        asc = held_karp_ascent(costs, time_budget=max(share, 1e-3), coords=ctx.instance.coords)
    else:
        asc = held_karp_ascent(costs, max_iter=OWN_ASCENT_ITERATIONS, coords=ctx.instance.coords)
    return np.asarray(asc.penalties, dtype=np.float64)


def _memetic_step(
    ctx: SolveContext, search: SearchSpace, use_lk: bool, sym_lists: SymmetricLists | None
) -> tuple[Memetic, float, np.ndarray | None]:
    """The memetic step, the bound that ends a run (-inf if unknown) and the assignment's
    successor array (lk on asymmetric costs only).

    lk on asymmetric costs searches the assignment's reduced-cost candidates; on symmetric
    ones the alpha-nearest neighbours, its gains priced by the Held-Karp penalties; the
    or-opt / 2-opt search ``search`` polishes each tour it leaves (lk never reverses a
    path; on asymmetric costs up to ASYM_POLISH_UP_TO nodes, with the 2-opt moves added).
    Without lk the step is ``search`` alone."""
    from covtsp.solvers import _ga_kernels as gk
    from covtsp.solvers._lk_kernels import ChainSpace

    params: GeneticAlgorithm.Params = ctx.params
    costs = search.costs
    bound = _stop_bound(ctx)
    if use_lk and sym_lists is not None:
        prices = read_only(-sym_lists.penalties)
        chain = ChainSpace(costs, prices, prices, sym_lists.by_alpha, search.eps, params.lk_depth)
        n = costs.shape[0]
        lk2 = params.sym_move == "2opt" or (params.sym_move == "auto" and n <= LK2_BIG_UP_TO)
        # the 3-opt steps were measured up to LK2_UP_TO nodes; beyond, the 2-opt chains (fnl4461)
        moves = params.lk2_moves or (3 if n <= LK2_UP_TO else 2)
        b1, b2 = LK2_BREADTH if lk2 and moves == 3 else (5, 3)
        memetic = gk.Memetic(True, search, chain, b1, b2, params.lk_polish, lk2, params.lk2_depth, moves)
        return memetic, bound, None
    if use_lk:
        from covtsp.solvers._local_search import TWO_OPT
        from covtsp.solvers.lk import reduced_cost_candidates

        assert ctx.assignment is not None  # the harness solved it: see uses_assignment
        du, dv, cand, bound, ap_cols = reduced_cost_candidates(
            ctx.assignment, params.lk_candidates, cols=True
        )
        chain = ChainSpace(costs, read_only(du), read_only(dv), cand, search.eps, params.lk_depth)
        polish = params.lk_polish and costs.shape[0] <= ASYM_POLISH_UP_TO
        if polish:  # or-opt / or-3opt and the 2-opt moves, re-costed in the new direction
            search = search._replace(moves=search.moves | TWO_OPT)
        return gk.Memetic(True, search, chain, 5, 3, polish, False, 1), bound, ap_cols
    # a one-node stand-in of the same numba type (read-only duals too): the kernels compile
    # once for both steps
    zero = read_only(np.zeros(1))
    stand_in = ChainSpace(costs, zero, zero, np.zeros((1, 1), dtype=np.int64), search.eps, 1)
    return gk.Memetic(False, search, stand_in, 5, 3, False, False, 1), bound, None


def _stop_bound(ctx: SolveContext) -> float:
    """A lower bound whose value ends the run when the best tour meets it: the assignment
    bound on asymmetric costs, the harness's Held-Karp bound on symmetric ones (-inf if
    neither)."""
    if ctx.assignment is not None and not ctx.instance.is_symmetric:
        return float(ctx.assignment.value)
    lb = ctx.lower_bound
    if ctx.instance.is_symmetric and lb is not None and lb.kind == "held-karp":
        return float(lb.value)
    return -np.inf


def _stall_generations(stall: int, budget: Budget, n: int) -> int:
    """Generations without a better tour that end a run (0: never); -1 is automatic:
    ``max(20, n // 10)`` when the harness chose the budget or there is none, else never."""
    if stall >= 0:
        return stall
    unbounded = budget.max_iterations is None and budget.time_limit is None
    return max(20, n // 10) if budget.default or unbounded else 0


def _auto_population(n: int, lk: bool = False, sym: bool = False, lk2: bool = False) -> int:
    # large enough for EAX to keep diversity, small enough for many generations in 10 s
    # (measured: 30 members stall on ftv38 where 100 do not; initial tours are cheap).
    # With the lk step beyond n = 1,000 the population shrinks with n so that a generation
    # stays near 0.1 s (amat n = 2,000, 50 members: 105 generations in 15 s). The same on
    # symmetric costs: fnl4461 at 60 s beside lkh, 30 members: 179 generations, +0.88 %
    # above the optimum; 50 members: 36-50 generations, +2.3 % (that run shared the
    # machine with another of ours). On symmetric costs the lk step (2-opt chains up to
    # LK2_UP_TO nodes) is dear per child and a small population wins: SYM_LK_POPULATION
    if lk and sym:
        if LK2_UP_TO < n <= LK2_BIG_UP_TO:
            return SYM_LK_POPULATION_BIG
        return LK2_POPULATION if lk2 else SYM_LK_POPULATION
    if lk and n > 1000:
        return max(30, 100_000 // n)
    return 100
