"""numba kernels of the asymmetric Held-Karp bound (:func:`covtsp.bounds.atsp_held_karp`).

Kept apart from :mod:`covtsp.bounds` so that importing covtsp does not import numba.

The relaxation is the minimum 1-arborescence rooted at node 0: a spanning arborescence
of arcs leaving the root (every other node has exactly one entering arc), plus the
cheapest arc entering the root. Every tour is one, and every node's in-degree is then
exactly 1, so only the out-degree constraints are priced (penalty ``a[i]`` on every arc
leaving ``i``); fixed prices ``b[j]`` on entering arcs only shift the value by
``sum(b)``. The Lagrangian dual is the DFJ LP value (the ATSP's Held-Karp bound).

The arborescence is Edmonds' algorithm (Chu-Liu / Edmonds; the path-growing form of
Tarjan, "Finding optimum branchings", *Networks* 7, 1977, for dense graphs): follow
the cheapest entering arc backwards from a node until the path reaches the root's
component or closes a cycle; a cycle is contracted into one supernode whose entering
arcs are priced ``c - (the cycle arc it replaces)``. On a dense matrix every
selection scans one row (O(n)) and every contraction merges rows and columns in
O(k n) for a cycle of k supernodes, O(n^2) in all; the arborescence is then recovered
by expanding the contractions (each supernode's entering arc enters one member; the
other members keep their cycle arcs).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from covtsp._held_karp_kernels import advance, move


@njit(cache=True)
def _fill(ct: np.ndarray, a: np.ndarray, b: np.ndarray, mt: np.ndarray) -> None:
    """``mt[y, x] = c[x, y] + a[x] + b[y]``: row y holds y's entering arcs, by tail x."""
    n = ct.shape[0]
    for y in range(n):
        by = b[y]
        for x in range(n):
            mt[y, x] = ct[y, x] + a[x] + by


@njit(cache=True)
def _contract(
    mt: np.ndarray,
    od: np.ndarray,
    merged: np.ndarray,
    top: np.ndarray,
    lists: np.ndarray,
    slots: np.ndarray,
    weights: np.ndarray,
    k: int,
) -> None:
    """Merge the cycle of supernodes in rows ``slots[:k]`` (their selected arcs' weights
    in ``weights``) into the row of the largest of them, moved to ``slots[0]``: the
    supernode's entering arc from tail x costs ``min_i (mt[s_i, x] - w_i)`` and enters
    the head ``od`` records. Columns stay the original tails (``top[x]`` is the row of
    x's supernode), so only rows are merged. ``lists`` (head, tail, size per row, next
    per node) holds each supernode's original nodes; relabelling the smaller ones keeps
    the relabelling O(n log n) in all."""
    n = mt.shape[0]
    head, tail, size, nxt = lists[0], lists[1], lists[2], lists[3]
    big = 0
    for t in range(1, k):
        if size[slots[t]] > size[slots[big]]:
            big = t
    slots[0], slots[big] = slots[big], slots[0]
    weights[0], weights[big] = weights[big], weights[0]
    s1 = slots[0]
    for x in range(n):
        best = np.inf
        bt = 0
        for t in range(k):
            v = mt[slots[t], x] - weights[t]
            if v < best:
                best = v
                bt = t
        st = slots[bt]
        od[s1, x] = od[st, x] if merged[st] else st
        mt[s1, x] = best
    merged[s1] = True
    for t in range(1, k):
        st = slots[t]
        v = head[st]
        while v >= 0:
            top[v] = s1
            v = nxt[v]
        nxt[tail[s1]] = head[st]
        tail[s1] = tail[st]
        size[s1] += size[st]


@njit(cache=True)
def _node_lists(n: int) -> np.ndarray:
    """Per row: head, tail and size of its supernode's list of original nodes; per node:
    the next one (every node starts alone in its own row)."""
    lists = np.empty((4, n), dtype=np.int64)
    lists[0] = np.arange(n)
    lists[1] = np.arange(n)
    lists[2] = 1
    lists[3] = -1
    return lists


@njit(cache=True)
def arborescence(
    ct: np.ndarray, a: np.ndarray, b: np.ndarray, mt: np.ndarray, od: np.ndarray, pred: np.ndarray
) -> float:
    """Minimum 1-arborescence rooted at 0 under penalised costs ``c[x, y] + a[x] + b[y]``.

    ``ct`` is the transposed cost matrix (``ct[y, x] = c[x, y]``); ``mt`` (float64) and
    ``od`` (int32) are ``n x n`` work matrices. On return ``pred[y]`` is the tail of
    y's entering arc (``pred[0]``: the root's cheapest entering arc). Returns the
    1-arborescence's penalised length (the sum of its arcs' penalised costs).
    """
    n = ct.shape[0]
    _fill(ct, a, b, mt)
    merged = np.zeros(n, dtype=np.bool_)
    top = np.arange(n)  # row (slot) of the supernode holding each original node
    lists = _node_lists(n)
    m = 2 * n
    slot_of = np.arange(m)
    id_of = np.arange(n)
    parent = np.full(m, -1, dtype=np.int64)
    first = np.full(m, -1, dtype=np.int64)  # first child in the contraction forest
    sib = np.full(m, -1, dtype=np.int64)  # next sibling
    sel_s = np.full(m, -1, dtype=np.int64)
    sel_t = np.full(m, -1, dtype=np.int64)
    sel_w = np.zeros(m)
    state = np.zeros(m, dtype=np.int8)  # 0 new, 1 on the path, 2 joined to the root
    path = np.empty(m, dtype=np.int64)
    slots = np.empty(n, dtype=np.int64)
    weights = np.empty(n)
    state[0] = 2
    ids = n
    for v0 in range(1, n):
        if state[v0] != 0:
            continue
        depth = int(0)  # typed, not a literal: numba compiles a callee once per literal
        path[0] = v0
        state[v0] = 1
        cur = v0
        while True:
            s = slot_of[cur]
            row = mt[s]
            best = np.inf
            bx = -1
            for x in range(n):
                if row[x] < best and top[x] != s:
                    best = row[x]
                    bx = x
            sel_s[cur] = bx
            sel_t[cur] = od[s, bx] if merged[s] else s
            sel_w[cur] = best
            u = id_of[top[bx]]
            step = _extend_path(state, path, depth, u)
            if step == _PATH_DONE:
                break
            if step == _PATH_LONGER:
                depth += 1
                cur = u
                continue
            # u is on the path: path[j..depth] is a cycle; contract it into a new supernode
            z = ids
            ids += 1
            j = _take_cycle(path, depth, u, z, slot_of, sel_w, parent, sib, first, slots, weights)
            k = depth - j + 1
            _contract(mt, od, merged, top, lists, slots, weights, k)
            slot_of[z] = slots[0]
            id_of[slots[0]] = z
            depth = j
            path[depth] = z
            state[z] = 1
            cur = z
    return _expand(ct, a, b, ids, parent, first, sib, sel_s, sel_t, pred)


#: what :func:`_extend_path` did with the node a path's last node chose
_PATH_DONE = 0
_PATH_LONGER = 1
_PATH_CYCLE = 2


@njit(cache=True)
def _extend_path(state, path, depth, u):
    """The walk of both Edmonds drivers: the last node ``path[depth]`` chose its cheapest
    entering arc, from (the supernode) ``u``. ``state``: 0 unseen, 1 on the path, 2 done.

    If ``u`` is done, every node of the path is done too (:data:`_PATH_DONE`); if unseen, it
    extends the path at ``depth + 1`` (:data:`_PATH_LONGER`); else it is on the path and
    closes a cycle (:data:`_PATH_CYCLE`), which the caller contracts."""
    if state[u] == 2:
        for p in range(depth + 1):
            state[path[p]] = 2
        return _PATH_DONE
    if state[u] == 0:
        path[depth + 1] = u
        state[u] = 1
        return _PATH_LONGER
    return _PATH_CYCLE


@njit(cache=True)
def _take_cycle(
    path: np.ndarray,
    depth: int,
    u: int,
    z: int,
    slot_of: np.ndarray,
    sel_w: np.ndarray,
    parent: np.ndarray,
    sib: np.ndarray,
    first: np.ndarray,
    slots: np.ndarray,
    weights: np.ndarray,
) -> int:
    """The cycle ``path[j..depth]`` that closes at ``u`` becomes the children of supernode ``z``
    (the dense and the sparse Edmonds share it): its members' slots and selected weights go
    to ``slots`` / ``weights``; returns ``j``."""
    j = depth
    while path[j] != u:
        j -= 1
    for t in range(depth - j + 1):
        member = path[j + t]
        slots[t] = slot_of[member]
        weights[t] = sel_w[member]
        parent[member] = z
        sib[member] = first[z]
        first[z] = member
    return j


@njit(cache=True)
def _expand(
    ct: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    ids: int,
    parent: np.ndarray,
    first: np.ndarray,
    sib: np.ndarray,
    sel_s: np.ndarray,
    sel_t: np.ndarray,
    pred: np.ndarray,
) -> float:
    """Recover the arborescence from the contraction forest; add the root's entering arc."""
    n = ct.shape[0]
    stack = np.empty(ids, dtype=np.int64)
    top = 0
    for v in range(1, ids):
        if parent[v] < 0 and sel_s[v] >= 0:
            stack[top] = v
            top += 1
    while top > 0:
        top -= 1
        node = stack[top]
        t = sel_t[node]
        pred[t] = sel_s[node]
        x = t
        while x != node:
            p = parent[x]
            ch = first[p]
            while ch >= 0:
                if ch != x:
                    stack[top] = ch
                    top += 1
                ch = sib[ch]
            x = p
    best = np.inf
    bx = -1
    for x in range(1, n):
        v = ct[0, x] + a[x]
        if v < best:
            best = v
            bx = x
    pred[0] = bx
    total = 0.0
    for y in range(n):
        total += ct[y, pred[y]] + a[pred[y]] + b[y]
    return total


@njit(cache=True)
def atsp_ascent(
    ct: np.ndarray,
    upper: float,
    max_iter: int,
    period: int,
    a: np.ndarray,
    a_best: np.ndarray,
    b: np.ndarray,
    state: np.ndarray,
    mt: np.ndarray,
    od: np.ndarray,
) -> int:
    """Subgradient ascent on ``w(a) = A(a) - sum(a) - sum(b)`` over the out-degree penalties
    ``a`` (``b`` fixed), resumable in chunks; same step rule and ``state`` layout as the
    symmetric :func:`covtsp._held_karp_kernels.ascent` with ``g = outdeg - 1``."""
    n = ct.shape[0]
    pred = np.empty(n, dtype=np.int64)
    deg = np.zeros(n, dtype=np.int64)
    d = np.zeros(n)
    g_prev = state[4:]
    sb = b.sum()
    for it in range(max_iter):
        if state[3] != 0.0:
            return it
        w = arborescence(ct, a, b, mt, od, pred) - a.sum() - sb
        _out_degrees(pred, deg)
        advance(w, deg, a, a_best, state, g_prev, d, upper, period, int(1))
        if state[3] == 3.0:
            state[3] = 0.0
            arborescence(ct, a, b, mt, od, pred)
            _out_degrees(pred, deg)
            move(deg, a, state, g_prev, d, upper, state[0], int(1))
    return max_iter


@njit(cache=True)
def _out_degrees(pred: np.ndarray, deg: np.ndarray) -> None:
    deg[:] = 0
    for y in range(pred.size):
        deg[pred[y]] += 1


# ---------------------------------------------------------------- the sparse ascent


@njit(cache=True)
def in_candidates(ct: np.ndarray, a: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """For every head y, the ``k`` tails x with the smallest ``c[x, y] + a[x]`` plus the
    root (so that a 1-arborescence always exists): CSR ``(head_ptr, tails)``."""
    n = ct.shape[0]
    k = min(k, n - 1)
    ptr = np.zeros(n + 1, dtype=np.int64)
    tails = np.empty(n * (k + 1), dtype=np.int64)
    vals = np.empty(k)
    idx = np.empty(k, dtype=np.int64)
    pos = 0
    for y in range(n):
        m = 0
        for x in range(n):
            if x == y:
                continue
            v = ct[y, x] + a[x]
            if m == k and v >= vals[k - 1]:
                continue
            p = m if m < k else k - 1
            while p > 0 and vals[p - 1] > v:
                vals[p] = vals[p - 1]
                idx[p] = idx[p - 1]
                p -= 1
            vals[p] = v
            idx[p] = x
            if m < k:
                m += 1
        root = y == 0
        for t in range(m):
            tails[pos] = idx[t]
            pos += 1
            root = root or idx[t] == 0
        if not root:
            tails[pos] = 0
            pos += 1
        ptr[y + 1] = pos
    return ptr, tails[:pos].copy()


@njit(cache=True)
def sparse_arborescence(
    ct: np.ndarray,
    head_ptr: np.ndarray,
    tails: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    pool_x: np.ndarray,
    pool_w: np.ndarray,
    pool_h: np.ndarray,
    pred: np.ndarray,
) -> float:
    """:func:`arborescence` over the candidate arcs only (CSR by head; each head's list
    must hold the root): a supernode's entering arcs are a segment of the pools (tail,
    weight, original head), a contraction writes the members' segments into a new one,
    shifted by their cycle arcs and without the arcs from inside. Not a bound by itself.
    Returns NaN when the pools are too small (the caller grows them and retries)."""
    n = ct.shape[0]
    lo = np.empty(n, dtype=np.int64)
    hi = np.empty(n, dtype=np.int64)
    pos = _load(ct, head_ptr, tails, a, b, pool_x, pool_w, pool_h, lo, hi)
    top = np.arange(n)
    lists = _node_lists(n)
    incyc = np.zeros(n, dtype=np.bool_)
    m2 = 2 * n
    slot_of = np.arange(m2)
    id_of = np.arange(n)
    parent = np.full(m2, -1, dtype=np.int64)
    first = np.full(m2, -1, dtype=np.int64)
    sib = np.full(m2, -1, dtype=np.int64)
    sel_s = np.full(m2, -1, dtype=np.int64)
    sel_t = np.full(m2, -1, dtype=np.int64)
    sel_w = np.zeros(m2)
    state = np.zeros(m2, dtype=np.int8)
    path = np.empty(m2, dtype=np.int64)
    slots = np.empty(n, dtype=np.int64)
    weights = np.empty(n)
    state[0] = 2
    ids = n
    for v0 in range(1, n):
        if state[v0] != 0:
            continue
        depth = int(0)  # typed, not a literal: numba compiles a callee once per literal
        path[0] = v0
        state[v0] = 1
        cur = v0
        while True:
            s = slot_of[cur]
            best = np.inf
            be = -1
            for e in range(lo[s], hi[s]):
                if pool_w[e] < best and top[pool_x[e]] != s:
                    best = pool_w[e]
                    be = e
            bx = pool_x[be]
            sel_s[cur] = bx
            sel_t[cur] = pool_h[be]
            sel_w[cur] = best
            u = id_of[top[bx]]
            step = _extend_path(state, path, depth, u)
            if step == _PATH_DONE:
                break
            if step == _PATH_LONGER:
                depth += 1
                cur = u
                continue
            z = ids
            ids += 1
            j = _take_cycle(path, depth, u, z, slot_of, sel_w, parent, sib, first, slots, weights)
            k = depth - j + 1
            start = pos
            pos = _merge(pool_x, pool_w, pool_h, pos, lo, hi, top, incyc, slots, weights, k)
            if pos < 0:
                return np.nan
            _relabel(top, lists, slots, weights, k)
            s1 = slots[0]
            lo[s1] = start
            hi[s1] = pos
            slot_of[z] = s1
            id_of[s1] = z
            depth = j
            path[depth] = z
            state[z] = 1
            cur = z
    return _expand(ct, a, b, ids, parent, first, sib, sel_s, sel_t, pred)


@njit(cache=True)
def _load(
    ct: np.ndarray,
    head_ptr: np.ndarray,
    tails: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    pool_x: np.ndarray,
    pool_w: np.ndarray,
    pool_h: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
) -> int:
    """Each node's candidate entering arcs as its first segment ``lo[y]:hi[y]`` of the pools."""
    pos = 0
    for y in range(ct.shape[0]):
        lo[y] = pos
        for e in range(head_ptr[y], head_ptr[y + 1]):
            x = tails[e]
            pool_x[pos] = x
            pool_w[pos] = ct[y, x] + a[x] + b[y]
            pool_h[pos] = y
            pos += 1
        hi[y] = pos
    return pos


@njit(cache=True)
def _merge(
    pool_x: np.ndarray,
    pool_w: np.ndarray,
    pool_h: np.ndarray,
    pos: int,
    lo: np.ndarray,
    hi: np.ndarray,
    top: np.ndarray,
    incyc: np.ndarray,
    slots: np.ndarray,
    weights: np.ndarray,
    k: int,
) -> int:
    """Write the cycle members' segments from ``pos`` on, each weight less its member's
    cycle arc, without the arcs whose tail is in the cycle; returns the new end (-1 when
    the pools are too small)."""
    need = 0
    for t in range(k):
        need += hi[slots[t]] - lo[slots[t]]
    if pos + need > pool_x.size:
        return -1
    for t in range(k):
        incyc[slots[t]] = True
    for t in range(k):
        st = slots[t]
        for e in range(lo[st], hi[st]):
            if not incyc[top[pool_x[e]]]:
                pool_x[pos] = pool_x[e]
                pool_w[pos] = pool_w[e] - weights[t]
                pool_h[pos] = pool_h[e]
                pos += 1
    for t in range(k):
        incyc[slots[t]] = False
    return pos


@njit(cache=True)
def _relabel(top: np.ndarray, lists: np.ndarray, slots: np.ndarray, weights: np.ndarray, k: int) -> None:
    """Move the largest member's slot to ``slots[0]`` and relabel the others' nodes to it."""
    head, tail, size, nxt = lists[0], lists[1], lists[2], lists[3]
    big = 0
    for t in range(1, k):
        if size[slots[t]] > size[slots[big]]:
            big = t
    slots[0], slots[big] = slots[big], slots[0]
    weights[0], weights[big] = weights[big], weights[0]
    s1 = slots[0]
    for t in range(1, k):
        st = slots[t]
        v = head[st]
        while v >= 0:
            top[v] = s1
            v = nxt[v]
        nxt[tail[s1]] = head[st]
        tail[s1] = tail[st]
        size[s1] += size[st]


@njit(cache=True)
def sparse_atsp_ascent(
    ct: np.ndarray,
    head_ptr: np.ndarray,
    tails: np.ndarray,
    upper: float,
    max_iter: int,
    period: int,
    a: np.ndarray,
    a_best: np.ndarray,
    b: np.ndarray,
    state: np.ndarray,
    pools: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> int:
    """:func:`atsp_ascent` over the candidate arcs' 1-arborescence (``state[3] = 4`` and
    an early return when the pools are too small; nothing else changed then)."""
    n = ct.shape[0]
    pred = np.empty(n, dtype=np.int64)
    deg = np.zeros(n, dtype=np.int64)
    d = np.zeros(n)
    g_prev = state[4:]
    sb = b.sum()
    px, pw, ph = pools
    for it in range(max_iter):
        if state[3] != 0.0:
            return it
        length = sparse_arborescence(ct, head_ptr, tails, a, b, px, pw, ph, pred)
        if np.isnan(length):
            state[3] = 4.0
            return it
        _out_degrees(pred, deg)
        advance(length - a.sum() - sb, deg, a, a_best, state, g_prev, d, upper, period, int(1))
        if state[3] == 3.0:
            state[3] = 0.0
            sparse_arborescence(ct, head_ptr, tails, a, b, px, pw, ph, pred)
            _out_degrees(pred, deg)
            move(deg, a, state, g_prev, d, upper, state[0], int(1))
    return max_iter
