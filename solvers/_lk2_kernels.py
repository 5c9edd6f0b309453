"""Compiled kernels of ga's symmetric Lin-Kernighan step (private to solvers/_ga_kernels.py).

The classic Lin-Kernighan move on symmetric costs, built from 2-opt moves (the "LK with
2-opt basis moves" of Johnson and McGeoch, "The traveling salesman problem: a case study
in local optimization", 1997): from a tour edge ``(t1, t2)``, one *step* adds ``(t2, t3)``
for a candidate ``t3`` of ``t2``, removes ``(t3, t4)`` with ``t4`` the neighbour of
``t3`` that keeps a tour, and closes with ``(t4, t1)``: a 2-opt move. The next step breaks the closing
edge ``(t1, t4)`` again, so a chain of ``d`` steps is a sequential ``2d``-opt move.
Unlike the reversal-free chains of :mod:`covtsp.solvers._lk_kernels` every step may
reverse a path, which on symmetric costs is free: these are the moves that reach the
deep local optima on non-metric costs (uniform random symmetric matrices, where 2-opt
plus or-opt stop 10 % above the optimum).

With ``moves = 3`` a step may also be a sequential 3-opt move (LKH's basic 3-opt move):
``t4`` the *other* neighbour of ``t3`` (closing with ``(t4, t1)`` would split the tour),
then ``(t4, t5)`` added for a candidate ``t5`` of ``t4`` on the path ``t2 .. t3``,
``(t5, t6)`` removed with ``t6`` either neighbour of ``t5`` on that path, and the step
closes with ``(t6, t1)``; it is applied as two or three 2-opt moves. On uniform random
matrices the 2-opt steps alone stop far above the optimum (every step has one ``t4``);
the 3-opt steps double the choices at every depth.

Search: the gain criterion (every partial gain ``G_i`` positive), the first step tries up
to ``breadth1`` alternatives, the second ``breadth2``, deeper ones only the best (the
alternative with the largest gain of the step), up to ``max_depth`` steps; the best
closed tour seen along the chain is kept when it gains more than ``eps``. An edge added
by the chain is never removed later in it.

The steps are searched on *tentative tours*: the tour after ``d`` steps of the chain is a
list of segments of the array tour (each read forwards or backwards), a 2-opt move splits
at most two segments and reverses the order of those between them, so a tentative step
costs O(segments) and backing up costs nothing (each depth keeps its own list). Only
the chain kept is made on the array tour, as the same 2-opt moves (each reversing the
shorter of the two paths), so the tours are those of making every step on the array
and undoing it (the version before). Measured with the chains alone (same tours): smat
n = 1,000 about as fast as before (the array reversals were not what the chains cost
there: evaluating the alternatives is), fnl4461 with the 2-opt steps 22 % faster
(benchmarks/README.md, "tentative tours"). Don't-look bits are the FIFO work queue of
:mod:`covtsp.solvers._local_search`: the ends of every changed edge go back on it.

The chain's state lives in a :class:`Lk2Work` (NamedTuple of arrays, allocated once per
run).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from covtsp.solvers._local_search import SearchWork, pop_node, push_node, reverse_positions

#: 2-opt moves a step may make (a 3-opt step: up to three)
_MOVES_PER_STEP = 3


class Lk2Work(NamedTuple):
    """Work arrays of the chain search, for chains of up to ``max_depth`` steps."""

    #: per depth: each alternative's t3, t5 (-1: a 2-opt step) and kind (0: 2-opt step,
    #: 1: 3-opt step with t6 after t5, 2: with t6 before t5), its score, how many
    #: alternatives, the next one to try
    alt: np.ndarray
    alt5: np.ndarray
    altk: np.ndarray
    score: np.ndarray
    altn: np.ndarray
    alti: np.ndarray
    #: per depth: the t2 the step starts from, its t3 .. t6 (t5 = t6 = -1 for a 2-opt
    #: step), its kind, and the gain G before it
    t2s: np.ndarray
    t3s: np.ndarray
    t4s: np.ndarray
    t5s: np.ndarray
    t6s: np.ndarray
    ks: np.ndarray
    g: np.ndarray
    #: per depth: the tour the chain's first ``depth`` steps made, as a list of ``sn[depth]``
    #: segments of the array tour (positions ``slo .. shi``, read backwards when ``srev``),
    #: the first at tour offset 0, each at offset ``soff``
    slo: np.ndarray
    shi: np.ndarray
    srev: np.ndarray
    soff: np.ndarray
    sn: np.ndarray
    #: the number of steps of the chain last applied
    done: np.ndarray

    @classmethod
    def empty(cls, max_depth: int, k: int) -> Lk2Work:
        """Zeroed arrays for chains of ``max_depth`` steps over ``k`` candidates per node."""
        d = max(1, max_depth) + 1
        k = max(1, k)
        alts = np.zeros((3, d, k), dtype=np.int64)
        ints = np.zeros((10, d), dtype=np.int64)
        # every 2-opt move cuts at most two segments
        segs = np.zeros((4, d, 2 * _MOVES_PER_STEP * d + 2), dtype=np.int64)
        return cls(
            alts[0],
            alts[1],
            alts[2],
            np.zeros((d, k)),
            ints[0],
            ints[1],
            ints[2],
            ints[3],
            ints[4],
            ints[5],
            ints[6],
            ints[7],
            np.zeros(d),
            segs[0],
            segs[1],
            segs[2],
            segs[3],
            ints[8],
            ints[9, :1],
        )


# The tentative tour of a chain: every step is made on a list of segments of the array
# tour (a 2-opt move splits at most two segments and reverses the order of those between),
# so a step costs O(segments) instead of O(n) reversals of the array; only the chain kept
# is made on the array (by the same 2-opt moves). Positions below are offsets in the
# tentative tour of depth d.


@njit(cache=True)
def _locate(w: Lk2Work, d, p) -> int:
    """The segment of depth ``d`` holding array position ``p``."""
    for k in range(w.sn[d]):
        if w.slo[d, k] <= p <= w.shi[d, k]:
            return k
    return -1


@njit(cache=True)
def _vpos(w: Lk2Work, pos, d, v) -> int:
    """The offset of node ``v`` in the tentative tour of depth ``d``."""
    p = pos[v]
    k = _locate(w, d, p)
    if w.srev[d, k]:
        return w.soff[d, k] + w.shi[d, k] - p
    return w.soff[d, k] + p - w.slo[d, k]


@njit(cache=True)
def _vnext(w: Lk2Work, tour, pos, d, v, step) -> int:
    """The node after ``v`` (``step`` 1) or before it (-1) in the tentative tour."""
    p = pos[v]
    k = _locate(w, d, p)
    fwd = (step == 1) != (w.srev[d, k] != 0)  # towards the segment's higher positions
    if fwd and p < w.shi[d, k]:
        return tour[p + 1]
    if not fwd and p > w.slo[d, k]:
        return tour[p - 1]
    m = w.sn[d]
    k2 = (k + step) % m
    # the first node of the next segment (step 1) or the last of the previous one
    if (step == 1) != (w.srev[d, k2] != 0):
        return tour[w.slo[d, k2]]
    return tour[w.shi[d, k2]]


@njit(cache=True)
def _split(w: Lk2Work, d, q) -> int:
    """Make offset ``q`` the start of a segment of depth ``d``; returns that segment."""
    m = w.sn[d]
    k = m - 1
    while w.soff[d, k] > q:
        k -= 1
    if w.soff[d, k] == q:
        return k
    for r in range(m, k + 1, -1):  # make room for segment k + 1
        w.slo[d, r] = w.slo[d, r - 1]
        w.shi[d, r] = w.shi[d, r - 1]
        w.srev[d, r] = w.srev[d, r - 1]
        w.soff[d, r] = w.soff[d, r - 1]
    w.sn[d] = m + 1
    first = q - w.soff[d, k]  # nodes of segment k before offset q
    lo, hi = w.slo[d, k], w.shi[d, k]
    if w.srev[d, k]:
        w.slo[d, k] = hi - first + 1
        w.shi[d, k + 1] = hi - first
        w.slo[d, k + 1] = lo
    else:
        w.shi[d, k] = lo + first - 1
        w.slo[d, k + 1] = lo + first
        w.shi[d, k + 1] = hi
    w.srev[d, k + 1] = w.srev[d, k]
    w.soff[d, k + 1] = q
    return k + 1


@njit(cache=True)
def _vreverse(w: Lk2Work, n, d, i, j) -> None:
    """Reverse offsets ``i .. j`` (``i <= j``) of the tentative tour of depth ``d``."""
    a = _split(w, d, i)
    b = _split(w, d, j + 1) if j + 1 < n else w.sn[d]
    lo, hi = a, b - 1
    while lo < hi:
        for arr in (w.slo, w.shi, w.srev):
            t = arr[d, lo]
            arr[d, lo] = arr[d, hi]
            arr[d, hi] = t
        lo += 1
        hi -= 1
    q = i
    for k in range(a, b):
        w.srev[d, k] = 1 - w.srev[d, k]
        w.soff[d, k] = q
        q += w.shi[d, k] - w.slo[d, k] + 1


@njit(cache=True)
def _vtwo_opt_move(tour, pos, w: Lk2Work, d, t1, t2, t3, t4) -> None:
    """:func:`_two_opt_move` on the tentative tour of depth ``d``: reverse the path
    t2 .. t4 or, when it wraps past offset 0, the path t3 .. t1 (the same tour)."""
    n = tour.shape[0]
    if _vnext(w, tour, pos, d, t1, int(1)) == t2:  # forwards: t1 t2 .. t4 t3
        i, j = _vpos(w, pos, d, t2), _vpos(w, pos, d, t4)
    else:  # backwards: t3 t4 .. t2 t1
        i, j = _vpos(w, pos, d, t4), _vpos(w, pos, d, t2)
    if i <= j:
        _vreverse(w, n, d, i, j)
    else:
        _vreverse(w, n, d, j + 1, i - 1)


@njit(cache=True)
def _two_opt_move(tour, pos, t1, t2, t3, t4) -> None:
    """Replace the edges (t1, t2), (t4, t3) by (t2, t3), (t4, t1) on the array tour, where
    t2 follows t1 and t3 follows t4 in one direction of the tour: reverse the path
    t2 .. t4 or, when that is the longer one, the path t3 .. t1 (the same tour on
    symmetric costs)."""
    n = tour.shape[0]
    if tour[(pos[t1] + 1) % n] == t2:  # forwards: t1 t2 .. t4 t3
        i, j = pos[t2], pos[t4]
    else:  # backwards: t3 t4 .. t2 t1
        i, j = pos[t4], pos[t2]
    if 2 * ((j - i) % n + 1) > n:
        i, j = (j + 1) % n, (i - 1) % n
    reverse_positions(tour, pos, i, j)


@njit(cache=True)
def _step_moves(tour, pos, w: Lk2Work, d, t1, t2, t3, t4, t5, t6, kind) -> None:
    """Make the step (see the module docstring) as 2-opt moves: on the tentative tour of
    depth ``d`` when ``d >= 0``, else on the array tour."""
    if kind == 0:  # t1 t2 .. t4 t3  ->  t1 t4 .. t2 t3
        a = (t1, t2, t3, t4)
        b = (-1, -1, -1, -1)
        c = (-1, -1, -1, -1)
    elif kind == 1:  # t1 t2 .. t5 t6 .. t3 t4  ->  t1 t6 .. t3 t2 .. t5 t4
        a = (t1, t2, t6, t5)
        b = (t1, t5, t4, t3)
        c = (t1, t3, t2, t6)
    else:  # t1 t2 .. t6 t5 .. t3 t4  ->  t1 t6 .. t2 t3 .. t5 t4
        a = (t1, t2, t5, t6)
        b = (t2, t5, t4, t3)
        c = (-1, -1, -1, -1)
    for mv in (a, b, c):
        if mv[0] < 0:
            break
        if d >= 0:
            _vtwo_opt_move(tour, pos, w, d, mv[0], mv[1], mv[2], mv[3])
        else:
            _two_opt_move(tour, pos, mv[0], mv[1], mv[2], mv[3])


@njit(cache=True)
def _was_added(w: Lk2Work, depth: int, a: int, b: int) -> bool:
    """The edge (a, b) is one the chain added in its first ``depth`` steps."""
    for k in range(depth):
        x = w.t2s[k]
        y = w.t3s[k]
        if (x == a and y == b) or (x == b and y == a):
            return True
        x = w.t4s[k]
        y = w.t5s[k]
        if y >= 0 and ((x == a and y == b) or (x == b and y == a)):
            return True
    return False


@njit(cache=True)
def _offer(w: Lk2Work, depth, breadth, m, s, t3, t5, kind) -> int:
    """Insert an alternative of score ``s`` into the ``m`` kept ones (best first, at most
    ``breadth``); returns the new count."""
    r = m
    while r > 0 and w.score[depth, r - 1] < s:
        if r < breadth:
            w.score[depth, r] = w.score[depth, r - 1]
            w.alt[depth, r] = w.alt[depth, r - 1]
            w.alt5[depth, r] = w.alt5[depth, r - 1]
            w.altk[depth, r] = w.altk[depth, r - 1]
        r -= 1
    if r < breadth:
        w.score[depth, r] = s
        w.alt[depth, r] = t3
        w.alt5[depth, r] = t5
        w.altk[depth, r] = kind
        if m < breadth:
            m += 1
    return m


@njit(cache=True)
def _three_opt_alternatives(costs, cand, tour, pos, w: Lk2Work, t1, depth, breadth, eps, t3, step, m):
    """The 3-opt steps through ``t3`` offered to ``alt[depth]``; returns the new count."""
    n = tour.shape[0]
    t2 = w.t2s[depth]
    g1 = w.g[depth] - costs[t2, t3]  # the gain after adding (t2, t3)
    t4 = _vnext(w, tour, pos, depth, t3, step)
    if t4 == t1 or _was_added(w, depth, t3, t4):
        return m
    g2 = g1 + costs[t3, t4]
    p2 = _vpos(w, pos, depth, t2)
    span = ((_vpos(w, pos, depth, t3) - p2) * step) % n  # the path t2 .. t3 in the step's direction
    for q in range(cand.shape[1]):
        t5 = cand[t4, q]
        if t5 == t3:
            continue
        g3 = g2 - costs[t4, t5]
        if g3 <= eps:
            continue
        off = ((_vpos(w, pos, depth, t5) - p2) * step) % n
        if off > span:
            continue  # not on the path t2 .. t3
        for kind in range(1, 3):
            if kind == 1:
                t6 = _vnext(w, tour, pos, depth, t5, step)
            else:
                if t5 == t2:
                    continue
                t6 = _vnext(w, tour, pos, depth, t5, -step)
                if t6 == t2:
                    continue
            if _was_added(w, depth, t5, t6):
                continue
            s = g3 + costs[t5, t6] - w.g[depth]
            m = _offer(w, depth, breadth, m, s, t3, t5, kind)
    return m


@njit(cache=True)
def _alternatives(costs, cand, tour, pos, w: Lk2Work, t1, depth, breadth, eps, moves) -> None:
    """The steps from ``t2s[depth]`` with a positive partial gain, largest step gain
    first, at most ``breadth`` of them, into ``alt[depth]`` (3-opt steps too when
    ``moves == 3``), on the tentative tour of ``depth``."""
    t2 = w.t2s[depth]
    g = w.g[depth]
    step = 1 if _vnext(w, tour, pos, depth, t1, int(1)) == t2 else -1
    after = _vnext(w, tour, pos, depth, t2, step)
    m = int(0)
    for q in range(cand.shape[1]):
        t3 = cand[t2, q]
        if t3 == t1 or t3 == after:
            continue
        g1 = g - costs[t2, t3]
        if g1 <= eps:
            continue
        t4 = _vnext(w, tour, pos, depth, t3, -step)
        if not _was_added(w, depth, t3, t4):
            m = _offer(w, depth, breadth, m, costs[t3, t4] - costs[t2, t3], t3, int(-1), int(0))
        if moves == 3:
            m = _three_opt_alternatives(costs, cand, tour, pos, w, t1, depth, breadth, eps, t3, step, m)
    w.altn[depth] = m
    w.alti[depth] = 0


@njit(cache=True)
def _take_alternative(costs, tour, pos, w: Lk2Work, t1, depth, make) -> int:
    """Take the next alternative of ``depth``: its nodes into ``t3s .. t6s[depth]`` and,
    when ``make``, the tentative tour of ``depth + 1`` (that of ``depth`` with the step
    made); returns the node the next step starts from (``t2s[depth + 1]``, its gain in
    ``g[depth + 1]``)."""
    t2 = w.t2s[depth]
    a = w.alti[depth]
    w.alti[depth] = a + 1
    t3 = w.alt[depth, a]
    t5 = w.alt5[depth, a]
    kind = w.altk[depth, a]
    step = 1 if _vnext(w, tour, pos, depth, t1, int(1)) == t2 else -1
    g = w.g[depth] - costs[t2, t3]
    if kind == 0:
        t4 = _vnext(w, tour, pos, depth, t3, -step)
        t6 = -1
        last = t4
        g += costs[t3, t4]
    else:
        t4 = _vnext(w, tour, pos, depth, t3, step)
        t6 = _vnext(w, tour, pos, depth, t5, step if kind == 1 else -step)
        last = t6
        g += costs[t3, t4] - costs[t4, t5] + costs[t5, t6]
    if make:
        d = depth + 1
        m = w.sn[depth]
        w.sn[d] = m
        w.slo[d, :m] = w.slo[depth, :m]
        w.shi[d, :m] = w.shi[depth, :m]
        w.srev[d, :m] = w.srev[depth, :m]
        w.soff[d, :m] = w.soff[depth, :m]
        _step_moves(tour, pos, w, d, t1, t2, t3, t4, t5, t6, kind)
    w.t3s[depth] = t3
    w.t4s[depth] = t4
    w.t5s[depth] = t5
    w.t6s[depth] = t6
    w.ks[depth] = kind
    w.t2s[depth + 1] = last
    w.g[depth + 1] = g
    return last


@njit(cache=True)
def _chain(costs, cand, tour, pos, w: Lk2Work, t1, t2, max_depth, b1, b2, eps, moves) -> float:
    """The best chain of steps from the tour edge (t1, t2) (see the module docstring),
    searched on tentative tours: made on the array tour when it gains more than ``eps``,
    and its gain returned; else the tour is left as it was and 0 returned.
    ``w.t2s .. t6s[:w.done[0]]`` then hold the steps made."""
    n = tour.shape[0]
    b1 = min(b1, cand.shape[1])
    b2 = min(b2, cand.shape[1])
    depth = int(0)  # typed, not a literal: numba compiles a callee once per literal
    w.sn[0] = 1
    w.slo[0, 0] = 0
    w.shi[0, 0] = n - 1
    w.srev[0, 0] = 0
    w.soff[0, 0] = 0
    w.t2s[0] = t2
    w.g[0] = costs[t1, t2]
    _alternatives(costs, cand, tour, pos, w, t1, depth, b1, eps, moves)
    best = eps
    best_depth = 0
    while True:
        if w.alti[depth] < w.altn[depth]:
            last = _take_alternative(costs, tour, pos, w, t1, depth, depth + 1 < max_depth)
            depth += 1
            close = w.g[depth] - costs[last, t1]
            if close > best:
                best = close
                best_depth = depth
            if depth < max_depth:
                _alternatives(costs, cand, tour, pos, w, t1, depth, b2 if depth == 1 else 1, eps, moves)
            else:
                w.altn[depth] = 0
                w.alti[depth] = 0
            continue
        # no step left at this depth: keep the best chain found on the way here, or back up
        if best_depth > 0 or depth == 0:
            # t3s .. t6s[:best_depth] are the steps of the best chain: the deeper steps
            # tried after it never overwrite them (they are steps of larger depths)
            arr = int(-1)  # the array tour; typed, not a literal (numba compiles a callee per literal)
            for k in range(best_depth):
                _step_moves(tour, pos, w, arr, t1, w.t2s[k], w.t3s[k], w.t4s[k], w.t5s[k], w.t6s[k], w.ks[k])
            w.done[0] = best_depth
            return best if best_depth > 0 else 0.0
        depth -= 1


@njit(cache=True)
def lk2_run(costs, cand, tour, sw: SearchWork, w: Lk2Work, max_depth, b1, b2, eps, moves) -> float:
    """Improve ``tour`` (``sw.pos`` its inverse) in place by chains from every node on the
    work queue (``sw.queue, sw.inq, sw.qs``, :class:`covtsp.solvers._local_search.SearchWork`)
    until it empties; ``moves``: 2 the 2-opt steps only, 3 the 3-opt steps too. Returns the
    total gain."""
    pos, queue, inq, qs = sw.pos, sw.queue, sw.inq, sw.qs
    n = tour.shape[0]
    total = 0.0
    while qs[1] > 0:
        t1 = pop_node(queue, inq, qs)
        for side in range(2):
            t2 = tour[(pos[t1] + (1 if side == 0 else -1)) % n]
            gain = _chain(costs, cand, tour, pos, w, t1, t2, max_depth, b1, b2, eps, moves)
            if gain > 0.0:
                total += gain
                push_node(queue, inq, qs, t1)
                for k in range(w.done[0]):
                    push_node(queue, inq, qs, w.t2s[k])
                    push_node(queue, inq, qs, w.t3s[k])
                    push_node(queue, inq, qs, w.t4s[k])
                    if w.t5s[k] >= 0:
                        push_node(queue, inq, qs, w.t5s[k])
                        push_node(queue, inq, qs, w.t6s[k])
                break
    return total


__all__ = ["Lk2Work", "lk2_run"]
