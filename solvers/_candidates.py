"""Candidate sets for the symmetric local searches: alpha-nearness from the 1-tree (private).

Helsgaun's alpha-nearness (LKH; "An effective implementation of the Lin-Kernighan
traveling salesman heuristic", EJOR 126, 2000): under the penalised costs
``d[i, j] = c[i, j] + pi[i] + pi[j]`` let ``T`` be the minimum 1-tree (a minimum spanning
tree of the nodes ``1 .. n-1`` plus the two cheapest edges at the special node 0, as in
:func:`covtsp._held_karp_kernels.one_tree`). Then

    alpha(i, j) = (cost of the minimum 1-tree that contains the edge (i, j)) - cost(T).

For ``i, j >= 1`` the cheapest 1-tree with ``(i, j)`` adds the edge and drops the dearest
edge on the tree path between them: ``alpha = d[i, j] - beta(i, j)`` with ``beta`` the
largest ``d`` on that path. For the special node, ``(0, j)`` replaces the dearer of node
0's two tree edges: ``alpha = d[0, j] - d2`` (0 for the two tree edges themselves).
Edges of ``T`` have alpha 0. Every optimal tour is a 1-tree, and with good penalties
(those of the Held-Karp ascent) its edges have small alphas: the few alpha-nearest
neighbours of each node hold nearly all of them, far more than the same number of
cheapest neighbours do.

Cost: one dense Prim (O(n^2)) and, per node, one O(n) pass over the tree in topological
order for the betas, so O(n^2) time and O(n k) memory beyond the matrix (no n x n array).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from covtsp._held_karp_kernels import one_tree


@njit(cache=True)
def _topological(parent: np.ndarray) -> np.ndarray:
    """Nodes ``1 .. n-1`` of the spanning tree ``parent`` (root 1) in an order in which
    every node comes after its parent (breadth first)."""
    n = parent.shape[0]
    count = np.zeros(n + 1, dtype=np.int64)
    for j in range(2, n):
        count[parent[j] + 1] += 1
    for v in range(n):
        count[v + 1] += count[v]
    child = np.empty(max(n - 2, 1), dtype=np.int64)
    fill = count[:n].copy()
    for j in range(2, n):
        p = parent[j]
        child[fill[p]] = j
        fill[p] += 1
    order = np.empty(n - 1, dtype=np.int64)
    order[0] = 1
    head = 0
    tail = 1
    while head < tail:
        v = order[head]
        head += 1
        for q in range(count[v], count[v + 1]):
            order[tail] = child[q]
            tail += 1
    return order


@njit(cache=True)
def _before(a: float, d: float, j: int, a2: float, d2: float, j2: int) -> bool:
    """(alpha, penalised cost, node) ``(a, d, j)`` sorts before ``(a2, d2, j2)``."""
    if a != a2:
        return a < a2
    if d != d2:
        return d < d2
    return j < j2


@njit(cache=True)
def _keep(cand: np.ndarray, ca: np.ndarray, cd: np.ndarray, i: int, j: int, a: float, d: float) -> None:
    """Insert ``j`` (alpha ``a``, penalised cost ``d``) into row ``i`` of the k best so far,
    kept sorted by (alpha, d, node); the worst drops out."""
    q = cand.shape[1] - 1
    if cand[i, q] >= 0 and not _before(a, d, j, ca[i, q], cd[i, q], cand[i, q]):
        return
    while q > 0 and (cand[i, q - 1] < 0 or _before(a, d, j, ca[i, q - 1], cd[i, q - 1], cand[i, q - 1])):
        cand[i, q] = cand[i, q - 1]
        ca[i, q] = ca[i, q - 1]
        cd[i, q] = cd[i, q - 1]
        q -= 1
    cand[i, q] = j
    ca[i, q] = a
    cd[i, q] = d


@njit(cache=True)
def _special_row(c, pi, parent, cand, ca, cd, d2) -> None:
    """Alpha of every edge at the special node 0, into row 0 and into the other rows."""
    n = c.shape[0]
    zero = int(0)  # typed, not a literal: numba compiles a callee once per literal
    for j in range(1, n):
        d = c[0, j] + pi[0] + pi[j]
        a = 0.0 if (j == parent[0] or j == parent[1]) else d - d2
        _keep(cand, ca, cd, zero, j, a, d)
        _keep(cand, ca, cd, j, zero, a, d)


@njit(cache=True)
def alpha_candidates_kernel(c: np.ndarray, pi: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` alpha-nearest neighbours of every node under penalties ``pi`` (rows sorted
    by alpha, ties by penalised cost, then node) and their alpha values; ``n >= 3``."""
    n = c.shape[0]
    deg = np.zeros(n, dtype=np.int64)
    key = np.zeros(n)
    parent = np.zeros(n, dtype=np.int64)
    one_tree(c, pi, deg, key, parent)
    d1 = c[0, parent[0]] + pi[0] + pi[parent[0]]
    d2 = max(d1, c[0, parent[1]] + pi[0] + pi[parent[1]])
    order = _topological(parent)
    # d of the tree edge from every node to its parent
    up = np.zeros(n)
    for j in range(2, n):
        up[j] = c[j, parent[j]] + pi[j] + pi[parent[j]]
    cand = np.full((n, k), -1, dtype=np.int64)
    ca = np.zeros((n, k))
    cd = np.zeros((n, k))
    _special_row(c, pi, parent, cand, ca, cd, d2)
    beta = np.zeros(n)
    mark = np.full(n, -1, dtype=np.int64)
    for i in range(1, n):
        # the path from i up to the root: beta of its nodes seen from i
        beta[i] = -np.inf
        mark[i] = i
        v = i
        while v != 1:
            p = parent[v]
            beta[p] = max(beta[v], up[v])
            mark[p] = i
            v = p
        row = c[i]
        pii = pi[i]
        for q in range(1, n - 1):
            j = order[q]
            if mark[j] != i:
                beta[j] = max(beta[parent[j]], up[j])
        for q in range(n - 1):
            j = order[q]
            if j == i:
                continue
            d = row[j] + pii + pi[j]
            _keep(cand, ca, cd, i, j, d - beta[j], d)
    return cand, ca


def alpha_candidates(costs: np.ndarray, pi: np.ndarray | None, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` alpha-nearest neighbours of every node of the symmetric matrix ``costs``
    under the node penalties ``pi`` (None: all zero), rows sorted by alpha (ties by
    penalised cost, then node id), and their alphas. ``k`` is clipped to ``n - 1``; ``n >= 3``."""
    n = costs.shape[0]
    k = max(1, min(int(k), n - 1))
    p = np.zeros(n) if pi is None else np.ascontiguousarray(pi, dtype=np.float64)
    if p.shape != (n,):
        raise ValueError(f"penalties must hold {n} numbers, got shape {p.shape}")
    # (ga asks for alpha lists from n = 5 only; the harness solves the tiny instances itself)
    return alpha_candidates_kernel(np.ascontiguousarray(costs), p, k)


def by_cost(costs: np.ndarray, cand: np.ndarray) -> np.ndarray:
    """The rows of ``cand`` re-sorted by increasing cost (ties by node id): the local
    searches' gain pruning stops at the first neighbour dearer than the arc removed."""
    vals = np.take_along_axis(np.asarray(costs), cand, axis=1)
    order = np.lexsort((cand, vals), axis=1)
    return np.ascontiguousarray(np.take_along_axis(cand, order, axis=1))


def warmup() -> None:
    """Compile the kernels (writable and read-only matrices)."""
    rng = np.random.default_rng(0)
    for writeable in (True, False):
        c = rng.random((8, 8))
        c = c + c.T
        np.fill_diagonal(c, 0.0)
        c.flags.writeable = writeable
        alpha_candidates(c, rng.random(8), 4)


__all__ = ["alpha_candidates", "alpha_candidates_kernel", "by_cost", "warmup"]
