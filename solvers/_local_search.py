"""Compiled local-search kernels shared by two-opt, or-opt and the GA (private).

Tours are arrays ``tour`` (position -> node) with the inverse ``pos`` (node ->
position); every move is evaluated in O(1) and applied in place, so one kernel
serves symmetric and asymmetric costs alike:

* **2-opt** removes arcs ``(x, x1)``, ``(y, y1)``, adds ``(x, y)``, ``(x1, y1)`` and
  reverses the path ``x1 .. y``. On asymmetric costs the reversed path is re-costed
  in its new direction: prefix sums of the forward arc costs (``F``) and of the
  backward ones (``G``) give both path costs in O(1).
* **or-opt** moves a segment of 1..``max_segment`` nodes elsewhere *without*
  reversal (a pure ATSP move).
* **or-3opt** (segment insertion of any length, the reversal-free 3-opt move
  "a b c -> a c b") removes ``(x, x1)``, ``(y, y1)``, ``(z, z1)`` in tour order and
  adds ``(x, y1)``, ``(z, x1)``, ``(y, z1)``: the paths ``x1..y`` and ``y1..z``
  swap places. It subsumes or-opt.

Candidate moves come from neighbour lists (K cheapest successors / predecessors
of each node) with the usual positive-gain pruning, and a FIFO work queue plays
the role of don't-look bits: a node is looked at again only when an arc at it
changed. The kernels stop after ``max_moves`` improving moves so the Python
driver can check the clock between chunks.

A search reads a :class:`SearchSpace` (matrix, neighbour lists, move set; never
written) and works in a :class:`SearchWork` (position array, queue, prefix sums),
both NamedTuples of arrays that numba passes as structs; :class:`LocalSearch` owns one
of each for the Python-side drivers.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numba import njit

from covtsp.instance import read_only

if TYPE_CHECKING:
    from covtsp.instance import Instance
    from covtsp.solver import Budget, SolverOutput

#: move-type bits for :func:`local_search`
TWO_OPT = 1
OR_OPT = 2
OR_3OPT = 4
#: with TWO_OPT: take the best 2-opt move at a node instead of the first
TWO_OPT_BEST = 8


#: above this many nodes the neighbour lists are found in place (no copy of the matrix:
#: numpy's argpartition on a copy and its transpose peaks at 4x the matrix)
IN_PLACE_LISTS_N = 2000


def neighbour_lists(
    costs: np.ndarray, k: int, *, symmetric: bool | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """K cheapest successors and K cheapest predecessors of every node.

    Above :data:`IN_PLACE_LISTS_N` nodes the matrix is read in place (one pass per list,
    no copy; see :mod:`covtsp.solvers._neighbour_kernels`), and ``symmetric=True`` (the
    caller knows ``costs == costs.T``) skips the second pass, the predecessors being the
    successors. Up to that size numpy's ``argpartition`` on a copy finds them, as it
    always has (a tie at the k-th place is broken as argpartition leaves it, not always
    by node id), so that the recorded tours (tests/solvers/data) stay the same.

    Returns
    -------
    (out, inn)
        ``out[i]`` are the nodes ``j != i`` with the smallest ``costs[i, j]``,
        ``inn[j]`` the nodes ``i != j`` with the smallest ``costs[i, j]``, each row
        sorted by cost (ties by node id, so the lists are deterministic).
    """
    n = costs.shape[0]
    k = max(1, min(int(k), n - 1))
    if n <= IN_PLACE_LISTS_N:
        c = np.array(costs, dtype=np.float64, copy=True)
        np.fill_diagonal(c, np.inf)
        return cheapest(c, k), cheapest(np.ascontiguousarray(c.T), k)
    from covtsp.solvers import _neighbour_kernels as nk

    c = np.ascontiguousarray(costs, dtype=np.float64)
    out = np.empty((n, k), dtype=np.int64)
    nk.cheapest_successors(c, out)
    if symmetric:
        return out, out.copy()
    inn = np.empty((n, k), dtype=np.int64)
    nk.cheapest_predecessors(c, inn)
    return out, inn


def cheapest(c: np.ndarray, k: int) -> np.ndarray:
    """The ``k`` columns of smallest ``c[i, j]`` in every row ``i``, sorted by (value, column)."""
    n = c.shape[0]
    if k < n - 1:
        part = np.argpartition(c, k, axis=1)[:, : k + 1]
    else:
        part = np.tile(np.arange(n), (n, 1))
    vals = np.take_along_axis(c, part, axis=1)
    # lexsort by (cost, node id): stable and reproducible
    order = np.lexsort((part, vals), axis=1)
    part = np.take_along_axis(part, order, axis=1)[:, :k]
    return np.ascontiguousarray(part, dtype=np.int64)


def move_eps(costs: np.ndarray) -> float:
    """Smallest gain that counts as an improvement (guards float round-off)."""
    # max |c| as max(max c, -min c): the same number without an n x n temporary of |c|
    scale = max(float(np.max(costs)), -float(np.min(costs))) if costs.size else 1.0
    return 1e-9 * max(scale, 1e-300)


# ---------------------------------------------------------------- random numbers
# A tiny counter-free generator (xorshift64*) so kernels stay deterministic given the
# seed handed in from the solver's numpy Generator (no global random state anywhere).


@njit(cache=True)
def rand_u64(state: np.ndarray) -> np.uint64:
    x = state[0]
    x ^= x >> np.uint64(12)
    x ^= x << np.uint64(25)
    x ^= x >> np.uint64(27)
    state[0] = x
    return x * np.uint64(2685821657736338717)


@njit(cache=True)
def rand_int(state: np.ndarray, k: int) -> int:
    """Uniform integer in ``0 .. k-1``."""
    return int(rand_u64(state) >> np.uint64(11)) % k


@njit(cache=True)
def rand_float(state: np.ndarray) -> float:
    """Uniform float in [0, 1)."""
    return float(rand_u64(state) >> np.uint64(11)) * (1.0 / 9007199254740992.0)


# ---------------------------------------------------------------- tour helpers


@njit(cache=True)
def fill_pos(tour: np.ndarray, pos: np.ndarray) -> None:
    for k in range(tour.shape[0]):
        pos[tour[k]] = k


@njit(cache=True)
def fill_prefix(costs: np.ndarray, tour: np.ndarray, F: np.ndarray, G: np.ndarray) -> None:
    """``F[k]`` / ``G[k]``: cost of the first k tour arcs forwards / backwards."""
    n = tour.shape[0]
    F[0] = 0.0
    G[0] = 0.0
    for k in range(n):
        u = tour[k]
        v = tour[k + 1] if k + 1 < n else tour[0]
        F[k + 1] = F[k] + costs[u, v]
        G[k + 1] = G[k] + costs[v, u]


@njit(cache=True)
def path_sum(P: np.ndarray, p: int, q: int, n: int) -> float:
    """Sum of the tour arcs at positions p .. q-1 (cyclic), from prefix sums P."""
    if p <= q:
        return P[q] - P[p]
    return P[n] - P[p] + P[q]


@njit(cache=True)
def two_opt_delta(costs: np.ndarray, tour: np.ndarray, pos: np.ndarray, x: int, y: int) -> float:
    """Exact cost change of the 2-opt move (x, succ x), (y, succ y) -> (x, y), (succ x, succ y).

    O(n) reference version (no prefix sums) used by tests to check the O(1) kernel.
    """
    n = tour.shape[0]
    x1 = tour[(pos[x] + 1) % n]
    y1 = tour[(pos[y] + 1) % n]
    d = costs[x, y] + costs[x1, y1] - costs[x, x1] - costs[y, y1]
    p = pos[x1]
    while True:
        u = tour[p]
        if u == y:
            break
        v = tour[(p + 1) % n]
        d += costs[v, u] - costs[u, v]
        p = (p + 1) % n
    return d


@njit(cache=True)
def two_opt_delta_fast(costs, pos, x, x1, y, y1, sym, F, G):
    """O(1) cost change of the 2-opt move (x, x1), (y, y1) -> (x, y), (x1, y1).

    On asymmetric costs the path x1 .. y is paid backwards afterwards: its forward
    and backward costs come from the prefix sums F and G of the current tour.
    """
    n = pos.shape[0]
    d = costs[x, y] + costs[x1, y1] - costs[x, x1] - costs[y, y1]
    if not sym:
        d += path_sum(G, pos[x1], pos[y], n) - path_sum(F, pos[x1], pos[y], n)
    return d


@njit(cache=True)
def reverse_positions(tour: np.ndarray, pos: np.ndarray, i: int, j: int) -> None:
    """Reverse the cyclic tour positions i .. j (inclusive) in place (``pos`` kept the inverse)."""
    n = tour.shape[0]
    length = (j - i) % n + 1
    for s in range(length // 2):
        a = (i + s) % n
        b = (j - s) % n
        u = tour[a]
        v = tour[b]
        tour[a] = v
        tour[b] = u
        pos[v] = a
        pos[u] = b


@njit(cache=True)
def _swap_adjacent(tour: np.ndarray, pos: np.ndarray, buf: np.ndarray, start: int, l1: int, l2: int) -> None:
    """Cyclic positions start.. hold chunk P (l1 nodes) then chunk Q (l2): make it Q then P."""
    n = tour.shape[0]
    for s in range(l2):
        buf[s] = tour[(start + l1 + s) % n]
    for s in range(l1):
        buf[l2 + s] = tour[(start + s) % n]
    for s in range(l1 + l2):
        p = (start + s) % n
        tour[p] = buf[s]
        pos[buf[s]] = p


@njit(cache=True)
def exchange(tour: np.ndarray, pos: np.ndarray, buf: np.ndarray, x: int, y: int, z: int) -> None:
    """Apply the reversal-free 3-opt move: ``x [x1..y] [y1..z] z1`` -> ``x [y1..z] [x1..y] z1``.

    The cycle is three chunks A = x1..y, B = y1..z, C = z1..x; the new cycle is
    B A C, which is also A C B and C B A up to rotation, so the two shortest
    adjacent chunks are swapped.
    """
    n = tour.shape[0]
    px1 = (pos[x] + 1) % n
    py1 = (pos[y] + 1) % n
    pz1 = (pos[z] + 1) % n
    la = (py1 - px1) % n
    lb = (pz1 - py1) % n
    lc = n - la - lb
    if la + lb <= lb + lc and la + lb <= lc + la:
        _swap_adjacent(tour, pos, buf, px1, la, lb)
    elif lb + lc <= lc + la:
        _swap_adjacent(tour, pos, buf, py1, lb, lc)
    else:
        _swap_adjacent(tour, pos, buf, pz1, lc, la)


# ---------------------------------------------------------------- typed workspaces


class SearchSpace(NamedTuple):
    """What a search reads and never writes: the instance, its neighbour lists, the moves."""

    #: the n x n cost matrix (float64, C-contiguous)
    costs: np.ndarray
    #: the K cheapest successors / predecessors of every node (:func:`neighbour_lists`)
    nbr_out: np.ndarray
    nbr_in: np.ndarray
    #: bit set of :data:`TWO_OPT`, :data:`OR_OPT`, :data:`OR_3OPT` (:data:`TWO_OPT_BEST`:
    #: the best instead of the first improving 2-opt move per node)
    moves: int
    #: longest segment or-opt moves
    max_seg: int
    #: the costs are symmetric: 2-opt needs no re-costing (``F``/``G`` unused)
    sym: bool
    #: smallest gain that counts as an improvement (:func:`move_eps`)
    eps: float


class SearchWork(NamedTuple):
    """Work arrays of a search on tours of n nodes, reused across calls (the queue is
    kept across calls, so a run can be resumed after a clock check)."""

    #: node -> position in the tour
    pos: np.ndarray
    #: the work queue of nodes (circular, n slots), membership flags, ``[head, count]``
    queue: np.ndarray
    inq: np.ndarray
    qs: np.ndarray
    #: prefix sums (n + 1) of the tour's forward / backward arc costs, valid when the
    #: asymmetric 2-opt runs
    F: np.ndarray
    G: np.ndarray
    #: scratch of the block exchange (n)
    buf: np.ndarray

    @classmethod
    def empty(cls, n: int) -> SearchWork:
        """Zeroed work arrays for tours of ``n`` nodes."""
        ints = np.zeros((4, n), dtype=np.int64)
        return cls(
            ints[0],
            ints[1],
            np.zeros(n, dtype=np.bool_),
            ints[2, :2],
            np.zeros(n + 1),
            np.zeros(n + 1),
            ints[3],
        )


# ---------------------------------------------------------------- work queue


@njit(cache=True)
def push_node(queue: np.ndarray, inq: np.ndarray, qs: np.ndarray, v: int) -> None:
    if inq[v]:
        return
    n = queue.shape[0]
    queue[(qs[0] + qs[1]) % n] = v
    qs[1] += 1
    inq[v] = True


@njit(cache=True)
def pop_node(queue: np.ndarray, inq: np.ndarray, qs: np.ndarray) -> int:
    n = queue.shape[0]
    v = queue[qs[0]]
    qs[0] = (qs[0] + 1) % n
    qs[1] -= 1
    inq[v] = False
    return v


@njit(cache=True)
def queue_nodes(nodes: np.ndarray, queue: np.ndarray, inq: np.ndarray, qs: np.ndarray) -> None:
    """Empty the work queue and put ``nodes`` on it, in order (a whole tour queues
    every node in tour order, which keeps runs reproducible)."""
    qs[0] = 0
    qs[1] = 0
    inq[:] = False
    for k in range(nodes.shape[0]):
        push_node(queue, inq, qs, nodes[k])


@njit(cache=True)
def _requeue(w: SearchWork, a: int, b: int, c: int, d: int) -> None:
    """Look at the ends of the changed arcs again."""
    push_node(w.queue, w.inq, w.qs, a)
    push_node(w.queue, w.inq, w.qs, b)
    push_node(w.queue, w.inq, w.qs, c)
    push_node(w.queue, w.inq, w.qs, d)


# ---------------------------------------------------------------- moves


@njit(cache=True)
def _two_opt_at(sp: SearchSpace, tour: np.ndarray, w: SearchWork, a: int, best: bool) -> bool:
    """An improving 2-opt move with a new arc out of ``a`` (the first found, or the
    best over both cases when ``best``); applies it. True if one was found."""
    costs = sp.costs
    nbr_out = sp.nbr_out
    pos = w.pos
    F = w.F
    G = w.G
    sym = sp.sym
    eps = sp.eps
    n = tour.shape[0]
    k = nbr_out.shape[1]
    bd = -eps
    bx = -1
    bx1 = -1
    by = -1
    by1 = -1
    for case in range(2):
        if case == 0:  # a = x, new arc x -> y
            x = a
            x1 = tour[(pos[x] + 1) % n]
        else:  # a = x1, new arc x1 -> y1
            x1 = a
            x = tour[(pos[x1] - 1) % n]
        cxx1 = costs[x, x1]
        for t in range(k):
            b = nbr_out[a, t]
            # Neighbour lists are sorted, so on symmetric costs no later candidate can
            # start an improving move once the new arc costs more than the removed one
            # (the classic gain criterion). On asymmetric costs the reversed path's
            # change can pay for two dearer arcs, so every candidate is evaluated.
            if sym and cxx1 - costs[a, b] <= eps:
                break
            if case == 0:
                y = b
                if y == x1:
                    continue
                y1 = tour[(pos[y] + 1) % n]
            else:
                y1 = b
                y = tour[(pos[y1] - 1) % n]
                if y == x1:
                    continue
            d = two_opt_delta_fast(costs, pos, x, x1, y, y1, sym, F, G)
            if d < bd:
                bd = d
                bx = x
                bx1 = x1
                by = y
                by1 = y1
                if not best:
                    break
        if bx >= 0 and not best:
            break
    if bx < 0:
        return False
    _apply_two_opt(sp, tour, w, bx, bx1, by, by1)
    _requeue(w, bx, bx1, by, by1)
    return True


@njit(cache=True)
def _apply_two_opt(
    sp: SearchSpace, tour: np.ndarray, w: SearchWork, x: int, x1: int, y: int, y1: int
) -> None:
    n = tour.shape[0]
    pos = w.pos
    i = pos[x1]
    j = pos[y]
    length = (j - i) % n + 1
    if sp.sym and 2 * length > n:
        # same cost either way on symmetric costs: reverse the shorter side y1 .. x
        reverse_positions(tour, pos, pos[y1], pos[x])
    else:
        reverse_positions(tour, pos, i, j)
    if not sp.sym:
        fill_prefix(sp.costs, tour, w.F, w.G)


@njit(cache=True)
def _or_opt_at(sp: SearchSpace, tour: np.ndarray, w: SearchWork, a: int, prefix: bool) -> bool:
    """First improving or-opt move of a segment that starts or ends at ``a``; applies it
    (and refreshes the prefix sums when ``prefix``)."""
    costs = sp.costs
    nbr_out = sp.nbr_out
    nbr_in = sp.nbr_in
    pos = w.pos
    eps = sp.eps
    n = tour.shape[0]
    k = nbr_out.shape[1]
    pa = pos[a]
    for length in range(1, sp.max_seg + 1):
        if n - length < 3:
            break
        for side in range(2):
            if side == 1 and length == 1:
                break
            if side == 0:
                ps = pa
            else:
                ps = (pa - length + 1) % n
            s1 = tour[ps]
            sl = tour[(ps + length - 1) % n]
            p = tour[(ps - 1) % n]
            nx = tour[(ps + length) % n]
            rem = costs[p, s1] + costs[sl, nx] - costs[p, nx]
            if rem <= eps:
                continue
            # insertion points (u, u1) with a cheap arc u -> s1 ...
            for t in range(k):
                u = nbr_in[s1, t]
                if costs[u, s1] >= rem:
                    break
                if (pos[u] - ps) % n < length or u == p:
                    continue
                u1 = tour[(pos[u] + 1) % n]
                d = costs[u, s1] + costs[sl, u1] - costs[u, u1] - rem
                if d < -eps:
                    _apply_or(sp, tour, w, prefix, p, sl, u, nx, s1, u1)
                    return True
            # ... or with a cheap arc sl -> u1
            for t in range(k):
                u1 = nbr_out[sl, t]
                if costs[sl, u1] >= rem:
                    break
                if (pos[u1] - ps) % n < length or u1 == nx:
                    continue
                u = tour[(pos[u1] - 1) % n]
                d = costs[u, s1] + costs[sl, u1] - costs[u, u1] - rem
                if d < -eps:
                    _apply_or(sp, tour, w, prefix, p, sl, u, nx, s1, u1)
                    return True
    return False


@njit(cache=True)
def _apply_or(sp, tour, w, prefix, p, sl, u, nx, s1, u1):
    # segment s1..sl between p and nx goes between u and u1: chunks S, nx..u swap
    exchange(tour, w.pos, w.buf, p, sl, u)
    if prefix:
        fill_prefix(sp.costs, tour, w.F, w.G)
    _requeue(w, p, nx, s1, sl)
    push_node(w.queue, w.inq, w.qs, u)
    push_node(w.queue, w.inq, w.qs, u1)


@njit(cache=True)
def _or3_at(sp: SearchSpace, tour: np.ndarray, w: SearchWork, a: int, prefix: bool) -> bool:
    """First improving segment-exchange (or-3opt) move with new arc ``a -> y1``; applies it
    (and refreshes the prefix sums when ``prefix``)."""
    n = tour.shape[0]
    if n < 5:
        return False
    costs = sp.costs
    nbr_out = sp.nbr_out
    nbr_in = sp.nbr_in
    pos = w.pos
    eps = sp.eps
    k = nbr_out.shape[1]
    x = a
    px = pos[x]
    x1 = tour[(px + 1) % n]
    cxx1 = costs[x, x1]
    for t in range(k):
        y1 = nbr_out[x, t]
        g1 = cxx1 - costs[x, y1]
        if g1 <= eps:
            break
        if y1 == x1:
            continue
        ry1 = (pos[y1] - px) % n
        y = tour[(pos[y1] - 1) % n]
        g2base = g1 + costs[y, y1]
        for s in range(k):
            z = nbr_in[x1, s]
            g2 = g2base - costs[z, x1]
            if g2 <= eps:
                break
            rz = (pos[z] - px) % n
            if rz < ry1:
                continue
            z1 = tour[(pos[z] + 1) % n]
            gain = g2 + costs[z, z1] - costs[y, z1]
            if gain > eps:
                exchange(tour, pos, w.buf, x, y, z)
                if prefix:
                    fill_prefix(costs, tour, w.F, w.G)
                _requeue(w, x, x1, y, y1)
                push_node(w.queue, w.inq, w.qs, z)
                push_node(w.queue, w.inq, w.qs, z1)
                return True
    return False


@njit(cache=True)
def local_search(sp: SearchSpace, tour: np.ndarray, w: SearchWork, max_moves: int) -> int:
    """Improve ``tour`` in place with the moves ``sp.moves`` until the work queue
    ``w.queue`` empties or ``max_moves`` moves are made.

    ``w.pos`` is the inverse of ``tour`` on entry, and ``w.F`` / ``w.G`` its prefix sums
    when the costs are asymmetric; both are kept current.

    Returns
    -------
    int
        Improving moves applied (each strictly lowers the cost by more than ``sp.eps``).
    """
    done = 0
    moves = sp.moves
    # the prefix sums serve the asymmetric 2-opt only: or-moves skip their O(n) refresh without it
    prefix = not sp.sym and (moves & TWO_OPT) != 0
    best_two_opt = (moves & TWO_OPT_BEST) != 0
    queue = w.queue
    inq = w.inq
    qs = w.qs
    while qs[1] > 0 and done < max_moves:
        a = pop_node(queue, inq, qs)
        improved = True
        while improved and done < max_moves:
            improved = False
            if moves & TWO_OPT:
                improved = _two_opt_at(sp, tour, w, a, best_two_opt)
            if not improved and (moves & OR_OPT):
                improved = _or_opt_at(sp, tour, w, a, prefix)
            if not improved and (moves & OR_3OPT):
                improved = _or3_at(sp, tour, w, a, prefix)
            if improved:
                done += 1
    return done


class LocalSearch:
    """Python-side driver: owns the work arrays, runs the kernel in chunks against a clock.

    Parameters
    ----------
    costs
        Cost matrix (float64, C-contiguous).
    k
        Neighbour-list length.
    moves
        Bit set of move types.
    max_segment
        Longest or-opt segment.
    """

    def __init__(
        self,
        costs: np.ndarray,
        k: int,
        moves: int,
        max_segment: int = 3,
        neighbours: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        # read-only, as an Instance's matrix: the kernels are compiled for that array type only
        self.costs = read_only(np.ascontiguousarray(costs, dtype=np.float64))
        n = self.costs.shape[0]
        self.n = n
        self.sym = bool(np.array_equal(self.costs, self.costs.T))
        nbr_out, nbr_in = (
            neighbours if neighbours is not None else neighbour_lists(self.costs, k, symmetric=self.sym)
        )
        self.space = SearchSpace(
            self.costs, nbr_out, nbr_in, int(moves), int(max_segment), self.sym, move_eps(self.costs)
        )
        self.work = SearchWork.empty(n)

    def run(
        self,
        tour: np.ndarray,
        *,
        deadline: float = float("inf"),
        max_moves: int | None = None,
        chunk: int = 2000,
    ) -> tuple[np.ndarray, int, bool]:
        """Improve a copy of ``tour`` to a local optimum (or until the deadline / move cap).

        Returns
        -------
        (tour, moves, stopped_early)
            ``stopped_early`` is True when the deadline or ``max_moves`` ended the run
            before a local optimum was reached.
        """
        t = np.array(tour, dtype=np.int64, copy=True)
        w = self.work
        fill_pos(t, w.pos)
        if not self.sym:
            fill_prefix(self.costs, t, w.F, w.G)
        queue_nodes(t, w.queue, w.inq, w.qs)
        total = 0
        since_sweep = 0
        cap = np.iinfo(np.int64).max if max_moves is None else int(max_moves)
        while True:
            while w.qs[1] > 0:
                if total >= cap or time.perf_counter() >= deadline:
                    return t, total, True
                done = local_search(self.space, t, w, min(chunk, cap - total))
                total += done
                since_sweep += done
            if since_sweep == 0:
                return t, total, False
            # don't-look bits are a heuristic (a move's gain also depends on arcs away from
            # the node that owns it): one more sweep over every node makes the result a true
            # local optimum of the neighbour-list neighbourhood
            since_sweep = 0
            queue_nodes(t, w.queue, w.inq, w.qs)


def warmup() -> None:
    """Compile every kernel on tiny symmetric and asymmetric instances (read-only matrices, as
    an Instance's and :class:`LocalSearch`'s are: numba compiles a writable twin apart)."""
    rng = np.random.default_rng(0)
    for sym in (True, False):
        c = rng.random((8, 8))
        if sym:
            c = c + c.T
        np.fill_diagonal(c, 0.0)
        c = read_only(c)
        ls = LocalSearch(c, 5, TWO_OPT | OR_OPT | OR_3OPT)
        ls.run(np.arange(8))
        t = np.arange(8)
        p = np.zeros(8, dtype=np.int64)
        fill_pos(t, p)
        two_opt_delta(c, t, p, 0, 4)
    s = np.array([np.uint64(1)], dtype=np.uint64)
    rand_int(s, 3)
    rand_float(s)
    # the neighbour lists' kernels (used above IN_PLACE_LISTS_N nodes, on the read-only matrix)
    from covtsp.solvers import _neighbour_kernels as nk

    lists = np.empty((8, 3), dtype=np.int64)
    nk.cheapest_successors(c, lists)
    nk.cheapest_predecessors(c, lists)
    nk.cheapest_reduced(c, np.zeros(8), np.zeros(8), lists)  # lk's lists under the assignment's duals


def improve(
    instance: Instance,
    *,
    start_tour: np.ndarray,
    phases: list[int],
    neighbours: int,
    max_segment: int,
    budget: Budget,
) -> SolverOutput:
    """Shared driver of the local-search solvers: run ``phases`` (move bit sets) in turn.

    Each phase runs to its local optimum; the budget's deadline and ``max_iterations``
    (counted in improving moves over all phases) are checked between kernel chunks.
    The tour only ever improves, so the result is never worse than ``start_tour``.
    """
    from covtsp.solver import SolverOutput, Status, StopReason
    from covtsp.tour import tour_cost

    costs = np.ascontiguousarray(instance.costs)
    nb = neighbour_lists(costs, neighbours)
    tour = np.asarray(start_tour, dtype=np.int64)
    history = [(budget.elapsed(), tour_cost(costs, tour))]
    deadline = budget.deadline()
    cap = budget.max_iterations
    total = 0
    stop = StopReason.COMPLETED
    for moves in phases:
        ls = LocalSearch(costs, neighbours, moves, max_segment, neighbours=nb)
        left = None if cap is None else cap - total
        tour, done, early = ls.run(tour, deadline=deadline, max_moves=left)
        total += done
        if early:
            stop = StopReason.TIME_LIMIT if time.perf_counter() >= deadline else StopReason.ITERATION_LIMIT
            break
    history.append((budget.elapsed(), tour_cost(costs, tour)))
    return SolverOutput(
        tour=tour,
        status=Status.FEASIBLE,
        stop_reason=stop,
        iterations=total,
        history=history,
        message=f"{total} improving moves",
    )
