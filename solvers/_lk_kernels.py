"""Compiled kernels of the variable-depth ATSP local search ``lk`` (private).

The move is a chain of reversal-free 3-opt steps in the manner of Kanellakis and
Papadimitriou ("Local search for the asymmetric traveling salesman problem",
*Operations Research* 28, 1980): removing one tour arc ``e -> s`` leaves a Hamiltonian
path ``s .. e``; one *step* adds ``e -> t`` (``t`` on the path), removes ``p -> t``
(``p`` the predecessor of ``t``), removes ``u -> u1`` further on (``u1`` after ``t``)
and adds ``p -> u1``, which gives the path ``s..p  u1..e  t..u`` with the new tail
``u``. No path is ever reversed, so every arc keeps its direction and its cost: the
delta of each step is exact on asymmetric costs. Closing the path with ``u -> s``
gives a tour; a step followed by the closing arc is the "segment exchange" 3-opt move
``a b c -> a c b``, and a chain of ``d`` steps is a sequential ``2d + 1``-opt move in
which each step breaks the closing arc of the one before.

The path is kept closed in the tour array (the virtual arc ``e -> s`` is the array's
arc into ``s``), so applying a step is one block exchange of
:func:`covtsp.solvers._local_search.exchange` and undoing it is another. A block
exchange costs O(n), and every tentative step of a chain paid it (usa13509: about 1.3 s
of lk per nearest-neighbour tour); above :data:`VIRTUAL_ABOVE` nodes the tentative steps
are kept on a list of segments of the path before the chain instead (O(depth) per step,
the same chain found) and only the best prefix of the chain is applied to the array.

Search (the Lin-Kernighan scheme): from a start arc, the first step tries the first
``breadth1 x breadth2`` candidate pairs ``(t, u1)``; from each the chain is deepened
greedily (the step with the largest partial gain) up to ``max_depth`` steps, and the
best closed tour seen along the chain is kept when it improves the cost. Partial gains
and the gain criterion (every partial sum positive) use the assignment problem's
reduced costs ``c[i, j] - u[i] - v[j]``: on a tour every node has one arc in and one
out, so a closed move's change is the same in reduced and in real costs, while the
partial sums become far more selective (LKH prices arcs the same way with its
pi-values). Whether a move improves is decided on the real costs. Arcs added by a
chain are not removed later in it. Candidate lists (``cand[i]``: the out-arcs of ``i``
with the smallest reduced costs) give ``t`` (after ``e``) and ``u1`` (after ``p``).
Don't-look bits are a FIFO work queue of nodes, as in :mod:`_local_search`.

The kernels read a :class:`ChainSpace` (matrix, duals, candidates; never written) and
work in a :class:`ChainWork`; :func:`lk_kicks` keeps its state in :class:`Kicks`
(NamedTuples of arrays; :class:`covtsp.solvers.lk.LKWork` owns them for the driver).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from covtsp.solvers._local_search import exchange, fill_pos, pop_node, push_node, rand_int

#: above this many nodes a chain's tentative steps are kept as a list of path segments
#: (O(depth) per step) instead of block exchanges of the tour array (O(n) per step); the
#: chain found is the same, only its best prefix is applied to the array
VIRTUAL_ABOVE = 2000


@njit(cache=True)
def _rel(pos: np.ndarray, s: int, x: int, n: int) -> int:
    """Position of ``x`` on the path that starts at ``s`` (0 .. n-1)."""
    return (pos[x] - pos[s]) % n


@njit(cache=True)
def _is_added(added: np.ndarray, m: int, a: int, b: int) -> bool:
    for k in range(m):
        if added[k, 0] == a and added[k, 1] == b:
            return True
    return False


@njit(cache=True)
def _undo(tour, pos, buf, stk, frm, to):
    """Undo the steps ``frm-1 .. to`` (most recent first)."""
    for d in range(frm - 1, to - 1, -1):
        # step d turned A B C into A C B with p = end of A, e = end of C, u = end of B
        exchange(tour, pos, buf, stk[d, 0], stk[d, 2], stk[d, 1])


class ChainSpace(NamedTuple):
    """What the search reads and never writes (one per instance)."""

    #: the n x n cost matrix (float64, C-contiguous)
    costs: np.ndarray
    #: the assignment problem's row and column duals (reduced cost ``c[i, j] - du[i] - dv[j]``)
    du: np.ndarray
    dv: np.ndarray
    #: ``cand[i]``: the out-arcs of ``i`` with the smallest reduced costs
    cand: np.ndarray
    #: smallest gain that counts as an improvement
    eps: float
    #: longest chain, in steps
    max_depth: int


class ChainWork(NamedTuple):
    """Work arrays of the search on tours of n nodes, reused across calls."""

    #: node -> position in the tour
    pos: np.ndarray
    #: the work queue of nodes (n slots), membership flags, ``[head, count]``
    queue: np.ndarray
    inq: np.ndarray
    qs: np.ndarray
    #: scratch of the block exchange (n)
    buf: np.ndarray
    #: ``stk[d] = (p, u, e, t, u1)``: step d of the chain (max_depth x 5)
    stk: np.ndarray
    #: the arcs the chain added, two per step (2 max_depth x 2)
    added: np.ndarray
    #: above VIRTUAL_ABOVE nodes: the chain's path as segments ``(first, last)`` of
    #: positions on the path before it, and a second buffer (2 max_depth + 4 x 2 each)
    segs: np.ndarray
    segs2: np.ndarray

    @classmethod
    def empty(cls, n: int, max_depth: int) -> ChainWork:
        """Zeroed work arrays for tours of ``n`` nodes and chains of ``max_depth`` steps."""
        return cls(
            np.zeros(n, dtype=np.int64),
            np.zeros(n, dtype=np.int64),
            np.zeros(n, dtype=np.bool_),
            np.zeros(2, dtype=np.int64),
            np.zeros(n, dtype=np.int64),
            np.zeros((max_depth, 5), dtype=np.int64),
            np.zeros((2 * max_depth, 2), dtype=np.int64),
            np.zeros((2 * max_depth + 4, 2), dtype=np.int64),
            np.zeros((2 * max_depth + 4, 2), dtype=np.int64),
        )


class Kicks(NamedTuple):
    """State of the iterated search (:func:`lk_kicks`)."""

    #: the xorshift generator state (one uint64)
    state: np.ndarray
    #: longest segment moved by a kick
    segment: int
    #: kicks + improving chains after which the run stops
    max_steps: int
    #: scratch copy of the tour (n)
    best: np.ndarray
    #: the six ends of the kicked arcs
    kicked: np.ndarray
    #: ``[kicks, improving chains]`` so far
    counts: np.ndarray


@njit(cache=True)
def _record_step(stk, added, d, p, u, e, t, u1):
    """Step d removed ``p -> t`` and ``u -> u1`` and added ``e -> t`` and ``p -> u1``."""
    stk[d, 0] = p
    stk[d, 1] = u
    stk[d, 2] = e
    stk[d, 3] = t
    stk[d, 4] = u1
    added[2 * d, 0] = e
    added[2 * d, 1] = t
    added[2 * d + 1, 0] = p
    added[2 * d + 1, 1] = u1


@njit(cache=True)
def _best_step(sp: ChainSpace, tour, pos, s, e, G, added, depth):
    """The next step from the path end ``e`` with the largest partial gain (reduced costs)
    over all candidate pairs ``(t, u1)``; returns ``(gain, t, u1)``, ``t = -1`` if none."""
    costs = sp.costs
    du = sp.du
    dv = sp.dv
    cand = sp.cand
    eps = sp.eps
    n = tour.shape[0]
    k = cand.shape[1]
    bG = -np.inf
    bt = -1
    bu1 = -1
    for a in range(k):
        tt = cand[e, a]
        if tt == s:
            continue
        h1 = G - (costs[e, tt] - du[e] - dv[tt])
        if h1 <= eps:
            continue
        pp = tour[(pos[tt] - 1) % n]
        if _is_added(added, 2 * depth, pp, tt):
            continue
        h1 += costs[pp, tt] - du[pp] - dv[tt]
        rtt = _rel(pos, s, tt, n)
        for b in range(k):
            uu1 = cand[pp, b]
            if uu1 == s or _rel(pos, s, uu1, n) <= rtt:
                continue
            h2 = h1 - (costs[pp, uu1] - du[pp] - dv[uu1])
            if h2 <= eps:
                continue
            uu = tour[(pos[uu1] - 1) % n]
            if _is_added(added, 2 * depth, uu, uu1):
                continue
            h = h2 + (costs[uu, uu1] - du[uu] - dv[uu1])
            if h > bG:
                bG = h
                bt = tt
                bu1 = uu1
    return bG, bt, bu1


@njit(cache=True)
def _deepen(sp: ChainSpace, tour, w: ChainWork, s, u, G, R):
    """Deepen the chain greedily from its first step (path end ``u``, partial gain ``G``
    in reduced costs, ``R`` in real costs) up to ``sp.max_depth`` steps.

    Returns ``(best gain, its depth, depth reached)``: the best real gain of a closed tour
    along the chain (``sp.eps`` and depth 0 if none beat it)."""
    costs = sp.costs
    pos = w.pos
    buf = w.buf
    stk = w.stk
    added = w.added
    n = tour.shape[0]
    depth = int(1)  # typed, not a literal: numba compiles a callee once per literal
    best_gain = sp.eps
    best_depth = 0
    closed = R - costs[u, s]
    if closed > best_gain:
        best_gain = closed
        best_depth = 1
    e = u
    while depth < sp.max_depth:
        bG, bt, bu1 = _best_step(sp, tour, pos, s, e, G, added, depth)
        if bt < 0:
            break
        p = tour[(pos[bt] - 1) % n]
        u = tour[(pos[bu1] - 1) % n]
        R += -costs[e, bt] + costs[p, bt] - costs[p, bu1] + costs[u, bu1]
        G = bG
        exchange(tour, pos, buf, p, u, e)
        _record_step(stk, added, depth, p, u, e, bt, bu1)
        depth += 1
        closed = R - costs[u, s]
        if closed > best_gain:
            best_gain = closed
            best_depth = depth
        e = u
    return best_gain, best_depth, depth


@njit(cache=True)
def _chain(sp: ChainSpace, tour, w: ChainWork, s, breadth1, breadth2, info):
    """The best improving chain from the tour arc into ``s``; applies it.

    Returns the real cost decrease (> eps) of the applied move, or 0.0 when none was found
    (the tour is then as it was). ``w.stk[d] = (p, u, e, t, u1)`` records step d and
    ``info[0]`` the number of steps applied.
    """
    costs = sp.costs
    du = sp.du
    dv = sp.dv
    cand = sp.cand
    eps = sp.eps
    pos = w.pos
    buf = w.buf
    stk = w.stk
    n = tour.shape[0]
    k = cand.shape[1]
    e0 = tour[(pos[s] - 1) % n]
    G0 = costs[e0, s] - du[e0] - dv[s]
    R0 = costs[e0, s]
    if G0 <= eps:
        return 0.0
    b1 = min(breadth1, k)
    b2 = min(breadth2, k)
    for i1 in range(b1):
        t = cand[e0, i1]
        if t == s:
            continue
        g1 = G0 - (costs[e0, t] - du[e0] - dv[t])
        if g1 <= eps:
            continue
        for i2 in range(b2):
            # ---- first step, (t, u1) from the breadth-limited candidates
            p = tour[(pos[t] - 1) % n]
            u1 = cand[p, i2]
            rt = _rel(pos, s, t, n)
            if u1 == s or _rel(pos, s, u1, n) <= rt:
                continue
            g2 = g1 + (costs[p, t] - du[p] - dv[t]) - (costs[p, u1] - du[p] - dv[u1])
            if g2 <= eps:
                continue
            u = tour[(pos[u1] - 1) % n]
            G = g2 + (costs[u, u1] - du[u] - dv[u1])
            R = R0 - costs[e0, t] + costs[p, t] - costs[p, u1] + costs[u, u1]
            exchange(tour, pos, buf, p, u, e0)
            _record_step(stk, w.added, int(0), p, u, e0, t, u1)
            # ---- deeper steps: the best partial gain over all candidate pairs
            best_gain, best_depth, depth = _deepen(sp, tour, w, s, u, G, R)
            _undo(tour, pos, buf, stk, depth, best_depth)
            if best_depth > 0:
                info[0] = best_depth
                return best_gain
    return 0.0


@njit(cache=True)
def _v_locate(segs, m, r):
    """Where the node at position ``r`` of the path before the chain is now: ``(position
    on the chain's path, its segment)``."""
    off = 0
    for j in range(m):
        lo = segs[j, 0]
        hi = segs[j, 1]
        if lo <= r <= hi:
            return off + r - lo, j
        off += hi - lo + 1
    return -1, -1


@njit(cache=True)
def _v_pred(tour, ps, n, segs, r, j):
    """The node before the one at old position ``r`` (in segment ``j``) on the chain's path;
    -1 for the path's first node."""
    if r > segs[j, 0]:
        return tour[(ps + r - 1) % n]
    if j == 0:
        return -1
    return tour[(ps + segs[j - 1, 1]) % n]


@njit(cache=True)
def _v_take(segs, m, a, b, out, mo):
    """Append the chain path's positions ``a .. b`` to the segment list ``out[:mo]``
    (joining a piece that continues the last one); returns the new length."""
    off = 0
    for j in range(m):
        lo = segs[j, 0]
        length = segs[j, 1] - lo + 1
        s0 = max(a, off)
        s1 = min(b, off + length - 1)
        if s0 <= s1:
            first = lo + s0 - off
            last = lo + s1 - off
            if mo > 0 and out[mo - 1, 1] + 1 == first:
                out[mo - 1, 1] = last
            else:
                out[mo, 0] = first
                out[mo, 1] = last
                mo += 1
        off += length
    return mo


@njit(cache=True)
def _v_step(w: ChainWork, m, it, iu1, n):
    """The step at path positions ``it`` (t) and ``iu1`` (u1): ``s..p t..u u1..e`` becomes
    ``s..p u1..e t..u``; returns the new segment count."""
    segs = w.segs
    out = w.segs2
    zero = int(0)
    mo = _v_take(segs, m, zero, it - 1, out, zero)
    mo = _v_take(segs, m, iu1, n - 1, out, mo)
    mo = _v_take(segs, m, it, iu1 - 1, out, mo)
    for j in range(mo):
        segs[j, 0] = out[j, 0]
        segs[j, 1] = out[j, 1]
    return mo


@njit(cache=True)
def _best_step_virtual(sp: ChainSpace, tour, w: ChainWork, m, s, ps, e, G, depth):
    """:func:`_best_step` on the chain's segment list (the array holds the path before the
    chain); returns ``(gain, t, u1, p, u, position of t, position of u1)``."""
    costs = sp.costs
    du = sp.du
    dv = sp.dv
    cand = sp.cand
    eps = sp.eps
    pos = w.pos
    segs = w.segs
    added = w.added
    n = tour.shape[0]
    k = cand.shape[1]
    bG = -np.inf
    best = (-1, -1, -1, -1, -1, -1)
    for a in range(k):
        tt = cand[e, a]
        if tt == s:
            continue
        h1 = G - (costs[e, tt] - du[e] - dv[tt])
        if h1 <= eps:
            continue
        rt = (pos[tt] - ps) % n
        itt, jt = _v_locate(segs, m, rt)
        pp = _v_pred(tour, ps, n, segs, rt, jt)
        if _is_added(added, 2 * depth, pp, tt):
            continue
        h1 += costs[pp, tt] - du[pp] - dv[tt]
        for b in range(k):
            uu1 = cand[pp, b]
            if uu1 == s:
                continue
            h2 = h1 - (costs[pp, uu1] - du[pp] - dv[uu1])
            if h2 <= eps:
                continue
            ru = (pos[uu1] - ps) % n
            iu1, ju = _v_locate(segs, m, ru)
            if iu1 <= itt:
                continue
            uu = _v_pred(tour, ps, n, segs, ru, ju)
            if _is_added(added, 2 * depth, uu, uu1):
                continue
            h = h2 + (costs[uu, uu1] - du[uu] - dv[uu1])
            if h > bG:
                bG = h
                best = (tt, uu1, pp, uu, itt, iu1)
    return bG, best


@njit(cache=True)
def _deepen_virtual(sp: ChainSpace, tour, w: ChainWork, m, s, ps, u, G, R):
    """:func:`_deepen` on the chain's segment list (``m`` segments, the first step in
    them); returns ``(best gain, its depth)``."""
    costs = sp.costs
    n = tour.shape[0]
    depth = int(1)  # typed, not a literal: numba compiles a callee once per literal
    best_gain = sp.eps
    best_depth = 0
    closed = R - costs[u, s]
    if closed > best_gain:
        best_gain = closed
        best_depth = 1
    e = u
    while depth < sp.max_depth:
        bG, best = _best_step_virtual(sp, tour, w, m, s, ps, e, G, depth)
        bt, bu1, p, u, it, iu1 = best
        if bt < 0:
            break
        R += -costs[e, bt] + costs[p, bt] - costs[p, bu1] + costs[u, bu1]
        G = bG
        m = _v_step(w, m, it, iu1, n)
        _record_step(w.stk, w.added, depth, p, u, e, bt, bu1)
        depth += 1
        closed = R - costs[u, s]
        if closed > best_gain:
            best_gain = closed
            best_depth = depth
        e = u
    return best_gain, best_depth


@njit(cache=True)
def _chain_virtual(sp: ChainSpace, tour, w: ChainWork, s, breadth1, breadth2, info):
    """:func:`_chain` with the tentative steps on a segment list: the same chain is
    found, and only its best prefix is applied to the tour array."""
    costs = sp.costs
    du = sp.du
    dv = sp.dv
    cand = sp.cand
    eps = sp.eps
    pos = w.pos
    stk = w.stk
    n = tour.shape[0]
    k = cand.shape[1]
    ps = pos[s]
    e0 = tour[(ps - 1) % n]
    G0 = costs[e0, s] - du[e0] - dv[s]
    R0 = costs[e0, s]
    if G0 <= eps:
        return 0.0
    for i1 in range(min(breadth1, k)):
        t = cand[e0, i1]
        if t == s:
            continue
        g1 = G0 - (costs[e0, t] - du[e0] - dv[t])
        if g1 <= eps:
            continue
        p = tour[(pos[t] - 1) % n]
        rt = (pos[t] - ps) % n
        for i2 in range(min(breadth2, k)):
            u1 = cand[p, i2]
            ru1 = (pos[u1] - ps) % n
            if u1 == s or ru1 <= rt:
                continue
            g2 = g1 + (costs[p, t] - du[p] - dv[t]) - (costs[p, u1] - du[p] - dv[u1])
            if g2 <= eps:
                continue
            u = tour[(pos[u1] - 1) % n]
            G = g2 + (costs[u, u1] - du[u] - dv[u1])
            R = R0 - costs[e0, t] + costs[p, t] - costs[p, u1] + costs[u, u1]
            w.segs[0, 0] = 0
            w.segs[0, 1] = n - 1
            m = _v_step(w, int(1), rt, ru1, n)
            _record_step(stk, w.added, int(0), p, u, e0, t, u1)
            best_gain, best_depth = _deepen_virtual(sp, tour, w, m, s, ps, u, G, R)
            if best_depth > 0:
                for d in range(best_depth):
                    exchange(tour, pos, w.buf, stk[d, 0], stk[d, 1], stk[d, 2])
                info[0] = best_depth
                return best_gain
    return 0.0


@njit(cache=True)
def best_chain(sp: ChainSpace, tour, w: ChainWork, s, breadth1, breadth2, info, virtual):
    """The best improving chain from the tour arc into ``s``, applied (see :func:`_chain`);
    ``virtual``: its tentative steps on a segment list (:func:`_chain_virtual`, the same
    chain in O(depth) instead of O(n) per step). Returns the real cost decrease, or 0.0."""
    if virtual:
        return _chain_virtual(sp, tour, w, s, breadth1, breadth2, info)
    return _chain(sp, tour, w, s, breadth1, breadth2, info)


@njit(cache=True)
def lk_run(sp: ChainSpace, tour, w: ChainWork, breadth1, breadth2, max_moves, gain_out, info):
    """Improve ``tour`` in place until the work queue ``w.queue`` empties or ``max_moves``
    moves; ``w.pos`` is the inverse of ``tour`` on entry and is kept current.

    The first step of a chain tries the first ``breadth1`` x ``breadth2`` candidate pairs.
    Every move strictly lowers the cost by more than ``sp.eps``; ``gain_out[0]`` is
    increased by the real cost decrease of each (so start cost - gain is the cost).
    Returns the moves applied.
    """
    n = tour.shape[0]
    pos = w.pos
    stk = w.stk
    queue = w.queue
    inq = w.inq
    qs = w.qs
    done = 0
    if n < 5:
        qs[0] = 0
        qs[1] = 0
        inq[:] = False
        return 0
    while qs[1] > 0 and done < max_moves:
        a = pop_node(queue, inq, qs)
        for side in range(2):
            s = tour[(pos[a] + 1) % n] if side == 0 else a
            g = best_chain(sp, tour, w, s, breadth1, breadth2, info, n > VIRTUAL_ABOVE)
            if g > 0.0:
                gain_out[0] += g
                done += 1
                # every end of a changed arc is looked at again (a among them)
                push_node(queue, inq, qs, s)
                for q in range(info[0]):
                    for r in range(5):
                        push_node(queue, inq, qs, stk[q, r])
                break
    return done


@njit(cache=True)
def _kick(sp: ChainSpace, tour, w: ChainWork, kicks: Kicks, cost):
    """A random short double bridge (segment exchange) on ``tour``; queues the ends of the
    changed arcs and returns the kicked tour's cost."""
    n = tour.shape[0]
    costs = sp.costs
    state = kicks.state
    m = min(kicks.segment, (n - 2) // 3)
    i = rand_int(state, n)
    l1 = 1 + rand_int(state, m)
    l2 = 1 + rand_int(state, m)
    a = tour[i]
    a1 = tour[(i + 1) % n]
    b = tour[(i + l1) % n]
    b1 = tour[(i + l1 + 1) % n]
    c = tour[(i + l1 + l2) % n]
    c1 = tour[(i + l1 + l2 + 1) % n]
    new = cost + costs[a, b1] + costs[c, a1] + costs[b, c1] - costs[a, a1] - costs[b, b1] - costs[c, c1]
    exchange(tour, w.pos, w.buf, a, b, c)
    kicked = kicks.kicked
    kicked[0] = a
    kicked[1] = a1
    kicked[2] = b
    kicked[3] = b1
    kicked[4] = c
    kicked[5] = c1
    w.qs[0] = 0
    w.qs[1] = 0
    w.inq[:] = False
    for r in range(6):
        push_node(w.queue, w.inq, w.qs, kicked[r])
    return new


@njit(cache=True)
def lk_kicks(sp: ChainSpace, tour, w: ChainWork, b1, b2, gain_out, info, kicks: Kicks, max_kicks, cost):
    """Iterated search: up to ``max_kicks`` kicks, each repaired by the search around it.

    ``tour`` (with ``w.pos``) is a local optimum of cost ``cost`` on entry. A repaired
    tour replaces the current one when it is not dearer; otherwise the current one is
    restored. Kicks and improving chains both count as steps (``kicks.counts[0]`` kicks,
    ``kicks.counts[1]`` chains); the run stops once ``kicks.max_steps`` steps have been
    made. Returns the cost of ``tour`` on exit.
    """
    n = tour.shape[0]
    if n < 8:
        return cost
    best = kicks.best
    counts = kicks.counts
    for q in range(n):
        best[q] = tour[q]
    for _ in range(max_kicks):
        if counts[0] + counts[1] >= kicks.max_steps:
            break
        new = _kick(sp, tour, w, kicks, cost)
        counts[0] += 1
        gain_out[0] = 0.0
        left = kicks.max_steps - counts[0] - counts[1]
        if left > 0:
            # NB: the first breadth is the kicked node b1 (``kicked[3]``), not ``b1``: before
            # the workspaces the kick's local ``b1`` shadowed the parameter, and the tours
            # are kept as they were (a fix changes them: re-record the reference tours)
            counts[1] += lk_run(sp, tour, w, kicks.kicked[3], b2, left, gain_out, info)
        new -= gain_out[0]
        if new <= cost + sp.eps * 1e-3:
            if new < cost:
                cost = new
            for q in range(n):
                best[q] = tour[q]
        else:
            for q in range(n):
                tour[q] = best[q]
            fill_pos(tour, w.pos)
    w.qs[0] = 0
    w.qs[1] = 0
    w.inq[:] = False
    return cost


__all__ = ["VIRTUAL_ABOVE", "ChainSpace", "ChainWork", "Kicks", "best_chain", "lk_kicks", "lk_run"]
