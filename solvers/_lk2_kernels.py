"""Compiled kernels of ga's symmetric Lin-Kernighan step (private to solvers/_ga_kernels.py).

The classic Lin-Kernighan move on symmetric costs, built from 2-opt moves (the "LK with
2-opt basis moves" of Johnson and McGeoch, "The traveling salesman problem: a case study
in local optimization", 1997): from a tour edge ``(t1, t2)``, one *step* adds ``(t2, t3)``
for a candidate ``t3`` of ``t2``, removes ``(t3, t4)`` with ``t4`` the neighbour of
``t3`` that keeps a tour, and closes with ``(t4, t1)``: a 2-opt move, applied at once
(the array tour reverses the shorter of the two paths). The next step breaks the closing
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
closed tour seen along the chain is kept when it gains more than ``eps``, else every
step is undone (each 2-opt move is its own inverse). An edge added by the chain is never
removed later in it. Don't-look bits are the FIFO work queue of
:mod:`covtsp.solvers._local_search`: the ends of every changed edge go back on it.

The chain's state lives in a :class:`Lk2Work` (NamedTuple of arrays, allocated once per
run).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from covtsp.solvers._local_search import pop_node, push_node, reverse_positions

#: reversals a step may make (a 3-opt step: up to three 2-opt moves)
_REV_PER_STEP = 3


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
    #: step), and the gain G before it
    t2s: np.ndarray
    t3s: np.ndarray
    t4s: np.ndarray
    t5s: np.ndarray
    t6s: np.ndarray
    g: np.ndarray
    #: per step: the tour positions (i .. j) of each of its reversals, and how many
    rev: np.ndarray
    revn: np.ndarray
    #: the number of steps of the chain last applied
    done: np.ndarray

    @classmethod
    def empty(cls, max_depth: int, k: int) -> Lk2Work:
        """Zeroed arrays for chains of ``max_depth`` steps over ``k`` candidates per node."""
        d = max(1, max_depth) + 1
        k = max(1, k)
        alts = np.zeros((3, d, k), dtype=np.int64)
        ints = np.zeros((9, d), dtype=np.int64)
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
            np.zeros(d),
            np.zeros((d, _REV_PER_STEP, 2), dtype=np.int64),
            ints[7],
            ints[8, :1],
        )


@njit(cache=True)
def _two_opt_move(tour, pos, t1, t2, t3, t4, w: Lk2Work, depth) -> None:
    """Replace the edges (t1, t2), (t4, t3) by (t2, t3), (t4, t1), where t2 follows t1 and
    t3 follows t4 in one direction of the tour: reverse the path t2 .. t4 or, when that is
    the longer one, the path t3 .. t1 (the same tour on symmetric costs). The reversed
    positions are recorded as the next reversal of step ``depth``."""
    n = tour.shape[0]
    if tour[(pos[t1] + 1) % n] == t2:  # forwards: t1 t2 .. t4 t3
        i, j = pos[t2], pos[t4]
    else:  # backwards: t3 t4 .. t2 t1
        i, j = pos[t4], pos[t2]
    if 2 * ((j - i) % n + 1) > n:
        i, j = (j + 1) % n, (i - 1) % n
    reverse_positions(tour, pos, i, j)
    r = w.revn[depth]
    w.rev[depth, r, 0] = i
    w.rev[depth, r, 1] = j
    w.revn[depth] = r + 1


@njit(cache=True)
def _apply_step(tour, pos, w: Lk2Work, depth, t1, t2, t3, t4, t5, t6, kind) -> None:
    """Apply the step (see the module docstring) as 2-opt moves."""
    w.revn[depth] = 0
    if kind == 0:  # t1 t2 .. t4 t3  ->  t1 t4 .. t2 t3
        _two_opt_move(tour, pos, t1, t2, t3, t4, w, depth)
    elif kind == 1:  # t1 t2 .. t5 t6 .. t3 t4  ->  t1 t6 .. t3 t2 .. t5 t4
        _two_opt_move(tour, pos, t1, t2, t6, t5, w, depth)
        _two_opt_move(tour, pos, t1, t5, t4, t3, w, depth)
        _two_opt_move(tour, pos, t1, t3, t2, t6, w, depth)
    else:  # t1 t2 .. t6 t5 .. t3 t4  ->  t1 t6 .. t2 t3 .. t5 t4
        _two_opt_move(tour, pos, t1, t2, t5, t6, w, depth)
        _two_opt_move(tour, pos, t2, t5, t4, t3, w, depth)


@njit(cache=True)
def _undo_step(tour, pos, w: Lk2Work, depth) -> None:
    """Undo the reversals of step ``depth`` (last first)."""
    for r in range(w.revn[depth] - 1, -1, -1):
        reverse_positions(tour, pos, w.rev[depth, r, 0], w.rev[depth, r, 1])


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
    t4 = tour[(pos[t3] + step) % n]
    if t4 == t1 or _was_added(w, depth, t3, t4):
        return m
    g2 = g1 + costs[t3, t4]
    span = ((pos[t3] - pos[t2]) * step) % n  # the path t2 .. t3 in the step's direction
    for q in range(cand.shape[1]):
        t5 = cand[t4, q]
        if t5 == t3:
            continue
        g3 = g2 - costs[t4, t5]
        if g3 <= eps:
            continue
        off = ((pos[t5] - pos[t2]) * step) % n
        if off > span:
            continue  # not on the path t2 .. t3
        for kind in range(1, 3):
            if kind == 1:
                t6 = tour[(pos[t5] + step) % n]
            else:
                if t5 == t2:
                    continue
                t6 = tour[(pos[t5] - step) % n]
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
    ``moves == 3``)."""
    n = tour.shape[0]
    t2 = w.t2s[depth]
    g = w.g[depth]
    fwd = tour[(pos[t1] + 1) % n] == t2
    step = 1 if fwd else -1
    after = tour[(pos[t2] + step) % n]
    m = int(0)
    for q in range(cand.shape[1]):
        t3 = cand[t2, q]
        if t3 == t1 or t3 == after:
            continue
        g1 = g - costs[t2, t3]
        if g1 <= eps:
            continue
        t4 = tour[(pos[t3] - step) % n]
        if not _was_added(w, depth, t3, t4):
            m = _offer(w, depth, breadth, m, costs[t3, t4] - costs[t2, t3], t3, int(-1), int(0))
        if moves == 3:
            m = _three_opt_alternatives(costs, cand, tour, pos, w, t1, depth, breadth, eps, t3, step, m)
    w.altn[depth] = m
    w.alti[depth] = 0


@njit(cache=True)
def _take_alternative(costs, tour, pos, w: Lk2Work, t1, depth) -> int:
    """Apply the next alternative of ``depth``; returns the node the next step starts from
    (``t2s[depth + 1]``, its gain in ``g[depth + 1]``)."""
    n = tour.shape[0]
    t2 = w.t2s[depth]
    a = w.alti[depth]
    w.alti[depth] = a + 1
    t3 = w.alt[depth, a]
    t5 = w.alt5[depth, a]
    kind = w.altk[depth, a]
    step = 1 if tour[(pos[t1] + 1) % n] == t2 else -1
    g = w.g[depth] - costs[t2, t3]
    if kind == 0:
        t4 = tour[(pos[t3] - step) % n]
        t6 = -1
        last = t4
        g += costs[t3, t4]
    else:
        t4 = tour[(pos[t3] + step) % n]
        t6 = tour[(pos[t5] + (step if kind == 1 else -step)) % n]
        last = t6
        g += costs[t3, t4] - costs[t4, t5] + costs[t5, t6]
    _apply_step(tour, pos, w, depth, t1, t2, t3, t4, t5, t6, kind)
    w.t3s[depth] = t3
    w.t4s[depth] = t4
    w.t5s[depth] = t5
    w.t6s[depth] = t6
    w.t2s[depth + 1] = last
    w.g[depth + 1] = g
    return last


@njit(cache=True)
def _chain(costs, cand, tour, pos, w: Lk2Work, t1, t2, max_depth, b1, b2, eps, moves) -> float:
    """The best chain of steps from the tour edge (t1, t2) (see the module docstring):
    applied when it gains more than ``eps``, and its gain returned; else the tour is left
    as it was and 0 returned. ``w.t2s .. t6s[:w.done[0]]`` then hold the applied steps."""
    b1 = min(b1, cand.shape[1])
    b2 = min(b2, cand.shape[1])
    depth = int(0)  # typed, not a literal: numba compiles a callee once per literal
    w.t2s[0] = t2
    w.g[0] = costs[t1, t2]
    _alternatives(costs, cand, tour, pos, w, t1, depth, b1, eps, moves)
    best = eps
    best_depth = 0
    while True:
        if w.alti[depth] < w.altn[depth]:
            last = _take_alternative(costs, tour, pos, w, t1, depth)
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
            while depth > best_depth:
                depth -= 1
                _undo_step(tour, pos, w, depth)
            w.done[0] = best_depth
            return best if best_depth > 0 else 0.0
        depth -= 1
        _undo_step(tour, pos, w, depth)


@njit(cache=True)
def lk2_run(costs, cand, tour, pos, queue, inq, qs, w: Lk2Work, max_depth, b1, b2, eps, moves) -> float:
    """Improve ``tour`` (``pos`` its inverse) in place by chains from every node on the work
    queue (``queue, inq, qs`` of :mod:`covtsp.solvers._local_search`) until it empties;
    ``moves``: 2 the 2-opt steps only, 3 the 3-opt steps too. Returns the total gain."""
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
