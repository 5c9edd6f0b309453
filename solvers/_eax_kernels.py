"""EAX offspring in time proportional to the change, for large tours (private to _ga_kernels).

:func:`covtsp.solvers._ga_kernels.eax_crossover` builds each offspring by copying parent A,
applying the E-set and labelling the subtours with sweeps over all n nodes, three O(n)
passes per offspring (fnl4461, 30 offspring per pair: three quarters of a run's time).
Above :data:`LOCAL_ABOVE` nodes it builds them here instead, in time proportional to the
E-set and the subtours merged, in the manner of Nagata and Kobayashi's EAX for large
instances:

* The offspring's successor array ``work`` equals A between offspring (set once per pair
  by :func:`prepare_local`); an offspring changes the successors of the E-set's nodes
  only, and every entry it changes is recorded and restored afterwards.
* The subtours are read off A's positions. The changed nodes cut A's cycle into
  *segments* (the positions after one changed node up to the next one, inclusive); the
  node after a changed node ``c`` in the offspring starts the segment after some other
  changed node (its A-predecessor must be a changed node: it lost its successor), so a
  subtour is a ring of segments, found by binary search over the k changed positions in
  O(k log k), its size the sum of its segments' lengths. Every node of every subtour but
  the largest is then labelled with its subtour (one walk over them); an unlabelled node
  is in the largest one. The labels are cleared again after the offspring.
* The subtours are merged, smallest first, by the same cheapest 2-arc exchange as
  :func:`covtsp.solvers._ga_kernels.patch_cycles` (over the neighbour lists); only the
  merged subtour's nodes are walked, never the largest one.

One difference in what is kept: an E-set whose change before merging does not beat the
best offspring so far is dropped without merging (merging seldom gains, and it is most of
an offspring's cost). Otherwise the offspring are the sweeping version's but for the order
in which ties are broken (the smallest subtour among equal sizes, the first of equally
cheap exchanges). Below :data:`LOCAL_ABOVE` the sweeping version stays (the recorded tours).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

#: eax_crossover builds its offspring here on tours of more than this many nodes
LOCAL_ABOVE = 2000


class SegWork(NamedTuple):
    """Work arrays of the local offspring on tours of n nodes."""

    #: parent A: node -> position (from node 0), position -> node, predecessors
    pos_a: np.ndarray
    tour_a: np.ndarray
    pred_a: np.ndarray
    #: the offspring's predecessors (A's but at the recorded entries)
    pred: np.ndarray
    #: sorted A-positions of the changed nodes (k of n slots)
    cpos: np.ndarray
    #: subtour of every segment; size and one node of every subtour (size 0: merged)
    ring: np.ndarray
    size: np.ndarray
    rep: np.ndarray
    #: subtour of every node, -1 for the largest (and between offspring); the labelled nodes
    label: np.ndarray
    labelled: np.ndarray
    #: the nodes of the subtour being merged
    members: np.ndarray
    #: nodes whose successor or predecessor the offspring changed (6 n + 8); ``counts``:
    #: how many, and how many nodes are labelled
    touched: np.ndarray
    counts: np.ndarray

    @classmethod
    def empty(cls, n: int) -> SegWork:
        """Zeroed work arrays for tours of ``n`` nodes."""
        a = np.zeros((11, n), dtype=np.int64)
        a[8] = -1
        return cls(
            a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9], a[10],
            np.zeros(6 * n + 8, dtype=np.int64), np.zeros(2, dtype=np.int64),
        )  # fmt: skip


@njit(cache=True)
def prepare_local(s_a: np.ndarray, work: np.ndarray, sw: SegWork) -> None:
    """A's positions and predecessors; ``work`` := A (once per pair, O(n))."""
    n = s_a.shape[0]
    v = 0
    for k in range(n):
        sw.tour_a[k] = v
        sw.pos_a[v] = k
        sw.pred_a[s_a[v]] = v
        v = s_a[v]
    for v in range(n):
        work[v] = s_a[v]
        sw.pred[v] = sw.pred_a[v]
        sw.label[v] = -1
    sw.counts[0] = 0
    sw.counts[1] = 0


@njit(cache=True)
def _touch(sw: SegWork, v: int) -> None:
    sw.touched[sw.counts[0]] = v
    sw.counts[0] += 1


@njit(cache=True)
def _seg_of(sw: SegWork, k: int, x: int) -> int:
    """The segment of node ``x``: the first changed position at or after its A-position."""
    i = np.searchsorted(sw.cpos[:k], sw.pos_a[x])
    return 0 if i == k else i


@njit(cache=True)
def _label(sw: SegWork, big: int, x: int) -> int:
    """The subtour of node ``x`` (``big``: the largest one's)."""
    lab = sw.label[x]
    return big if lab < 0 else lab


@njit(cache=True)
def _relabel(sw: SegWork, x: int, lab: int) -> None:
    if sw.label[x] < 0:
        sw.labelled[sw.counts[1]] = x
        sw.counts[1] += 1
    sw.label[x] = lab


@njit(cache=True)
def _label_small(work: np.ndarray, sw: SegWork, nsub: int) -> int:
    """Label the nodes of every subtour but the largest; returns the largest's number."""
    big = 0
    for r in range(1, nsub):
        if sw.size[r] > sw.size[big]:
            big = r
    for r in range(nsub):
        if r == big:
            continue
        v = sw.rep[r]
        while True:
            _relabel(sw, v, r)
            v = work[v]
            if v == sw.rep[r]:
                break
    return big


@njit(cache=True)
def _rings(work: np.ndarray, sw: SegWork, k: int) -> int:
    """Group the k segments into subtours (rings); returns their number. Subtour r gets
    its size, a node (the first of its first segment) and itself as union-find root."""
    n = work.shape[0]
    cpos = sw.cpos
    ring = sw.ring
    for i in range(k):
        ring[i] = -1
    nsub = 0
    for i0 in range(k):
        if ring[i0] >= 0:
            continue
        i = i0
        total = 0
        while ring[i] < 0:
            ring[i] = nsub
            prev = cpos[i - 1] if i > 0 else cpos[k - 1] - n
            total += cpos[i] - prev
            # segment i ends at a changed node; the offspring goes on at the start of another
            i = _seg_of(sw, k, work[sw.tour_a[cpos[i]]])
        sw.size[nsub] = total
        sw.rep[nsub] = sw.tour_a[((cpos[i0 - 1] if i0 > 0 else cpos[k - 1]) + 1) % n]
        nsub += 1
    return nsub


@njit(cache=True)
def _scan_outside(costs, work, sw: SegWork, big, u_lab, m):
    """Every listed neighbour of the subtour is inside it: the cheapest exchange with any
    node outside; returns ``(delta, a, b)``."""
    n = work.shape[0]
    best = np.inf
    ba = -1
    bb = -1
    for t in range(m):
        a = sw.members[t]
        a1 = work[a]
        for b in range(n):
            if _label(sw, big, b) == u_lab:
                continue
            b1 = work[b]
            d = costs[a, b1] + costs[b, a1] - costs[a, a1] - costs[b, b1]
            if d < best:
                best = d
                ba = a
                bb = b
    return best, ba, bb


@njit(cache=True)
def _best_exchange_local(costs, nbr_out, nbr_in, work, sw: SegWork, big, u_lab, m):
    """The cheapest 2-arc exchange ``(a -> a1), (b -> b1) -> (a -> b1), (b -> a1)`` of the
    subtour ``u_lab`` (its nodes ``sw.members[:m]``) with another subtour, over the
    neighbour lists; returns ``(delta, a, b)``."""
    kk = nbr_out.shape[1]
    best = np.inf
    ba = -1
    bb = -1
    for t in range(m):
        a = sw.members[t]
        a1 = work[a]
        caa1 = costs[a, a1]
        for s in range(kk):
            b1 = nbr_out[a, s]
            if _label(sw, big, b1) == u_lab:
                continue
            b = sw.pred[b1]
            d = costs[a, b1] + costs[b, a1] - caa1 - costs[b, b1]
            if d < best:
                best = d
                ba = a
                bb = b
        for s in range(kk):
            b = nbr_in[a1, s]
            if _label(sw, big, b) == u_lab:
                continue
            b1 = work[b]
            d = costs[a, b1] + costs[b, a1] - caa1 - costs[b, b1]
            if d < best:
                best = d
                ba = a
                bb = b
    if ba < 0:
        return _scan_outside(costs, work, sw, big, u_lab, m)
    return best, ba, bb


@njit(cache=True)
def _merge_local(costs, nbr_out, nbr_in, work, sw: SegWork, nsub):
    """Join the ``nsub`` subtours into one tour, smallest first; returns the cost change."""
    n = work.shape[0]
    big = _label_small(work, sw, nsub)
    total = 0.0
    for _ in range(nsub - 1):
        u_lab = int(-1)  # typed: a literal compiles the callees once more
        best_size = n + 1
        for s in range(nsub):
            if 0 < sw.size[s] < best_size:
                best_size = sw.size[s]
                u_lab = s
        m = 0
        v = sw.rep[u_lab]
        while True:
            sw.members[m] = v
            m += 1
            v = work[v]
            if v == sw.rep[u_lab]:
                break
        best, a, b = _best_exchange_local(costs, nbr_out, nbr_in, work, sw, big, u_lab, m)
        other = _label(sw, big, b)
        a1 = work[a]
        b1 = work[b]
        work[a] = b1
        sw.pred[b1] = a
        work[b] = a1
        sw.pred[a1] = b
        _touch(sw, a)
        _touch(sw, b)
        _touch(sw, a1)
        _touch(sw, b1)
        for t in range(m):
            _relabel(sw, sw.members[t], other)
        sw.size[other] += sw.size[u_lab]
        sw.size[u_lab] = 0
        total += best
    return total


@njit(cache=True)
def local_child(sp, s_a, cost_a, ew, nchosen, best):
    """The offspring of the AB-cycles ``ew.chosen[:nchosen]`` applied to A (``ew.work`` is
    A on entry and on exit, see :func:`prepare_local`); when it is cheaper than ``best``
    it goes into ``ew.child``. Returns the smaller of ``best`` and its cost."""
    costs = sp.costs
    sw = ew.seg
    work = ew.work
    p_b = ew.pB
    delta = 0.0
    k = int(0)  # typed, not a literal: numba compiles a callee once per literal
    for q in range(nchosen):
        c = ew.chosen[q]
        for t in range(ew.cyc_ptr[c], ew.cyc_ptr[c + 1]):
            u = ew.cyc_nodes[t]
            v = s_a[u]
            w = p_b[v]
            work[w] = v
            sw.pred[v] = w
            _touch(sw, w)
            _touch(sw, v)
            sw.cpos[k] = sw.pos_a[u]
            k += 1
            delta += costs[w, v] - costs[u, v]
    # merging the subtours seldom gains: an E-set that does not beat the best offspring
    # before merging is dropped unmerged (the merges are most of an offspring's cost)
    if cost_a + delta < best:
        sw.cpos[:k].sort()
        nsub = _rings(work, sw, k)
        if nsub > 1:
            delta += _merge_local(costs, sp.nbr_out, sp.nbr_in, work, sw, nsub)
    if cost_a + delta < best:
        best = cost_a + delta
        ew.child[:] = work
    for t in range(sw.counts[0]):
        x = sw.touched[t]
        work[x] = s_a[x]
        sw.pred[x] = sw.pred_a[x]
    for t in range(sw.counts[1]):
        sw.label[sw.labelled[t]] = -1
    sw.counts[0] = 0
    sw.counts[1] = 0
    return best


__all__ = ["LOCAL_ABOVE", "SegWork", "local_child", "prepare_local"]
