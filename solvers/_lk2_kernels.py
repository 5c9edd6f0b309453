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

Search: the gain criterion (every partial gain ``G_i`` positive), the first step tries up
to ``breadth1`` candidates ``t3``, the second ``breadth2``, deeper ones only the best
(the candidate with the largest ``c(t3, t4) - c(t2, t3)``), up to ``max_depth`` steps;
the best closed tour seen along the chain is kept when it gains more than ``eps``, else
every step is undone (each 2-opt move is its own inverse). An edge added by the chain is
never removed later in it. Don't-look bits are the FIFO work queue of
:mod:`covtsp.solvers._local_search`: the ends of every changed edge go back on it.

The chain's state lives in a :class:`Lk2Work` (NamedTuple of arrays, allocated once per
run).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from covtsp.solvers._local_search import pop_node, push_node, reverse_positions


class Lk2Work(NamedTuple):
    """Work arrays of the chain search, for chains of up to ``max_depth`` steps."""

    #: per depth: the candidate t3 of each alternative, how many, the next one to try
    alt: np.ndarray
    altn: np.ndarray
    alti: np.ndarray
    #: per depth: the t2 the step starts from, its t3 and t4, and the gain G before it
    t2s: np.ndarray
    t3s: np.ndarray
    t4s: np.ndarray
    g: np.ndarray
    #: per step: the tour positions it reversed (i .. j), for undoing it
    rev: np.ndarray
    #: the number of steps of the chain last applied
    done: np.ndarray

    @classmethod
    def empty(cls, max_depth: int, k: int) -> Lk2Work:
        """Zeroed arrays for chains of ``max_depth`` steps over ``k`` candidates per node."""
        d = max(1, max_depth) + 1
        ints = np.zeros((6, d), dtype=np.int64)
        return cls(
            np.zeros((d, max(1, k)), dtype=np.int64),
            ints[0],
            ints[1],
            ints[2],
            ints[3],
            ints[4],
            np.zeros(d),
            np.zeros((d, 2), dtype=np.int64),
            ints[5, :1],
        )


@njit(cache=True)
def _two_opt_move(tour, pos, t1, t2, t3, t4, rev, depth) -> None:
    """Replace the edges (t1, t2), (t4, t3) by (t2, t3), (t4, t1), where t2 follows t1 and
    t3 follows t4 in one direction of the tour: reverse the path t2 .. t4 or, when that is
    the longer one, the path t3 .. t1 (the same tour on symmetric costs). The reversed
    positions go into ``rev[depth]``."""
    n = tour.shape[0]
    if tour[(pos[t1] + 1) % n] == t2:  # forwards: t1 t2 .. t4 t3
        i, j = pos[t2], pos[t4]
    else:  # backwards: t3 t4 .. t2 t1
        i, j = pos[t4], pos[t2]
    if 2 * ((j - i) % n + 1) > n:
        i, j = (j + 1) % n, (i - 1) % n
    reverse_positions(tour, pos, i, j)
    rev[depth, 0] = i
    rev[depth, 1] = j


@njit(cache=True)
def _was_added(w: Lk2Work, depth: int, a: int, b: int) -> bool:
    """The edge (a, b) is one the chain added in its first ``depth`` steps."""
    for k in range(depth):
        x = w.t2s[k]
        y = w.t3s[k]
        if (x == a and y == b) or (x == b and y == a):
            return True
    return False


@njit(cache=True)
def _alternatives(costs, cand, tour, pos, w: Lk2Work, t1, depth, breadth, eps) -> None:
    """The steps from ``t2s[depth]`` with a positive partial gain, best lookahead first
    (``c(t3, t4) - c(t2, t3)``), at most ``breadth`` of them, into ``alt[depth]``."""
    n = tour.shape[0]
    t2 = w.t2s[depth]
    g = w.g[depth]
    fwd = tour[(pos[t1] + 1) % n] == t2
    step = 1 if fwd else -1
    after = tour[(pos[t2] + step) % n]
    m = 0
    score = np.empty(cand.shape[1])
    for q in range(cand.shape[1]):
        t3 = cand[t2, q]
        if t3 == t1 or t3 == after:
            continue
        g1 = g - costs[t2, t3]
        if g1 <= eps:
            continue
        t4 = tour[(pos[t3] - step) % n]
        if _was_added(w, depth, t3, t4):
            continue
        s = costs[t3, t4] - costs[t2, t3]
        # insertion into the list sorted by decreasing lookahead
        r = m
        while r > 0 and score[r - 1] < s:
            if r < breadth:
                score[r] = score[r - 1]
                w.alt[depth, r] = w.alt[depth, r - 1]
            r -= 1
        if r < breadth:
            score[r] = s
            w.alt[depth, r] = t3
            if m < breadth:
                m += 1
    w.altn[depth] = m
    w.alti[depth] = 0


@njit(cache=True)
def _chain(costs, cand, tour, pos, w: Lk2Work, t1, t2, max_depth, b1, b2, eps) -> float:
    """The best chain of steps from the tour edge (t1, t2) (see the module docstring):
    applied when it gains more than ``eps``, and its gain returned; else the tour is left
    as it was and 0 returned. ``w.t2s / t3s / t4s[:w.done[0]]`` then hold the applied steps."""
    n = tour.shape[0]
    b1 = min(b1, cand.shape[1])
    b2 = min(b2, cand.shape[1])
    depth = 0
    w.t2s[0] = t2
    w.g[0] = costs[t1, t2]
    _alternatives(costs, cand, tour, pos, w, t1, 0, b1, eps)
    best = eps
    best_depth = 0
    while True:
        if w.alti[depth] < w.altn[depth]:
            t2 = w.t2s[depth]
            t3 = w.alt[depth, w.alti[depth]]
            w.alti[depth] += 1
            step = 1 if tour[(pos[t1] + 1) % n] == t2 else -1
            t4 = tour[(pos[t3] - step) % n]
            _two_opt_move(tour, pos, t1, t2, t3, t4, w.rev, depth)
            w.t3s[depth] = t3
            w.t4s[depth] = t4
            g = w.g[depth] - costs[t2, t3] + costs[t3, t4]
            depth += 1
            w.t2s[depth] = t4
            w.g[depth] = g
            if g - costs[t4, t1] > best:
                best = g - costs[t4, t1]
                best_depth = depth
            if depth < max_depth:
                _alternatives(costs, cand, tour, pos, w, t1, depth, b2 if depth == 1 else 1, eps)
            else:
                w.altn[depth] = 0
                w.alti[depth] = 0
            continue
        # no step left at this depth: keep the best chain found on the way here, or back up
        if best_depth > 0 or depth == 0:
            while depth > best_depth:
                depth -= 1
                reverse_positions(tour, pos, w.rev[depth, 0], w.rev[depth, 1])
            w.done[0] = best_depth
            return best if best_depth > 0 else 0.0
        depth -= 1
        reverse_positions(tour, pos, w.rev[depth, 0], w.rev[depth, 1])


@njit(cache=True)
def lk2_run(costs, cand, tour, pos, queue, inq, qs, w: Lk2Work, max_depth, b1, b2, eps) -> float:
    """Improve ``tour`` (``pos`` its inverse) in place by chains from every node on the work
    queue (``queue, inq, qs`` of :mod:`covtsp.solvers._local_search`) until it empties;
    returns the total gain."""
    n = tour.shape[0]
    total = 0.0
    while qs[1] > 0:
        t1 = pop_node(queue, inq, qs)
        for side in range(2):
            t2 = tour[(pos[t1] + (1 if side == 0 else -1)) % n]
            gain = _chain(costs, cand, tour, pos, w, t1, t2, max_depth, b1, b2, eps)
            if gain > 0.0:
                total += gain
                push_node(queue, inq, qs, t1)
                for k in range(w.done[0]):
                    push_node(queue, inq, qs, w.t2s[k])
                    push_node(queue, inq, qs, w.t3s[k])
                    push_node(queue, inq, qs, w.t4s[k])
                break
    return total


__all__ = ["Lk2Work", "lk2_run"]
