"""numba kernels of the neighbour lists (:func:`covtsp.solvers._local_search.neighbour_lists`).

Each list is found in one row-major pass over the cost matrix, read in place: no copy
of the matrix, no transposed copy and no ``n x n`` index array (``argpartition`` of the
whole matrix needs all three: 4x the matrix at n = 13,509). Ties are broken by node
id, so the lists equal a sort by ``(cost, node id)``.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _insert(vals: np.ndarray, ids: np.ndarray, m: int, x: float, j: int) -> int:
    """Put ``(x, j)`` into the sorted lists ``vals``/``ids`` holding ``m`` entries (of at
    most ``k = vals.size``): after every entry of cost <= x, so that an earlier id wins a
    tie. Returns the new count. The caller has checked that ``x`` belongs in the list."""
    k = vals.size
    p = m if m < k else k - 1
    while p > 0 and vals[p - 1] > x:
        vals[p] = vals[p - 1]
        ids[p] = ids[p - 1]
        p -= 1
    vals[p] = x
    ids[p] = j
    return m + 1 if m < k else k


@njit(cache=True)
def cheapest_successors(c: np.ndarray, out: np.ndarray) -> None:
    """``out[i]``: the ``k = out.shape[1]`` nodes ``j != i`` of smallest ``c[i, j]``, sorted
    by (cost, j)."""
    n = c.shape[0]
    k = out.shape[1]
    vals = np.empty(k)
    for i in range(n):
        m = int(0)  # typed, not a literal: numba compiles a callee once per literal
        row = c[i]
        ids = out[i]
        for j in range(n):
            if j == i:
                continue
            x = row[j]
            if m == k and x >= vals[k - 1]:
                continue
            m = _insert(vals, ids, m, x, j)


@njit(cache=True)
def cheapest_predecessors(c: np.ndarray, out: np.ndarray) -> None:
    """``out[j]``: the ``k = out.shape[1]`` nodes ``i != j`` of smallest ``c[i, j]``, sorted
    by (cost, i); the matrix is read row by row (each column keeps its own list)."""
    n = c.shape[0]
    k = out.shape[1]
    vals = np.empty((n, k))
    count = np.zeros(n, dtype=np.int64)
    for i in range(n):
        row = c[i]
        for j in range(n):
            if j == i:
                continue
            x = row[j]
            m = count[j]
            if m == k and x >= vals[j, k - 1]:
                continue
            count[j] = _insert(vals[j], out[j], m, x, i)


@njit(cache=True)
def cheapest_reduced(c: np.ndarray, u: np.ndarray, v: np.ndarray, out: np.ndarray) -> None:
    """``out[i]``: the ``k = out.shape[1]`` nodes ``j != i`` of smallest reduced cost
    ``(c[i, j] - u[i]) - v[j]`` (the assignment duals' reduced costs, computed on the fly
    as numpy would, without an ``n x n`` array of them), sorted by (reduced cost, j)."""
    n = c.shape[0]
    k = out.shape[1]
    vals = np.empty(k)
    for i in range(n):
        m = int(0)  # typed, not a literal: numba compiles a callee once per literal
        row = c[i]
        ui = u[i]
        ids = out[i]
        for j in range(n):
            if j == i:
                continue
            x = (row[j] - ui) - v[j]
            if m == k and x >= vals[k - 1]:
                continue
            m = _insert(vals, ids, m, x, j)
