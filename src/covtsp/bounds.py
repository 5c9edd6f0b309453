"""Lower bounds on the (A)TSP, used to report gaps: the assignment bound and the Held-Karp bound.

* :func:`assignment_bound` - the assignment problem (each node one successor, no
  self-loops): the classical ATSP relaxation, tight on many asymmetric families.
* :func:`held_karp_bound` - the Held-Karp (1-tree) bound for symmetric costs, by
  subgradient ascent on node penalties (Held & Karp, "The traveling-salesman problem
  and minimum spanning trees: part II", *Math. Programming* 1, 1971; step rule of Held,
  Wolfe & Crowder, "Validation of subgradient optimization", *Math. Programming* 6,
  1974). On random Euclidean instances it is about 0.7 % below the optimum, where the
  assignment bound (which pairs nodes into 2-cycles on symmetric costs) is far weaker.

:func:`instance_bound` picks between them (:func:`bound_kind`): the one home of the
harness's bound, also used by compare's bound cache and the report.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from covtsp.instance import read_only

if TYPE_CHECKING:
    from covtsp.assignment import AssignmentResult
    from covtsp.instance import Instance


def assignment_bound(costs: np.ndarray) -> float:
    """Assignment-problem lower bound: cheapest successor assignment without self-loops.

    Every tour is an assignment (each node one successor, each one predecessor), so the
    optimal assignment's cost is a lower bound on the tour; it is the classical ATSP
    relaxation and is tight on many TSPLIB ATSP families. Solved by
    :func:`covtsp.assignment.solve_assignment` (the one assignment code path).
    """
    from covtsp.assignment import solve_assignment

    return solve_assignment(costs).value


#: first step multiplier of the ascent (Polyak's rule allows (0, 2); measured on random
#: Euclidean n = 1,000: see benchmarks/README.md, "Exact at scale")
_LAMBDA0 = 1.0
#: iterations without a new best ``w`` before the step multiplier halves (dense ascent)
_PERIOD = 20
#: the same on the candidate graph (n > _DENSE_MAX_N), where a step is cheap but the
#: budget short: usa13509 reaches 0.966 of the optimum in 60 steps with 5, 0.928 with 20
#: (0.989 and 0.966 in 120; fnl4461: 0.992 and 0.980 in 60)
_SPARSE_PERIOD = 5
#: above this many nodes the ascent steps on a candidate graph's 1-tree and the dense
#: 1-tree (the valid bound) evaluates its penalties; at or below it every step is dense
_DENSE_MAX_N = 1500
#: neighbours per node in the candidate graph (plus the dense 1-trees' edges)
_CANDIDATES = 8
#: at most this many rounds of "sparse ascent, dense evaluation, add the missing edges"
_MAX_ROUNDS = 6
#: iteration cap of an ascent (or of one round) when it has no time budget
_MAX_ITER = 5000


@dataclass(frozen=True)
class Ascent:
    """What a Held-Karp ascent returns: the bound and how it was reached.

    Attributes
    ----------
    value
        The valid lower bound (float safety margin applied; rounded up on integer costs).
    penalties
        The node penalties ``pi`` of the best bound (for the symmetric bound,
        ``c[i, j] + pi[i] + pi[j]``; for the asymmetric one, ``c[i, j] + pi[i]``
        on the arcs leaving ``i``, see :func:`atsp_held_karp`).
    iterations
        Ascent steps taken (on the candidate graph, for large symmetric instances).
    seconds
        Wall time spent.
    cut_short
        True when the time budget (or ``max_iter``) ended the ascent before it converged.
    """

    value: float
    penalties: np.ndarray = field(compare=False, repr=False)
    iterations: int = field(default=0, compare=False)
    seconds: float = field(default=0.0, compare=False)
    cut_short: bool = field(default=False, compare=False)
    in_penalties: np.ndarray | None = field(default=None, compare=False, repr=False)
    """The fixed prices ``q`` on entering arcs of the asymmetric bound (None: symmetric,
    where ``c[i, j] + pi[i] + pi[j]`` prices both ends alike)."""


class _Clock:
    """A deadline and the run-in-chunks loop that keeps to it."""

    def __init__(self, time_budget: float | None) -> None:
        self.t0 = time.perf_counter()
        if time_budget is not None and not time_budget > 0:
            raise ValueError(f"time_budget must be a positive number of seconds or None, got {time_budget!r}")
        self.deadline = math.inf if time_budget is None else self.t0 + float(time_budget)

    def left(self) -> float:
        return self.deadline - time.perf_counter()

    def chunks(
        self,
        run: Callable[[int], int],
        state: np.ndarray,
        max_iter: int,
        reserve: float = 0.0,
        stall: tuple[int, float] | None = None,
    ) -> tuple[int, bool]:
        """Call ``run(k)`` (k iterations, returns the iterations done) until ``state[3]``
        says converged, ``max_iter`` is reached or the deadline minus ``reserve`` is
        near (chunk sizes from the measured rate). Returns (iterations, cut short).

        ``stall = (window, rtol)``: also stop, setting ``state[3] = STALLED``, once the
        best ``w`` (``state[0]``) has risen by less than ``rtol * |w|`` over the last
        ``window`` iterations (the ascent's tail, which buys little for its time)."""
        done = 0
        k = 2
        seen: list[tuple[int, float]] = []
        while done < max_iter and state[3] == 0.0:
            left = self.left() - reserve
            if left <= 0.0:
                return done, True
            t = time.perf_counter()
            got = run(min(k, max_iter - done))
            done += got
            per = (time.perf_counter() - t) / max(got, 1)
            # aim at chunks of about 0.1 s, never past the deadline
            fit = min(0.1, 0.9 * (self.left() - reserve)) / max(per, 1e-9)
            k = max(1, int(min(fit, 1e9)))
            if stall is not None and state[3] == 0.0:
                seen.append((done, float(state[0])))
                if _stalled(seen, stall):
                    state[3] = STALLED
        return done, state[3] == 0.0


#: ``state[3]`` of an ascent stopped by :meth:`_Clock.chunks`'s stall rule
STALLED = 5.0
#: the stall rule of the sparse ascent: less than this relative rise of the best ``w`` ...
_STALL_RTOL = 5e-4
#: ... over this many iterations (fnl4461: 0.987 of the optimum at 100 iterations,
#: 0.993 at 200, 0.994 at 400)
_STALL_WINDOW = 100


def _stalled(seen: list[tuple[int, float]], stall: tuple[int, float]) -> bool:
    """The best ``w`` rose by less than ``rtol * |w|`` over the last ``window`` iterations."""
    window, rtol = stall
    done, w = seen[-1]
    before = [b for d, b in seen if d <= done - window]
    if not before or not math.isfinite(before[-1]):
        return False
    return w - before[-1] <= rtol * abs(w)


def _check_matrix(costs: np.ndarray, what: str, k: int) -> tuple[np.ndarray, np.ndarray, float, bool]:
    """``costs`` as float64 C-contiguous (no copy when it already is), each row's ``k``
    cheapest other nodes, the largest off-diagonal ``|c|`` and whether the matrix is
    integral (one pass, no temporaries); refuses non-finite costs."""
    from covtsp import _held_karp_kernels as kern

    c = read_only(np.ascontiguousarray(costs, dtype=np.float64))
    n = c.shape[0]
    if c.ndim != 2 or c.shape[1] != n or n < 3:
        raise ValueError(f"{what} needs a square matrix with n >= 3, got shape {c.shape}")
    nbr = np.empty((n, min(k, n - 1)), dtype=np.int64)
    big, frac = kern.scan(c, nbr)
    if not math.isfinite(frac):
        raise ValueError(f"{what} needs finite costs")
    return c, nbr, float(big), frac == 0.0


def _safe(w: float, n: int, big: float, pi: np.ndarray, integral: bool) -> float:
    """``w`` lowered by the float safety margin ``16 n eps (max |c| + 2 max |pi|)`` (the
    rounding of a sum of ``n`` penalised costs and of the penalties' sum), then rounded
    up on integer costs (every tour costs an integer)."""
    scale = big + 2.0 * float(np.abs(pi).max(initial=0.0))
    w -= 16.0 * n * np.finfo(np.float64).eps * max(scale, 1.0)
    return float(math.ceil(w)) if integral else float(w)


def _upper_estimate(c: np.ndarray, nbr: np.ndarray) -> tuple[float, np.ndarray]:
    """A tour and its cost for the step rule: nearest neighbour over the candidate lists
    ``nbr``, improved by 2-opt over them (at most ``3 n`` moves, so it stays a small share
    of the budget). Only the step size depends on it, never the bound's validity."""
    from covtsp import _held_karp_kernels as k

    tour = k.nn_tour_candidates(c, nbr, 0)
    k.two_opt(c, tour, nbr, 3 * c.shape[0])
    return float(k.tour_length(c, tour)), tour


def _dense_w(c: np.ndarray, pi: np.ndarray) -> tuple[float, np.ndarray]:
    """The dense 1-tree's ``w(pi)`` (a valid bound before the float margin) and its
    ``parent`` array (the tree's edges)."""
    from covtsp import _held_karp_kernels as k

    n = c.shape[0]
    deg = np.zeros(n, dtype=np.int64)
    parent = np.empty(n, dtype=np.int64)
    length = k.one_tree(c, pi, deg, np.empty(n), parent)
    return length - 2.0 * math.fsum(pi.tolist()), parent


def _new_state(n: int, lam: float = _LAMBDA0) -> np.ndarray:
    state = np.zeros(4 + n)
    state[0] = -np.inf
    state[1] = lam
    return state


def held_karp_ascent(
    costs: np.ndarray,
    *,
    time_budget: float | None = None,
    max_iter: int | None = None,
    coords: np.ndarray | None = None,
) -> Ascent:
    """Held-Karp 1-tree lower bound of a symmetric matrix (n >= 3), anytime within a budget.

    Subgradient ascent on node penalties; every ``w(pi)`` of a dense 1-tree is a valid
    bound (weak duality), so whenever the budget ends the ascent the best one met is
    returned (``cut_short``). Up to :data:`_DENSE_MAX_N` nodes every step is a dense
    1-tree (O(n^2) Prim). Above, the ascent steps on the 1-tree of a candidate graph
    (the :data:`_CANDIDATES` cheapest neighbours of each node and every edge of the
    dense 1-trees met), which is cheap but no bound; the dense 1-tree evaluates its
    best penalties (the value returned), its edges join the candidate graph, and the
    ascent goes on while time is left (at most :data:`_MAX_ROUNDS` rounds), until it
    stalls: the best sparse ``w`` rising by less than :data:`_STALL_RTOL` of itself over
    :data:`_STALL_WINDOW` steps ends it (fnl4461: 0.993 of the optimum after 263 steps,
    1.2 s of CPU, where running on to the budget adds 0.001).

    The returned value is lowered by a float safety margin (:func:`_safe`) and rounded
    up on integer matrices.

    Parameters
    ----------
    costs
        Symmetric ``n x n`` matrix (the diagonal is ignored), finite; read in place
        (no copy when it is float64 and C-contiguous).
    time_budget
        Wall-clock seconds for the whole computation (upper estimate and ascent
        included); None: run until the ascent converges (or ``max_iter``).
    max_iter
        Iteration cap (of each round on large instances); default 5,000.
    coords
        Node coordinates (``n x 2``), when the caller vouches that ``costs`` is finite
        (an :class:`~covtsp.instance.Instance`'s is). Above :data:`_DENSE_MAX_N` nodes the
        candidate neighbours then come from a k-d tree on them instead of a pass over
        the matrix (which saves that pass; the bound's validity never depends on the
        candidates), the float margin is taken over the final 1-tree's edges, and the
        value is not rounded up (integrality is not checked: it differs by less than 1).
    """
    clock = _Clock(time_budget)
    n = costs.shape[0] if getattr(costs, "ndim", 0) == 2 else 0
    iters = _MAX_ITER if max_iter is None else max(1, int(max_iter))
    if coords is not None and n > _DENSE_MAX_N:
        c = read_only(np.ascontiguousarray(costs, dtype=np.float64))
        if c.shape != (n, n) or np.shape(coords) != (n, 2):
            raise ValueError(f"held_karp_bound needs a square matrix and n x 2 coords, got {c.shape}")
        nbr = _coordinate_candidates(np.asarray(coords, dtype=np.float64))
        w, pi, done, cut, parent = _sparse_ascent(_MatrixCosts(c), nbr, clock, iters)
        big = _tree_max(c, parent)
        return Ascent(_safe(w, n, big, pi, False), pi, done, time.perf_counter() - clock.t0, cut)
    c, nbr, big, integral = _check_matrix(costs, "held_karp_bound", _CANDIDATES)
    if n <= _DENSE_MAX_N:
        w, pi, done, cut = _dense_ascent(c, nbr, clock, iters)
    else:
        w, pi, done, cut, _ = _sparse_ascent(_MatrixCosts(c), nbr, clock, iters)
    return Ascent(_safe(w, n, big, pi, integral), pi, done, time.perf_counter() - clock.t0, cut)


def _coordinate_candidates(xy: np.ndarray) -> np.ndarray:
    """Each node's :data:`_CANDIDATES` nearest nodes by coordinates (k-d tree)."""
    from scipy.spatial import cKDTree

    n = xy.shape[0]
    k = min(_CANDIDATES, n - 1)
    _, idx = cKDTree(xy).query(xy, k + 1)
    mine = idx == np.arange(n)[:, None]
    # drop each node itself (or, among duplicate points, the farthest one)
    mine[~mine.any(axis=1), -1] = True
    return np.ascontiguousarray(idx[~mine].reshape(n, k), dtype=np.int64)


def _tree_edges(parent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The 1-tree ``parent``'s edges as two arrays of end nodes."""
    n = parent.size
    return np.concatenate([np.arange(2, n), np.zeros(2, np.int64)]), np.concatenate([parent[2:], parent[:2]])


def _tree_max(c: np.ndarray, parent: np.ndarray) -> float:
    """The largest ``|c|`` on the 1-tree ``parent`` (its edges are all the sum reads)."""
    a, b = _tree_edges(parent)
    return float(np.abs(c[a, b]).max())


class _MatrixCosts:
    """The sparse ascent's view of its costs: an n x n matrix (see :class:`_PointCosts`)."""

    def __init__(self, c: np.ndarray) -> None:
        self.c = c
        self.n = c.shape[0]

    def upper(self, nbr: np.ndarray) -> tuple[float, np.ndarray]:
        return _upper_estimate(self.c, nbr)

    def dense(self, pi: np.ndarray) -> tuple[float, np.ndarray]:
        return _dense_w(self.c, pi)

    def pairs(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(self.c[a, b])


class _PointCosts:
    """The costs of a TSPLIB coordinate metric computed from the coordinates as they are
    read (:mod:`covtsp._held_karp_kernels`' ``*_xy`` kernels), never held as a matrix; the
    same values as the reader's matrix (:func:`covtsp._tsplib_kernels.metric_value`)."""

    def __init__(self, kind: int, xy: np.ndarray) -> None:
        self.kind = kind
        self.x = np.ascontiguousarray(xy[:, 0], dtype=np.float64)
        self.y = np.ascontiguousarray(xy[:, 1], dtype=np.float64)
        self.n = xy.shape[0]

    def upper(self, nbr: np.ndarray) -> tuple[float, np.ndarray]:
        from covtsp import _held_karp_kernels as k

        tour = k.nn_tour_xy(self.kind, self.x, self.y, nbr, 0)
        k.two_opt_xy(self.kind, self.x, self.y, tour, nbr, 3 * self.n)
        return float(self.pairs(tour, np.roll(tour, -1)).sum()), tour

    def dense(self, pi: np.ndarray) -> tuple[float, np.ndarray]:
        from covtsp import _held_karp_kernels as k

        n = self.n
        parent = np.empty(n, dtype=np.int64)
        deg = np.zeros(n, dtype=np.int64)
        length = k.one_tree_xy(self.kind, self.x, self.y, pi, deg, np.empty(n), parent)
        return length - 2.0 * math.fsum(pi.tolist()), parent

    def pairs(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        from covtsp import _held_karp_kernels as k

        a = np.ascontiguousarray(a, dtype=np.int64)
        return k.pair_costs_xy(self.kind, self.x, self.y, a, np.ascontiguousarray(b, dtype=np.int64))


_Costs = _MatrixCosts | _PointCosts


def _dense_ascent(
    c: np.ndarray, nbr: np.ndarray, clock: _Clock, iters: int
) -> tuple[float, np.ndarray, int, bool]:
    """Every step a dense 1-tree; returns (best w, its penalties, iterations, cut short)."""
    from covtsp import _held_karp_kernels as k

    n = c.shape[0]
    upper = _upper_estimate(c, nbr)[0]
    pi = np.zeros(n)
    pi_best = np.zeros(n)
    state = _new_state(n)
    done, cut = clock.chunks(lambda m: int(k.ascent(c, upper, m, _PERIOD, pi, pi_best, state)), state, iters)
    if done == 0:  # no time for a single step: the plain 1-tree is the bound
        pi_best[:] = 0.0
    return _dense_w(c, pi_best)[0], pi_best, done, cut


def _candidate_graph(
    n: int, nbr: np.ndarray, extra: list[np.ndarray], costs: _Costs
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """CSR of the undirected graph: ``i - nbr[i, :]`` plus the 1-tree ``parent`` arrays in ``extra``."""
    rows = [np.repeat(np.arange(n), nbr.shape[1]), *(np.arange(n) for _ in extra)]
    cols = [nbr.ravel(), *extra]
    a = np.concatenate(rows)
    b = np.concatenate(cols)
    keep = (b >= 0) & (a != b)
    a, b = a[keep], b[keep]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    key = np.unique(lo * n + hi)
    lo, hi = key // n, key % n
    src = np.concatenate([lo, hi])
    dst = np.concatenate([hi, lo])
    order = np.argsort(src, kind="stable")
    src, dst = src[order], dst[order]
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(src, minlength=n), out=indptr[1:])
    return indptr, np.ascontiguousarray(dst, dtype=np.int64), costs.pairs(src, dst)


def _sparse_ascent(
    costs: _Costs, nbr: np.ndarray, clock: _Clock, iters: int
) -> tuple[float, np.ndarray, int, bool, np.ndarray]:
    """Ascent on the candidate graph, dense evaluations; returns (best dense w, its
    penalties, sparse iterations, cut short, its 1-tree's ``parent``)."""

    n = costs.n
    upper, tour = costs.upper(nbr)
    ring = np.empty(n, dtype=np.int64)
    ring[tour] = np.roll(tour, -1)
    # the plain 1-tree first: a valid bound whatever happens next, and the measured
    # time of a dense evaluation, which the budget keeps in reserve from then on
    t = time.perf_counter()
    best_w, best_parent = costs.dense(np.zeros(n))
    t_dense = time.perf_counter() - t
    best_pi = np.zeros(n)
    trees = [ring, best_parent]  # the tour's edges connect the candidate graph
    pi = np.zeros(n)
    pi_best = np.zeros(n)
    state = _new_state(n)
    total = 0
    cut = False
    for _ in range(_MAX_ROUNDS):
        indptr, adj, wt = _candidate_graph(n, nbr, trees, costs)
        reserve = 1.2 * t_dense + 0.05
        if clock.left() < reserve + 0.1:
            cut = True
            break
        steps = _sparse_steps((indptr, adj, wt), upper, pi, pi_best, state)
        done, cut = clock.chunks(steps, state, iters, reserve, (_STALL_WINDOW, _STALL_RTOL))
        total += done
        t = time.perf_counter()
        w, parent = costs.dense(pi_best)
        t_dense = time.perf_counter() - t
        if w > best_w:
            best_w, best_pi, best_parent = w, pi_best.copy(), parent
        if cut or state[3] == STALLED or not _edges_missing(parent, indptr, adj):
            break
        if clock.left() < 3.0 * t_dense:
            cut = True  # the dense tree wants edges the ascent has not seen: not converged
            break
        # go on from the best point with the missing edges, a smaller first step
        trees.append(parent)
        pi[:] = pi_best
        state = _new_state(n, max(state[1], 0.05))
    return best_w, best_pi, total, cut, best_parent


def _sparse_steps(
    graph: tuple[np.ndarray, np.ndarray, np.ndarray],
    upper: float,
    pi: np.ndarray,
    pi_best: np.ndarray,
    state: np.ndarray,
) -> Callable[[int], int]:
    """``run(m)``: m steps of the sparse ascent over ``graph`` (for :meth:`_Clock.chunks`)."""
    from covtsp import _held_karp_kernels as k

    indptr, adj, wt = graph
    return lambda m: int(k.sparse_ascent(indptr, adj, wt, upper, m, _SPARSE_PERIOD, pi, pi_best, state))


def _edges_missing(parent: np.ndarray, indptr: np.ndarray, adj: np.ndarray) -> bool:
    """True when some edge of the 1-tree ``parent`` is not in the candidate graph."""
    for v, u in enumerate(parent.tolist()):
        if u >= 0 and u not in adj[indptr[v] : indptr[v + 1]]:
            return True
    return False


def held_karp_bound(
    costs: np.ndarray, *, max_iter: int | None = None, time_budget: float | None = None
) -> float:
    """The value of :func:`held_karp_ascent` (the Held-Karp 1-tree bound of a symmetric matrix)."""
    return held_karp_ascent(costs, max_iter=max_iter, time_budget=time_budget).value


_LOADED: set[str] = set()


def load_symmetric_kernels() -> None:
    """Load the symmetric ascent's compiled kernels (from numba's cache) and the k-d tree,
    once per process, by a run on 12 nodes: outside the bound's time budget, which would
    otherwise pay a second or more for them on a busy machine (at n = 13,509 the budget
    is spent before the first sparse step)."""
    if "symmetric" in _LOADED:
        return
    from covtsp import _matrix_kernels as mk

    xy = np.random.default_rng(0).random((12, 2))
    c = np.sqrt(((xy[:, None, :] - xy[None, :, :]) ** 2).sum(-1))
    c.flags.writeable = False  # an Instance's matrix is read-only: numba types it apart
    held_karp_ascent(c, max_iter=2)
    nbr = _coordinate_candidates(xy)
    _sparse_ascent(_MatrixCosts(c), nbr, _Clock(None), 2)
    mk.largest_abs(c)
    _LOADED.add("symmetric")


def load_point_kernels() -> None:
    """:func:`load_symmetric_kernels` for :func:`point_bound`: its ``*_xy`` kernels and the
    k-d tree, loaded by a run on 12 points (outside the bound's time budget)."""
    if "points" in _LOADED:
        return
    xy = np.random.default_rng(0).random((12, 2)) * 100.0
    costs = _PointCosts(0, xy)
    _sparse_ascent(costs, _coordinate_candidates(xy), _Clock(None), 2)
    _LOADED.add("points")


def warmup() -> None:
    """Compile (or load from numba's cache) the 1-tree and 1-arborescence kernels, dense and sparse."""
    c = np.array([[0.0, 1.0, 2.0, 2.0], [1.0, 0.0, 1.0, 2.0], [2.0, 1.0, 0.0, 1.0], [2.0, 2.0, 1.0, 0.0]])
    held_karp_bound(c, max_iter=3)
    rng = np.random.default_rng(0)
    xy = rng.random((_DENSE_MAX_N + 1, 2))
    big = np.sqrt(((xy[:, None, :] - xy[None, :, :]) ** 2).sum(-1))
    held_karp_bound(big, max_iter=3)
    atsp_held_karp(c + np.triu(c), max_iter=3)
    atsp_held_karp(rng.random((_ATSP_DENSE_MAX_N + 1, _ATSP_DENSE_MAX_N + 1)), max_iter=3)
    load_symmetric_kernels()
    load_point_kernels()  # the coordinate path (TSPLIB files above _DENSE_MAX_N nodes)


#: the asymmetric ascent holds three n x n work matrices (20 n^2 bytes: 0.5 GB at
#: n = 5,000); above this size the assignment bound stands alone
ATSP_HELD_KARP_MAX_N = 5000
#: above this many nodes the asymmetric ascent steps on candidate arcs (each node's
#: cheapest entering arcs under the assignment's reduced costs, and the root's)
_ATSP_DENSE_MAX_N = 300
#: entering candidate arcs per node
_ATSP_CANDIDATES = 10
#: iterations without progress before the asymmetric ascent halves its step (measured on
#: rtilt / stilt n = 1,000 at 5 s: 20 gives 0.993-0.995 of the DFJ LP, 40 gives 0.998-0.999)
_ATSP_PERIOD = 40
#: the asymmetric ascent starts only when this many matrix passes' time is left after
#: the assignment (upper estimate, transposed copy, first 1-arborescence; measured at
#: n = 2,000-4,000 on the loaded machine: about 10)
_ATSP_SETUP_PASSES = 12.0
#: sparse steps between two dense evaluations (which add the arcs the candidates miss)
_ATSP_ROUND = 150


def _atsp_upper_estimate(c: np.ndarray, nbr: np.ndarray) -> float:
    """A tour cost for the asymmetric step rule: nearest neighbour over ``nbr`` (each
    node's cheapest successors), improved by 2-opt and or-opt on those lists and the
    cheapest predecessors (the local-search kernels handle asymmetric costs; at most
    ``5 n`` moves, so it stays a small share of the budget)."""
    from covtsp import _held_karp_kernels as k
    from covtsp.solvers import _local_search as ls

    n = c.shape[0]
    tour = k.nn_tour_candidates(c, nbr, 0)
    preds = np.empty_like(nbr)
    k.scan(read_only(np.ascontiguousarray(c.T)), preds)
    search = ls.LocalSearch(c, nbr.shape[1], ls.TWO_OPT | ls.OR_OPT, neighbours=(nbr, preds))
    tour = search.run(tour, max_moves=5 * n)[0]
    return float(k.tour_length(c, tour))


def atsp_held_karp(
    costs: np.ndarray,
    *,
    time_budget: float | None = None,
    max_iter: int | None = None,
    assignment: AssignmentResult | None = None,
) -> Ascent:
    """The asymmetric Held-Karp bound (the DFJ LP value in the limit), anytime within a budget.

    Lagrangian relaxation of the out-degree constraints over minimum 1-arborescences
    rooted at node 0 (:mod:`covtsp._arborescence_kernels`: Edmonds' algorithm, O(n^2) a
    step), by subgradient ascent with the symmetric bound's step rule. Penalties:
    ``c[i, j] + p[i] + q[j]`` with ``p`` (``penalties``) moved by the ascent and ``q``
    (``in_penalties``) fixed; they start at the assignment problem's duals
    (``p = -u``, ``q = -v``), where the first 1-arborescence's ``w`` is already at
    least the assignment bound (its reduced costs are >= 0), so the ascent starts at
    the AP bound and only goes up. Every ``w`` is a valid bound (weak duality); float
    safety margin and integer rounding as :func:`held_karp_ascent`.

    Parameters
    ----------
    costs
        ``n x n`` matrix (3 <= n <= :data:`ATSP_HELD_KARP_MAX_N`), finite.
    time_budget
        Wall-clock seconds for everything (the assignment, the upper estimate, the
        ascent); None: until the ascent converges (or ``max_iter``).
    max_iter
        Iteration cap (default 5,000).
    assignment
        The assignment problem's solution, when the caller has it already.
    """
    from covtsp.assignment import solve_assignment

    clock = _Clock(time_budget)
    t = time.perf_counter()
    c, nbr, big, integral = _check_matrix(costs, "atsp_held_karp", _CANDIDATES)
    t_pass = time.perf_counter() - t
    n = c.shape[0]
    if n > ATSP_HELD_KARP_MAX_N:
        raise ValueError(
            f"atsp_held_karp is limited to n <= {ATSP_HELD_KARP_MAX_N} (its work matrices), got {n}"
        )
    ap = assignment if assignment is not None else solve_assignment(c)
    if clock.left() < _ATSP_SETUP_PASSES * t_pass:
        # the upper estimate, the transposed copy and a first 1-arborescence would not
        # fit: the assignment bound is all the budget allows
        return Ascent(ap.value, -ap.u, 0, time.perf_counter() - clock.t0, True, in_penalties=-ap.v)
    upper = _atsp_upper_estimate(c, nbr)
    ct = read_only(np.ascontiguousarray(c.T))
    a = -np.asarray(ap.u, dtype=np.float64)
    b = -np.asarray(ap.v, dtype=np.float64)
    iters = _MAX_ITER if max_iter is None else max(1, int(max_iter))
    if n <= _ATSP_DENSE_MAX_N:
        w, a_best, done, cut = _atsp_dense(ct, upper, a, b, clock, iters)
    else:
        w, a_best, done, cut = _atsp_sparse(ct, upper, a, b, clock, iters)
    value = _safe(w, n, big, np.concatenate([a_best, b]), integral)
    return Ascent(value, a_best, done, time.perf_counter() - clock.t0, cut, in_penalties=b)


def _atsp_w(
    ct: np.ndarray, a: np.ndarray, b: np.ndarray, work: tuple[np.ndarray, np.ndarray]
) -> tuple[float, np.ndarray]:
    """The dense 1-arborescence's ``w`` under ``a``, ``b`` (valid before the float
    margin) and its ``pred``."""
    from covtsp import _arborescence_kernels as ak

    pred = np.empty(ct.shape[0], dtype=np.int64)
    length = ak.arborescence(ct, a, b, work[0], work[1], pred)
    return length - math.fsum(a.tolist()) - math.fsum(b.tolist()), pred


def _atsp_work(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.empty((n, n)), np.empty((n, n), dtype=np.int32)


def _atsp_dense(
    ct: np.ndarray, upper: float, a: np.ndarray, b: np.ndarray, clock: _Clock, iters: int
) -> tuple[float, np.ndarray, int, bool]:
    """Every step a dense 1-arborescence; returns (best w, its penalties, iterations, cut short)."""
    from covtsp import _arborescence_kernels as ak

    n = ct.shape[0]
    mt, od = _atsp_work(n)
    a_best = a.copy()
    state = _new_state(n)
    done, cut = clock.chunks(
        lambda m: int(ak.atsp_ascent(ct, upper, m, _ATSP_PERIOD, a, a_best, b, state, mt, od)), state, iters
    )
    return _atsp_w(ct, a_best, b, (mt, od))[0], a_best, done, cut


def _atsp_sparse(
    ct: np.ndarray, upper: float, a: np.ndarray, b: np.ndarray, clock: _Clock, iters: int
) -> tuple[float, np.ndarray, int, bool]:
    """Steps on the candidate arcs' 1-arborescence, the dense one evaluates (as
    :func:`_sparse_ascent` does for the 1-tree); the first evaluation is at the
    assignment duals, so the result is never below the assignment bound."""

    n = ct.shape[0]
    work = _atsp_work(n)
    t = time.perf_counter()
    best_w, pred = _atsp_w(ct, a, b, work)
    t_dense = time.perf_counter() - t
    best_a = a.copy()
    ptr, tails = _atsp_candidates(ct, a, b)
    pools = _pools(8 * tails.size)
    a_best = a.copy()
    state = _new_state(n)
    total, cut = 0, False
    reserve = 1.3 * t_dense + 0.02
    for _ in range(max(_MAX_ROUNDS, iters // _ATSP_ROUND + 1)):
        while True:
            run = _arborescence_steps(ct, (ptr, tails), upper, (a, a_best, b), state, pools)
            done, cut = clock.chunks(run, state, min(iters - total, _ATSP_ROUND), reserve)
            total += done
            if state[3] != 4.0:
                break
            state[3] = 0.0
            pools = _pools(2 * pools[0].size)
        t = time.perf_counter()
        w, pred = _atsp_w(ct, a_best, b, work)
        t_dense = time.perf_counter() - t
        reserve = 1.3 * t_dense + 0.02
        if w > best_w:
            best_w, best_a = w, a_best.copy()
        converged = state[3] != 0.0
        grown = _add_arcs(ptr, tails, pred)
        cut = not converged or grown is not None
        if not cut or total >= iters or clock.left() < reserve + 2 * t_dense:
            break
        if grown is not None:
            ptr, tails = grown
        a[:] = a_best
        state = _new_state(n, max(state[1], 0.05) if converged else state[1])
    return best_w, best_a, total, cut


def _arborescence_steps(
    ct: np.ndarray,
    graph: tuple[np.ndarray, np.ndarray],
    upper: float,
    prices: tuple[np.ndarray, np.ndarray, np.ndarray],
    state: np.ndarray,
    pools: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> Callable[[int], int]:
    """``run(m)``: m steps of the sparse asymmetric ascent (for :meth:`_Clock.chunks`)."""
    from covtsp import _arborescence_kernels as ak

    ptr, tails = graph
    a, a_best, b = prices
    return lambda m: int(
        ak.sparse_atsp_ascent(ct, ptr, tails, upper, m, _ATSP_PERIOD, a, a_best, b, state, pools)
    )


def _atsp_candidates(ct: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each node's cheapest entering and cheapest leaving arcs under ``a``, ``b`` (and the
    root's arcs), CSR by head. Leaving arcs matter as much as entering ones: a node that
    is no candidate arc's tail never gets an out-degree, and its penalty would fall
    without end while the dense evaluation takes its arcs."""
    from covtsp import _arborescence_kernels as ak

    n = ct.shape[0]
    ptr, tails = ak.in_candidates(ct, a, _ATSP_CANDIDATES)
    optr, heads = ak.in_candidates(read_only(np.ascontiguousarray(ct.T)), b, _ATSP_CANDIDATES)
    into = np.repeat(np.arange(n), np.diff(ptr)) * n + tails
    out_of = heads * n + np.repeat(np.arange(n), np.diff(optr))
    keys = np.unique(np.concatenate([into, out_of]))
    out = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(keys // n, minlength=n), out=out[1:])
    return out, np.ascontiguousarray(keys % n, dtype=np.int64)


def _pools(size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return np.empty(size, dtype=np.int64), np.empty(size), np.empty(size, dtype=np.int64)


def _add_arcs(ptr: np.ndarray, tails: np.ndarray, pred: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The candidate arcs (CSR by head) with the arborescence ``pred``'s arcs added; None
    when it has them all already."""
    n = ptr.size - 1
    heads = np.repeat(np.arange(n), np.diff(ptr))
    have = set((heads * n + tails).tolist())
    new = [y * n + int(pred[y]) for y in range(1, n) if y * n + int(pred[y]) not in have]
    if not new:
        return None
    keys = np.unique(np.concatenate([heads * n + tails, np.array(new, dtype=np.int64)]))
    out = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(keys // n, minlength=n), out=out[1:])
    return out, np.ascontiguousarray(keys % n, dtype=np.int64)


#: what a caller may ask for (``--bound``): ``auto`` picks per instance (:func:`bound_kind`)
BOUND_CHOICES = ("auto", "none", "assignment", "held-karp")

#: the default bound budget is the smaller of this share of the solve's time limit ...
DEFAULT_BOUND_SHARE = 0.1
#: ... and this many seconds (also the budget when the solve has no time limit)
DEFAULT_BOUND_SECONDS = 5.0


def default_bound_time(time_limit: float | None) -> float:
    """Seconds of wall time the harness gives the lower bound by default: the smaller of
    :data:`DEFAULT_BOUND_SHARE` of ``time_limit`` and :data:`DEFAULT_BOUND_SECONDS`."""
    if time_limit is None:
        return DEFAULT_BOUND_SECONDS
    return min(DEFAULT_BOUND_SHARE * float(time_limit), DEFAULT_BOUND_SECONDS)


@dataclass(frozen=True)
class LowerBound:
    """A lower bound on every tour of an instance, with the relaxation that gave it."""

    value: float
    kind: str
    """``"assignment"`` (the assignment problem) or ``"held-karp"`` (the 1-tree bound on
    symmetric costs, the 1-arborescence bound on asymmetric ones)."""
    seconds: float = field(default=0.0, compare=False)
    """Wall time spent computing it."""
    cut_short: bool = False
    """True when the bound's time budget ended its ascent before it converged (the value
    is still a valid bound, only a weaker one)."""
    penalties: np.ndarray | None = field(default=None, compare=False, repr=False)
    """The duals that prove it, as prices ``p`` on the arcs leaving each node: the bound
    is the relaxation's optimum under the costs ``c[i, j] + p[i] + q[j]`` minus
    ``sum(p) + sum(q)``. Held-Karp: the node penalties (``q = p`` on symmetric costs);
    assignment: ``p = -u``, ``q = -v`` (its row and column duals)."""
    in_penalties: np.ndarray | None = field(default=None, compare=False, repr=False)
    """The prices ``q`` on the arcs entering each node (see ``penalties``)."""

    def __post_init__(self) -> None:
        # plain Python numbers: kernels hand back numpy scalars, which JSON cannot write
        object.__setattr__(self, "value", float(self.value))
        object.__setattr__(self, "seconds", float(self.seconds))
        object.__setattr__(self, "cut_short", bool(self.cut_short))


def bound_kind(instance: Instance) -> str:
    """Which relaxation :func:`instance_bound` tries first under ``kind="auto"``:
    ``"held-karp"`` for symmetric costs with n >= 3, else ``"assignment"`` (on asymmetric
    costs the asymmetric Held-Karp ascent then follows within the budget, and the
    better of the two is returned with its own kind)."""
    return "held-karp" if instance.n >= 3 and instance.is_symmetric else "assignment"


def _check_ascent_range(costs: np.ndarray, largest: float | None = None) -> None:
    """Refuse a matrix whose penalised sums could overflow in an ascent's kernels.

    An :class:`~covtsp.instance.Instance` never holds one (its costs stay within
    :func:`covtsp.instance.cost_limit`); a matrix swapped in behind its back must give an
    error, not a crash inside compiled code. ``largest``: the matrix's largest ``|c|``
    when the caller knows it (:attr:`~covtsp.instance.Instance.max_abs_cost`).
    """
    n = costs.shape[0]
    if largest is None and n > _DENSE_MAX_N:  # compiled: 12x less CPU than numpy at n = 13,509
        from covtsp import _matrix_kernels as mk

        largest = float(mk.largest_abs(np.ascontiguousarray(costs, dtype=np.float64)))
    elif largest is None:
        largest = float(np.abs(costs).max(initial=0.0))
    if not math.isfinite(largest * 4.0 * n):
        raise ValueError(f"costs up to {largest:g} are too large for the Held-Karp ascent at n = {n}")


def instance_bound(instance: Instance, *, kind: str = "auto", time_budget: float | None = None) -> LowerBound:
    """The harness's lower bound for ``instance`` (one home: the harness, compare's bound
    cache, ``covtsp info`` and the report all call this).

    Parameters
    ----------
    kind
        ``"auto"``: symmetric costs (n >= 3) the Held-Karp 1-tree bound; asymmetric
        costs the assignment bound, then, when there is a budget, the asymmetric
        Held-Karp ascent (n <= :data:`ATSP_HELD_KARP_MAX_N`) in the rest of it, the
        better of the two with its kind (without a budget the assignment bound alone:
        the ascent, and loading its kernels in a fresh process, takes seconds).
        ``"assignment"``: the assignment bound. ``"held-karp"``: the 1-tree bound on
        symmetric costs, the 1-arborescence bound on asymmetric ones (the assignment
        bound when n < 3 or n > :data:`ATSP_HELD_KARP_MAX_N`).
        (``"none"`` is the caller's business: it asks for no bound at all.)
    time_budget
        Seconds of wall time for the whole bound (an ascent stops there and returns
        the best valid bound reached, ``cut_short``); None: an ascent runs to
        convergence (but see ``"auto"`` on asymmetric costs).
    """
    if kind not in BOUND_CHOICES or kind == "none":
        raise ValueError(f"bound kind must be one of auto, assignment, held-karp; got {kind!r}")
    t0 = time.perf_counter()
    n = instance.n
    if kind != "assignment":
        _check_ascent_range(instance.costs, instance.max_abs_cost)
    if kind != "assignment" and n >= 3 and instance.is_symmetric:
        load_symmetric_kernels()
        t0 = time.perf_counter()
        hk = held_karp_ascent(instance.costs, time_budget=time_budget, coords=instance.coords)
        return LowerBound(
            hk.value, "held-karp", time.perf_counter() - t0, hk.cut_short, hk.penalties, hk.penalties
        )
    from covtsp.assignment import solve_assignment

    ap = solve_assignment(instance.costs)
    lb = LowerBound(ap.value, "assignment", 0.0, False, -ap.u, -ap.v)
    left = None if time_budget is None else time_budget - (time.perf_counter() - t0)
    ascent = kind == "held-karp" or (kind == "auto" and left is not None and left > 0.05)
    if ascent and 3 <= n <= ATSP_HELD_KARP_MAX_N:
        hk = atsp_held_karp(instance.costs, time_budget=left, assignment=ap)
        if kind == "held-karp" or hk.value > lb.value:
            lb = LowerBound(hk.value, "held-karp", 0.0, hk.cut_short, hk.penalties, hk.in_penalties)
        elif hk.cut_short:
            lb = replace(lb, cut_short=True)
    return replace(lb, seconds=time.perf_counter() - t0)


def point_bound(weight_type: str, xy: np.ndarray, *, time_budget: float | None = None) -> LowerBound:
    """The Held-Karp 1-tree bound of a TSPLIB coordinate file, from its coordinates alone.

    ``weight_type`` is one of the metrics :data:`covtsp.tsplib.metrics.KERNEL_METRICS`
    computes compiled (EUC_2D, CEIL_2D, MAN_2D, MAX_2D, ATT); ``xy`` the file's node
    coordinates (``n x 2``, n >= 3), whose costs the caller vouches are finite and within
    :func:`covtsp.instance.cost_limit` (the reader checks it: ``covtsp.tsplib.read_lazy``).
    The costs are computed as the ascent reads them, exactly the reader's matrix entries
    (:func:`covtsp._tsplib_kernels.metric_value`), so the value is the bound
    :func:`instance_bound` would give on that matrix by the same steps, without its
    ``8 n^2`` bytes (usa13509: 1.46 GB, seconds of first-touch page faults alone). Up to
    :data:`_DENSE_MAX_N` nodes the matrix is small and is built (dense ascent); above, every
    step is the sparse one and every dense 1-tree (the bound) is Prim on the coordinates.
    Every metric here is integer-valued, so the value is rounded up. ``time_budget``
    counts everything, loading the compiled kernels included (``covtsp info`` gives it
    what is left of its own budget).
    """
    from covtsp.tsplib.metrics import KERNEL_METRICS, metric_matrix

    if weight_type not in KERNEL_METRICS:
        raise ValueError(f"point_bound computes {', '.join(KERNEL_METRICS)}, not {weight_type!r}")
    xy = np.ascontiguousarray(xy, dtype=np.float64)
    n = xy.shape[0]
    if xy.ndim != 2 or xy.shape[1] != 2 or n < 3:
        raise ValueError(f"point_bound needs n x 2 coordinates with n >= 3, got shape {xy.shape}")
    clock = _Clock(time_budget)
    if n <= _DENSE_MAX_N:
        c = metric_matrix(weight_type, xy)
        np.fill_diagonal(c, 0.0)
        c.flags.writeable = False  # as an Instance's: the kernels loaded are the same
        load_symmetric_kernels()
        hk = held_karp_ascent(c, time_budget=max(clock.left(), 0.05))
        seconds = time.perf_counter() - clock.t0
        return LowerBound(hk.value, "held-karp", seconds, hk.cut_short, hk.penalties, hk.penalties)
    load_point_kernels()
    costs = _PointCosts(KERNEL_METRICS[weight_type], xy)
    w, pi, _, cut, parent = _sparse_ascent(costs, _coordinate_candidates(xy), clock, _MAX_ITER)
    big = float(np.abs(costs.pairs(*_tree_edges(parent))).max())
    value = _safe(w, n, big, pi, True)
    return LowerBound(value, "held-karp", time.perf_counter() - clock.t0, cut, pi, pi)
