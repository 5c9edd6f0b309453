"""numba kernels of the Held-Karp 1-tree bound (:func:`covtsp.bounds.held_karp_bound`).

Kept apart from :mod:`covtsp.bounds` so that importing covtsp does not import numba.

Two kinds of 1-tree: the dense one (:func:`one_tree`, Prim on the full matrix, O(n^2))
is the only one whose ``w(pi)`` is a valid lower bound; the sparse one
(:func:`sparse_one_tree`, Prim over a candidate graph) is the cheap step of the ascent
on large instances, whose penalties the dense tree then evaluates.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from covtsp._tsplib_kernels import metric_value


@njit(cache=True)
def one_tree(c: np.ndarray, pi: np.ndarray, deg: np.ndarray, key: np.ndarray, parent: np.ndarray) -> float:
    """Minimum 1-tree under penalties ``pi``: its length ``L`` (penalised costs), degrees in ``deg``.

    Penalised cost ``c[i, j] + pi[i] + pi[j]``. Node 0 is the special node: a minimum
    spanning tree of nodes ``1..n-1`` (Prim on the dense matrix, O(n^2)) plus the two
    cheapest edges at node 0. Every tour is a 1-tree, so ``L - 2 * sum(pi)`` is a
    lower bound on every tour (the tour's penalties add exactly ``2 * sum(pi)``).
    On return ``parent[j]`` (j >= 2) is j's tree neighbour towards node 1, and
    ``parent[0]``, ``parent[1]`` are node 0's two 1-tree neighbours.
    """
    n = c.shape[0]
    # the nodes not yet in the tree, kept compact so that each scan shrinks, and in
    # increasing order so that each scan reads the row forwards: a shuffled order (the
    # swap-remove) defeats the prefetcher, 4-5x slower at n = 13,509
    rest = np.empty(n, dtype=np.int64)
    m = 0
    for i in range(n):
        deg[i] = 0
        key[i] = np.inf
        parent[i] = -1
        if i >= 2:
            rest[m] = i
            m += 1
    total = 0.0
    v = 1
    while m > 0:
        best = np.inf
        nxt = -1
        pv = pi[v]
        row = c[v]
        kept = 0
        for k in range(m):
            j = rest[k]
            if j == v:  # the node added last step leaves the list here, in one pass
                continue
            rest[kept] = j
            kept += 1
            w = row[j] + pv + pi[j]
            if w < key[j]:
                key[j] = w
                parent[j] = v
            if key[j] < best:
                best = key[j]
                nxt = j
        m = kept
        if nxt < 0:
            break
        total += best
        deg[nxt] += 1
        deg[parent[nxt]] += 1
        v = nxt
    b1 = np.inf
    b2 = np.inf
    j1 = -1
    j2 = -1
    for j in range(1, n):
        w = c[0, j] + pi[0] + pi[j]
        if w < b1:
            b2, j2 = b1, j1
            b1, j1 = w, j
        elif w < b2:
            b2, j2 = w, j
    total += b1 + b2
    deg[0] = 2
    deg[j1] += 1
    deg[j2] += 1
    parent[0] = j1
    parent[1] = j2
    return total


@njit(cache=True)
def _step(deg: np.ndarray, g_prev: np.ndarray, d: np.ndarray, target: int) -> float:
    """Deflected subgradient ``d = 0.7 g + 0.3 g_prev`` with ``g = deg - target``; returns ``|d|^2``."""
    norm = 0.0
    for i in range(deg.size):
        g = deg[i] - float(target)
        d[i] = 0.7 * g + 0.3 * g_prev[i]
        g_prev[i] = g
        norm += d[i] * d[i]
    return norm


@njit(cache=True)
def ascent(
    c: np.ndarray,
    upper: float,
    max_iter: int,
    period: int,
    pi: np.ndarray,
    pi_best: np.ndarray,
    state: np.ndarray,
) -> int:
    """Subgradient ascent on the dense ``w(pi) = L(pi) - 2 sum(pi)``, resumable in chunks.

    Step ``t = lam * (upper - w) / |d|^2`` along the deflected subgradient (Crowder:
    ``0.7 g + 0.3 g_prev``, ``g = deg - 2``); ``lam`` halves after ``period`` iterations
    without a new best ``w`` (and the ascent goes back to the best point). ``pi`` is the
    current point, ``pi_best`` the penalties of the best ``w``; ``state`` is
    ``[best w, lam, iterations since best, done, g_prev...]`` (length ``4 + n``) and
    carries everything between calls. ``done`` becomes 1 when the 1-tree is a tour
    (``w`` is then the optimum) and 2 when ``lam`` has become negligible. Returns the
    iterations run.
    """
    n = c.shape[0]
    deg = np.zeros(n, dtype=np.int64)
    key = np.empty(n)
    parent = np.empty(n, dtype=np.int64)
    d = np.zeros(n)
    g_prev = state[4:]
    for it in range(max_iter):
        if state[3] != 0.0:
            return it
        w = one_tree(c, pi, deg, key, parent) - 2.0 * pi.sum()
        advance(w, deg, pi, pi_best, state, g_prev, d, upper, period, int(2))
        if state[3] == 3.0:
            state[3] = 0.0
            one_tree(c, pi, deg, key, parent)
            move(deg, pi, state, g_prev, d, upper, state[0], int(2))
    return max_iter


@njit(cache=True)
def advance(
    w: float,
    deg: np.ndarray,
    pi: np.ndarray,
    pi_best: np.ndarray,
    state: np.ndarray,
    g_prev: np.ndarray,
    d: np.ndarray,
    upper: float,
    period: int,
    target: int,
) -> None:
    """One step of the ascent after evaluating ``w`` at ``pi`` (shared by the dense and sparse ascents).

    Sets ``state[3] = 3`` when the step was a restart from the best point: the caller
    then recomputes the tree at ``pi`` (= ``pi_best``) and calls :func:`move`.
    """
    if w > state[0]:
        state[0] = w
        pi_best[:] = pi
        state[2] = 0.0
    else:
        state[2] += 1.0
        if state[2] >= period:
            state[1] *= 0.5
            state[2] = 0.0
            if state[1] < 1e-5:
                state[3] = 2.0
                return
            pi[:] = pi_best
            state[3] = 3.0
            return
    move(deg, pi, state, g_prev, d, upper, w, target)


@njit(cache=True)
def move(
    deg: np.ndarray,
    pi: np.ndarray,
    state: np.ndarray,
    g_prev: np.ndarray,
    d: np.ndarray,
    upper: float,
    w: float,
    target: int,
) -> None:
    norm = _step(deg, g_prev, d, target)
    if norm == 0.0:
        state[3] = 1.0
        return
    gap = upper - w
    if gap <= 0.0:
        # the estimate is no upper bound at this w: use a small fraction of |w| instead
        gap = 1e-3 * max(1.0, abs(w))
    t = state[1] * gap / norm
    for i in range(pi.size):
        pi[i] += t * d[i]


# ---------------------------------------------------------------- the sparse ascent


@njit(cache=True)
def _heap_push(hk: np.ndarray, hv: np.ndarray, size: int, k: float, v: int) -> int:
    i = size
    hk[i] = k
    hv[i] = v
    while i > 0:
        p = (i - 1) >> 1
        if hk[p] <= hk[i]:
            break
        hk[p], hk[i] = hk[i], hk[p]
        hv[p], hv[i] = hv[i], hv[p]
        i = p
    return size + 1


@njit(cache=True)
def _heap_pop(hk: np.ndarray, hv: np.ndarray, size: int) -> int:
    size -= 1
    hk[0] = hk[size]
    hv[0] = hv[size]
    i = 0
    while True:
        a = 2 * i + 1
        if a >= size:
            break
        b = a + 1
        if b < size and hk[b] < hk[a]:
            a = b
        if hk[i] <= hk[a]:
            break
        hk[a], hk[i] = hk[i], hk[a]
        hv[a], hv[i] = hv[i], hv[a]
        i = a
    return size


@njit(cache=True)
def sparse_one_tree(
    indptr: np.ndarray, nbr: np.ndarray, wt: np.ndarray, pi: np.ndarray, deg: np.ndarray, work: np.ndarray
) -> float:
    """The 1-tree of the candidate graph (CSR ``indptr``, ``nbr``, base costs ``wt``) under ``pi``.

    Prim with a binary heap (lazy deletion) over nodes ``1..n-1``, then node 0's two
    cheapest candidate edges. Not a valid bound by itself (the candidate graph lacks
    edges); the caller must make the candidate graph connect nodes ``1..n-1`` (it
    holds a spanning tree of them). ``work`` is a float buffer of ``2 * len(nbr) + 2 n``.
    """
    n = pi.size
    m = nbr.size
    hk = work[: m + n]
    hv = np.empty(m + n, dtype=np.int64)
    key = work[m + n : m + 2 * n]
    in_tree = np.zeros(n, dtype=np.bool_)
    parent = np.full(n, -1, dtype=np.int64)
    for i in range(n):
        deg[i] = 0
        key[i] = np.inf
    total = 0.0
    size = _heap_push(hk, hv, int(0), 0.0, int(1))  # typed: one compiled callee
    key[1] = 0.0
    while size > 0:
        v = hv[0]
        kv = hk[0]
        size = _heap_pop(hk, hv, size)
        if in_tree[v] or kv > key[v]:
            continue
        in_tree[v] = True
        if parent[v] >= 0:
            total += kv
            deg[v] += 1
            deg[parent[v]] += 1
        pv = pi[v]
        for e in range(indptr[v], indptr[v + 1]):
            j = nbr[e]
            if j == 0 or in_tree[j]:
                continue
            w = wt[e] + pv + pi[j]
            if w < key[j]:
                key[j] = w
                parent[j] = v
                size = _heap_push(hk, hv, size, w, j)
    b1 = np.inf
    b2 = np.inf
    j1 = -1
    j2 = -1
    for e in range(indptr[0], indptr[1]):
        j = nbr[e]
        w = wt[e] + pi[0] + pi[j]
        if w < b1:
            b2, j2 = b1, j1
            b1, j1 = w, j
        elif w < b2:
            b2, j2 = w, j
    total += b1 + b2
    deg[0] = 2
    deg[j1] += 1
    deg[j2] += 1
    return total


@njit(cache=True)
def sparse_ascent(
    indptr: np.ndarray,
    nbr: np.ndarray,
    wt: np.ndarray,
    upper: float,
    max_iter: int,
    period: int,
    pi: np.ndarray,
    pi_best: np.ndarray,
    state: np.ndarray,
) -> int:
    """:func:`ascent` over the candidate graph's 1-tree (same step rule and ``state``);
    the best ``w`` here is the sparse one, an estimate until the dense tree evaluates it."""
    n = pi.size
    deg = np.zeros(n, dtype=np.int64)
    d = np.zeros(n)
    work = np.empty(nbr.size + 2 * n)
    g_prev = state[4:]
    for it in range(max_iter):
        if state[3] != 0.0:
            return it
        w = sparse_one_tree(indptr, nbr, wt, pi, deg, work) - 2.0 * pi.sum()
        advance(w, deg, pi, pi_best, state, g_prev, d, upper, period, int(2))
        if state[3] == 3.0:
            state[3] = 0.0
            sparse_one_tree(indptr, nbr, wt, pi, deg, work)
            move(deg, pi, state, g_prev, d, upper, state[0], int(2))
    return max_iter


@njit(cache=True)
def scan(c: np.ndarray, out: np.ndarray) -> tuple[float, float]:
    """One pass over the matrix: ``out[i]`` gets the ``k = out.shape[1]`` nodes ``j != i``
    with the smallest ``c[i, j]`` (sorted); returns ``(max |c|, s)`` over the off-diagonal
    entries, where ``s = sum(c - floor(c))`` is NaN when some entry is not finite and 0
    exactly when every entry is an integer."""
    n = c.shape[0]
    k = out.shape[1]
    vals = np.empty(k)
    big = 0.0
    frac = 0.0
    for i in range(n):
        m = 0
        row = c[i]
        for j in range(n):
            if j == i:
                continue
            x = row[j]
            frac += x - np.floor(x)
            big = max(big, abs(x))
            if m == k and x >= vals[k - 1]:
                continue
            p = m if m < k else k - 1
            while p > 0 and vals[p - 1] > x:
                vals[p] = vals[p - 1]
                out[i, p] = out[i, p - 1]
                p -= 1
            vals[p] = x
            out[i, p] = j
            if m < k:
                m += 1
    return big, frac


# ---------------------------------------------------------------- the upper estimate
#
# Each kernel reads its costs through _cost: the matrix ``c`` when ``kind < 0``, else the
# TSPLIB metric ``kind`` of the coordinates ``x``, ``y`` (the matrix the reader would
# build, entry by entry: :func:`covtsp._tsplib_kernels.metric_value`).


@njit(cache=True)
def _cost(c: np.ndarray, kind: int, x: np.ndarray, y: np.ndarray, i: int, j: int) -> float:
    if kind < 0:
        return c[i, j]
    return metric_value(kind, x[i], y[i], x[j], y[j])


@njit(cache=True)
def _nn_tour(
    c: np.ndarray, kind: int, x: np.ndarray, y: np.ndarray, nbr: np.ndarray, start: int
) -> np.ndarray:
    n = nbr.shape[0]
    rest = np.arange(n)
    where = np.arange(n)
    seen = np.zeros(n, dtype=np.bool_)
    tour = np.empty(n, dtype=np.int64)
    m = n
    v = start
    for p in range(n):
        tour[p] = v
        seen[v] = True
        q = where[v]
        m -= 1
        last = rest[m]
        rest[q] = last
        where[last] = q
        if m == 0:
            break
        best = np.inf
        nxt = -1
        for t in range(nbr.shape[1]):
            u = nbr[v, t]
            if not seen[u]:
                w = _cost(c, kind, x, y, v, u)
                if w < best:
                    best = w
                    nxt = u
        if nxt < 0:
            for q in range(m):
                u = rest[q]
                w = _cost(c, kind, x, y, v, u)
                if w < best:
                    best = w
                    nxt = u
        v = nxt
    return tour


@njit(cache=True)
def nn_tour_candidates(c: np.ndarray, nbr: np.ndarray, start: int) -> np.ndarray:
    """Nearest-neighbour tour from ``start`` that looks at the candidate lists ``nbr``
    first and scans the unvisited nodes only when every candidate is visited."""
    none = np.empty(0)
    return _nn_tour(c, int(-1), none, none, nbr, start)


@njit(cache=True)
def nn_tour_xy(kind: int, x: np.ndarray, y: np.ndarray, nbr: np.ndarray, start: int) -> np.ndarray:
    """:func:`nn_tour_candidates` on the metric ``kind`` of the coordinates ``x``, ``y``."""
    return _nn_tour(np.empty((0, 0)), kind, x, y, nbr, start)


@njit(cache=True)
def _reverse(tour: np.ndarray, pos: np.ndarray, i: int, j: int) -> None:
    """Reverse the tour between positions i and j (cyclic, inclusive), the shorter way round."""
    n = tour.size
    inner = (j - i) % n + 1
    if 2 * inner > n:
        i, j = (j + 1) % n, (i - 1) % n
        inner = n - inner
    for _ in range(inner // 2):
        a = tour[i]
        b = tour[j]
        tour[i] = b
        pos[b] = i
        tour[j] = a
        pos[a] = j
        i = (i + 1) % n
        j = (j - 1) % n


@njit(cache=True)
def _two_opt(
    c: np.ndarray, kind: int, x: np.ndarray, y: np.ndarray, tour: np.ndarray, nbr: np.ndarray, max_moves: int
) -> int:
    n = tour.size
    pos = np.empty(n, dtype=np.int64)
    for p in range(n):
        pos[tour[p]] = p
    queue = tour.copy()
    inq = np.ones(n, dtype=np.bool_)
    head = 0
    count = n
    moves = 0
    while count > 0 and moves < max_moves:
        a = queue[head]
        head = (head + 1) % n
        count -= 1
        inq[a] = False
        improved = False
        for side in range(2):
            pa = pos[a]
            b = tour[(pa + 1) % n] if side == 0 else tour[(pa - 1) % n]
            cab = _cost(c, kind, x, y, a, b)
            for t in range(nbr.shape[1]):
                u = nbr[a, t]
                cau = _cost(c, kind, x, y, a, u)
                if cau >= cab:
                    break
                pu = pos[u]
                v = tour[(pu + 1) % n] if side == 0 else tour[(pu - 1) % n]
                if u == b or v == a:
                    continue
                delta = cau + _cost(c, kind, x, y, b, v) - cab - _cost(c, kind, x, y, u, v)
                if delta < -1e-9 * (1.0 + cab):
                    if side == 0:
                        _reverse(tour, pos, (pa + 1) % n, pu)
                    else:
                        _reverse(tour, pos, pa, (pu - 1) % n)
                    moves += 1
                    improved = True
                    for z in (a, b, u, v):
                        if not inq[z]:
                            inq[z] = True
                            queue[(head + count) % n] = z
                            count += 1
                    break
            if improved:
                break
        if improved and not inq[a]:
            inq[a] = True
            queue[(head + count) % n] = a
            count += 1
    return moves


@njit(cache=True)
def two_opt(c: np.ndarray, tour: np.ndarray, nbr: np.ndarray, max_moves: int) -> int:
    """First-improvement 2-opt over neighbour lists ``nbr`` on a symmetric matrix, in place.

    A queue of nodes to look at (don't-look bits); at most ``max_moves`` moves. Returns
    the moves made.
    """
    none = np.empty(0)
    return _two_opt(c, int(-1), none, none, tour, nbr, max_moves)


@njit(cache=True)
def two_opt_xy(
    kind: int, x: np.ndarray, y: np.ndarray, tour: np.ndarray, nbr: np.ndarray, max_moves: int
) -> int:
    """:func:`two_opt` on the metric ``kind`` of the coordinates ``x``, ``y``."""
    return _two_opt(np.empty((0, 0)), kind, x, y, tour, nbr, max_moves)


@njit(cache=True)
def tour_length(c: np.ndarray, tour: np.ndarray) -> float:
    n = tour.size
    total = 0.0
    for p in range(n):
        total += c[tour[p], tour[(p + 1) % n]]
    return total


@njit(cache=True)
def pair_costs_xy(kind: int, x: np.ndarray, y: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The costs ``c[a[k], b[k]]`` of the metric ``kind`` of the coordinates ``x``, ``y``."""
    out = np.empty(a.size)
    for k in range(a.size):
        out[k] = metric_value(kind, x[a[k]], y[a[k]], x[b[k]], y[b[k]])
    return out


@njit(cache=True)
def one_tree_xy(
    kind: int,
    x: np.ndarray,
    y: np.ndarray,
    pi: np.ndarray,
    deg: np.ndarray,
    key: np.ndarray,
    parent: np.ndarray,
) -> float:
    """:func:`one_tree` of the matrix of the metric ``kind`` of the coordinates ``x``, ``y``,
    its costs computed as Prim reads them (no matrix: at n = 13,509 the matrix is 1.46 GB,
    whose first touch alone costs seconds). The same tree and length as :func:`one_tree`
    on the reader's matrix, so ``L - 2 sum(pi)`` is a valid bound on the file's tours."""
    n = x.shape[0]
    rest = np.empty(n, dtype=np.int64)
    m = 0
    for i in range(n):
        deg[i] = 0
        key[i] = np.inf
        parent[i] = -1
        if i >= 2:
            rest[m] = i
            m += 1
    total = 0.0
    v = 1
    while m > 0:
        best = np.inf
        nxt = -1
        pv = pi[v]
        xv = x[v]
        yv = y[v]
        kept = 0
        for k in range(m):
            j = rest[k]
            if j == v:
                continue
            rest[kept] = j
            kept += 1
            w = metric_value(kind, xv, yv, x[j], y[j]) + pv + pi[j]
            if w < key[j]:
                key[j] = w
                parent[j] = v
            if key[j] < best:
                best = key[j]
                nxt = j
        m = kept
        if nxt < 0:
            break
        total += best
        deg[nxt] += 1
        deg[parent[nxt]] += 1
        v = nxt
    row0 = pair_costs_xy(kind, x, y, np.zeros(n - 1, np.int64), np.arange(1, n))
    return total + _root_edges(row0, pi, deg, parent)


@njit(cache=True)
def _root_edges(row0: np.ndarray, pi: np.ndarray, deg: np.ndarray, parent: np.ndarray) -> float:
    """Node 0's two cheapest penalised edges (``row0[j - 1]`` the cost of edge 0-j), added
    to the 1-tree's degrees and ``parent[0]``, ``parent[1]``; returns their length."""
    b1 = np.inf
    b2 = np.inf
    j1 = -1
    j2 = -1
    for j in range(1, pi.size):
        w = row0[j - 1] + pi[0] + pi[j]
        if w < b1:
            b2, j2 = b1, j1
            b1, j1 = w, j
        elif w < b2:
            b2, j2 = w, j
    deg[0] = 2
    deg[j1] += 1
    deg[j2] += 1
    parent[0] = j1
    parent[1] = j2
    return b1 + b2
