"""Compiled kernels of the genetic algorithm (private to solvers/ga.py).

Individuals are successor arrays (``succ[v]`` = node after v). The crossover is
edge assembly (EAX) for directed tours (after Nagata & Soler's EAX for the ATSP):

* AB-cycles alternate an arc of parent A, taken forwards, and an arc of parent B,
  taken backwards. For directed tours they are unique: from node u, A's arc goes
  to ``sA[u]`` and B's arc into that node comes from ``pB[sA[u]]``, so the
  AB-cycles are exactly the non-trivial cycles of the permutation
  ``pi(u) = pB[sA[u]]`` (fixed points are arcs shared by both parents).
* Applying an E-set (one or more AB-cycles) to A replaces A's arcs ``u -> sA[u]``
  by B's arcs ``pi(u) -> sA[u]``; every node keeps one successor and one
  predecessor, so the result is a set of directed subtours.
* Subtours are merged, smallest first, by the cheapest 2-arc exchange
  ``(a -> a1), (b -> b1)  ->  (a -> b1), (b -> a1)`` with another subtour,
  searched over neighbour lists (reversal-free, so exact on asymmetric costs).

Offspring are improved by the shared local search (or-opt + or-3opt, plus 2-opt
on symmetric costs) or by the variable-depth search of :mod:`_lk_kernels`
(:func:`lk_improve_succ`), started only at the nodes whose arcs changed. On symmetric
costs B is first turned to whichever direction shares more arcs with A (a tour
and its reverse are the same tour, but directed EAX would see no common arc).

Workspaces: the kernels take typed NamedTuples of arrays (numba passes them as
structs, so a field costs what a separate argument did): :class:`Population` (members
and costs), :class:`Memetic` (which search improves a tour and what it reads: the
local search's :class:`~covtsp.solvers._local_search.SearchSpace`, lk's
:class:`~covtsp.solvers._lk_kernels.ChainSpace`) with its :class:`MemeticWork`, and
:class:`EaxWork` / :class:`SubtourWork` for the crossover and the patching. One run
allocates each once (``Work.empty(n)``); every Memetic has the same numba type whichever
search it selects, so the kernels compile once for both.

Note for developers: numba's on-disk cache (``cache=True``) is keyed on each
function's own file, so after editing ``_local_search.py``, ``_lk_kernels.py`` or
``_eax_kernels.py`` delete the cached ``_ga_kernels*.nbi/.nbc`` files in
``solvers/__pycache__`` (installed copies never change, so users are not affected).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from covtsp.solvers._eax_kernels import LOCAL_ABOVE, SegWork, local_child, prepare_local
from covtsp.solvers._lk2_kernels import Lk2Work, lk2_run
from covtsp.solvers._lk_kernels import ChainSpace, ChainWork, lk_run
from covtsp.solvers._local_search import (
    SearchSpace,
    SearchWork,
    fill_pos,
    fill_prefix,
    local_search,
    queue_nodes,
    rand_float,
    rand_int,
)


@njit(cache=True)
def succ_cost(costs: np.ndarray, succ: np.ndarray) -> float:
    s = 0.0
    for v in range(succ.shape[0]):
        s += costs[v, succ[v]]
    return s


@njit(cache=True)
def succ_to_tour(succ: np.ndarray, tour: np.ndarray, start: int) -> None:
    v = start
    for k in range(succ.shape[0]):
        tour[k] = v
        v = succ[v]


@njit(cache=True)
def tour_to_succ(tour: np.ndarray, succ: np.ndarray) -> None:
    n = tour.shape[0]
    for k in range(n):
        succ[tour[k]] = tour[(k + 1) % n]


@njit(cache=True)
def random_nn_tour(
    costs: np.ndarray,
    nbr_out: np.ndarray,
    state: np.ndarray,
    greed: int,
    tour: np.ndarray,
    visited: np.ndarray,
) -> None:
    """Randomised nearest neighbour: from a random node, step to one of the ``greed``
    cheapest unvisited successors in the neighbour list (uniformly), or to the
    cheapest unvisited node when the list is exhausted."""
    n = costs.shape[0]
    k = nbr_out.shape[1]
    visited[:] = False
    v = rand_int(state, n)
    cand = np.empty(max(greed, 1), dtype=np.int64)
    for step in range(n):
        tour[step] = v
        visited[v] = True
        if step == n - 1:
            break
        m = 0
        for t in range(k):
            w = nbr_out[v, t]
            if not visited[w]:
                cand[m] = w
                m += 1
                if m >= greed:
                    break
        if m > 0:
            v = cand[rand_int(state, m)]
        else:
            best = -1
            bc = np.inf
            for w in range(n):
                if not visited[w] and costs[v, w] < bc:
                    bc = costs[v, w]
                    best = w
            v = best


@njit(cache=True)
def ab_cycles(
    sA: np.ndarray,
    sB: np.ndarray,
    pB: np.ndarray,
    mark: np.ndarray,
    cyc_nodes: np.ndarray,
    cyc_ptr: np.ndarray,
) -> int:
    """Decompose A xor B into AB-cycles (cycles of pi(u) = pB[sA[u]]); returns their number.

    Cycle c holds the nodes ``cyc_nodes[cyc_ptr[c]:cyc_ptr[c + 1]]`` (the u's, whose A
    arc leaves them) in cycle order.
    """
    n = sA.shape[0]
    for v in range(n):
        pB[sB[v]] = v
    mark[:] = False
    m = 0
    c = 0
    cyc_ptr[0] = 0
    for u0 in range(n):
        if mark[u0] or pB[sA[u0]] == u0:
            continue
        u = u0
        while not mark[u]:
            mark[u] = True
            cyc_nodes[m] = u
            m += 1
            u = pB[sA[u]]
        c += 1
        cyc_ptr[c] = m
    return c


class SubtourWork(NamedTuple):
    """Work arrays of subtour merging (each of length n)."""

    #: predecessor of every node
    pred: np.ndarray
    #: subtour of every node; size and first node of every subtour
    label: np.ndarray
    size: np.ndarray
    rep: np.ndarray
    #: the nodes of the subtour being merged
    members: np.ndarray

    @classmethod
    def empty(cls, n: int) -> SubtourWork:
        """Zeroed work arrays for ``n`` nodes."""
        a = np.zeros((5, n), dtype=np.int64)
        return cls(a[0], a[1], a[2], a[3], a[4])


class EaxWork(NamedTuple):
    """Work arrays of the EAX crossover on tours of n nodes."""

    #: predecessors in parent B
    pB: np.ndarray
    #: the offspring being built, and the best one so far (successor arrays)
    work: np.ndarray
    child: np.ndarray
    #: AB-cycle c holds ``cyc_nodes[cyc_ptr[c]:cyc_ptr[c + 1]]`` (cyc_ptr: n + 1)
    cyc_nodes: np.ndarray
    cyc_ptr: np.ndarray
    #: the AB-cycles of the E-set, a random order of all cycles
    chosen: np.ndarray
    order: np.ndarray
    #: bool: node is on an AB-cycle already found
    mark: np.ndarray
    sub: SubtourWork
    #: the offspring built locally above LOCAL_ABOVE nodes (:mod:`_eax_kernels`)
    seg: SegWork

    @classmethod
    def empty(cls, n: int) -> EaxWork:
        """Zeroed work arrays for tours of ``n`` nodes."""
        a = np.zeros((6, n), dtype=np.int64)
        ptr = np.zeros(n + 1, dtype=np.int64)
        mark = np.zeros(n, dtype=np.bool_)
        seg = SegWork.empty(n if n > LOCAL_ABOVE else 1)
        return cls(a[0], a[1], a[2], a[3], ptr, a[4], a[5], mark, SubtourWork.empty(n), seg)


class Memetic(NamedTuple):
    """The memetic step: the search that takes a tour to a local optimum, and what it reads."""

    #: the variable-depth search (``chain``) instead of or-opt / 2-opt (``search``)
    use_lk: bool
    search: SearchSpace
    #: the lk search (a one-node stand-in when ``use_lk`` is False)
    chain: ChainSpace
    #: first-step breadths of the lk search
    breadth1: int
    breadth2: int
    #: after lk, the or-opt / 2-opt search ``search`` too (symmetric costs: lk never reverses)
    polish: bool
    #: symmetric costs: the 2-opt based Lin-Kernighan chains of :mod:`_lk2_kernels` on
    #: ``chain.cand`` (up to ``lk2_depth`` steps) in place of the reversal-free lk
    lk2: bool
    lk2_depth: int
    #: the steps of those chains: 2 the 2-opt steps only, 3 the sequential 3-opt steps too
    lk2_moves: int = 3


class MemeticWork(NamedTuple):
    """Work arrays of the memetic step on tours of n nodes (the two searches share
    the position array and the work queue)."""

    #: the tour (position -> node) the search runs on
    tour: np.ndarray
    #: the nodes the search starts at (2 n + 2)
    seeds: np.ndarray
    search: SearchWork
    chain: ChainWork
    #: the lk search's gain accumulator and chain depth
    gain: np.ndarray
    info: np.ndarray
    #: the symmetric Lin-Kernighan chains' state
    lk2: Lk2Work

    @classmethod
    def empty(cls, n: int, max_depth: int, lk2_depth: int = 1, k: int = 1) -> MemeticWork:
        """Zeroed work arrays for tours of ``n`` nodes (lk chains of ``max_depth`` steps,
        symmetric chains of ``lk2_depth`` steps over ``k`` candidates)."""
        s = SearchWork.empty(n)
        c = ChainWork.empty(n, max_depth)
        chain = c._replace(pos=s.pos, queue=s.queue, inq=s.inq, qs=s.qs, buf=s.buf)
        return cls(
            np.zeros(n, dtype=np.int64),
            np.zeros(2 * n + 2, dtype=np.int64),
            s,
            chain,
            np.zeros(1),
            np.zeros(1, dtype=np.int64),
            Lk2Work.empty(lk2_depth, k),
        )


class Population(NamedTuple):
    """The GA's population: one successor array per member and its cost."""

    succ: np.ndarray
    cost: np.ndarray


@njit(cache=True)
def _flipped_exchanges(costs, nbr, succ, sub: SubtourWork, u_lab, a, best):
    """Symmetric costs: the cheapest exchange ``(a, a1), (b, b1) -> (a, b), (a1, b1)`` with
    ``a1 = succ[a]`` of the subtour ``u_lab`` and ``(b, b1)`` an arc outside it, the new edge
    at ``a`` or at ``a1`` among its neighbours (the subtour is then walked backwards); returns
    ``(delta, b)`` if cheaper than ``best``, else ``(best, -1)``."""
    label = sub.label
    pred = sub.pred
    a1 = succ[a]
    caa1 = costs[a, a1]
    bb = -1
    for s in range(nbr.shape[1]):
        b = nbr[a, s]
        if label[b] != u_lab:
            b1 = succ[b]
            d = costs[a, b] + costs[a1, b1] - caa1 - costs[b, b1]
            if d < best:
                best = d
                bb = b
        b1 = nbr[a1, s]
        if label[b1] != u_lab:
            b = pred[b1]
            d = costs[a, b] + costs[a1, b1] - caa1 - costs[b, b1]
            if d < best:
                best = d
                bb = b
    return best, bb


@njit(cache=True)
def _best_exchange(costs, nbr_out, nbr_in, succ, sub: SubtourWork, u_lab, m, sym):
    """The cheapest 2-arc exchange ``(a -> a1), (b -> b1) -> (a -> b1), (b -> a1)`` of the
    subtour ``u_lab`` (its nodes ``sub.members[:m]``) with another subtour, and on symmetric
    costs (``sym``) also ``-> (a, b), (a1, b1)`` (:func:`_flipped_exchanges`); returns
    ``(delta, a, b, flipped)``."""
    n = succ.shape[0]
    k = nbr_out.shape[1]
    label = sub.label
    pred = sub.pred
    members = sub.members
    best = np.inf
    ba = -1
    bb = -1
    flip = False
    for t in range(m):
        a = members[t]
        a1 = succ[a]
        caa1 = costs[a, a1]
        for s in range(k):
            b1 = nbr_out[a, s]
            if label[b1] == u_lab:
                continue
            b = pred[b1]
            d = costs[a, b1] + costs[b, a1] - caa1 - costs[b, b1]
            if d < best:
                best = d
                ba = a
                bb = b
                flip = False
        for s in range(nbr_in.shape[1]):
            b = nbr_in[a1, s]
            if label[b] == u_lab:
                continue
            b1 = succ[b]
            d = costs[a, b1] + costs[b, a1] - caa1 - costs[b, b1]
            if d < best:
                best = d
                ba = a
                bb = b
                flip = False
        if sym:
            best, b = _flipped_exchanges(costs, nbr_out, succ, sub, u_lab, a, best)
            if b >= 0:
                ba = a
                bb = b
                flip = True
    if ba < 0:  # every listed neighbour is inside: scan all outside nodes
        for t in range(m):
            a = members[t]
            a1 = succ[a]
            for b in range(n):
                if label[b] == u_lab:
                    continue
                b1 = succ[b]
                d = costs[a, b1] + costs[b, a1] - costs[a, a1] - costs[b, b1]
                if d < best:
                    best = d
                    ba = a
                    bb = b
    return best, ba, bb, flip


@njit(cache=True)
def _merge_subtours(costs, nbr_out, nbr_in, succ, sub: SubtourWork, nsub, sym):
    """Join the subtours of ``succ`` (labelled in ``sub``) into one tour, smallest first
    (``sym``: symmetric costs, a subtour may be joined walked backwards); returns the cost
    change."""
    n = succ.shape[0]
    label = sub.label
    size = sub.size
    pred = sub.pred
    members = sub.members
    rep = sub.rep
    total = 0.0
    alive = nsub
    while alive > 1:
        # smallest live subtour
        u_lab = int(-1)  # typed, not a literal: numba compiles a callee once per literal
        best_size = n + 1
        for s in range(nsub):
            if size[s] > 0 and size[s] < best_size:
                best_size = size[s]
                u_lab = s
        m = 0
        v = rep[u_lab]
        while True:
            members[m] = v
            m += 1
            v = succ[v]
            if v == rep[u_lab]:
                break
        best, a, b, flip = _best_exchange(costs, nbr_out, nbr_in, succ, sub, u_lab, m, sym)
        if flip:
            # walk the subtour backwards: then its arc a1 -> a is exchanged with b -> b1,
            # giving (a1, b1) and (b, a)
            a = succ[a]
            for t in range(m):
                v = members[t]
                w = succ[v]
                succ[v] = pred[v]
                pred[v] = w
        a1 = succ[a]
        b1 = succ[b]
        succ[a] = b1
        pred[b1] = a
        succ[b] = a1
        pred[a1] = b
        other = label[b]
        for t in range(m):
            label[members[t]] = other
        size[other] += size[u_lab]
        size[u_lab] = 0
        total += best
        alive -= 1
    return total


@njit(cache=True)
def _label_cycles(succ, sub: SubtourWork):
    """Label the cycles of the successor array ``succ``: ``sub.label[v]`` = its cycle's
    number, ``sub.size[c]`` / ``sub.rep[c]`` = cycle c's length and first node; returns
    the cycle count."""
    label = sub.label
    size = sub.size
    rep = sub.rep
    label[:] = -1
    nsub = 0
    for v0 in range(succ.shape[0]):
        if label[v0] >= 0:
            continue
        v = v0
        cnt = 0
        while label[v] < 0:
            label[v] = nsub
            cnt += 1
            v = succ[v]
        size[nsub] = cnt
        rep[nsub] = v0
        nsub += 1
    return nsub


@njit(cache=True)
def patch_cycles(costs, succ, nbr_out, nbr_in, sub: SubtourWork, sym=False):
    """Join the cycles of the successor array ``succ`` (a cycle cover, e.g. the optimal
    assignment) into one tour in place, by the cheapest 2-arc exchanges, smallest cycle
    first (Karp's patching; ``sym``: symmetric costs, a cycle may also be joined walked
    backwards); returns the cost change."""
    n = succ.shape[0]
    for v in range(n):
        sub.pred[succ[v]] = v
    nsub = _label_cycles(succ, sub)
    if nsub > 1:
        return _merge_subtours(costs, nbr_out, nbr_in, succ, sub, nsub, bool(sym))
    return 0.0


@njit(cache=True)
def _child_from_eset(sp: SearchSpace, sA, ew: EaxWork, nchosen):
    """Apply the AB-cycles ``ew.chosen[:nchosen]`` to A (copied into ``ew.work``), merge
    the subtours, and return the cost change relative to A."""
    costs = sp.costs
    work = ew.work
    chosen = ew.chosen
    cyc_ptr = ew.cyc_ptr
    cyc_nodes = ew.cyc_nodes
    pB = ew.pB
    pred = ew.sub.pred
    n = sA.shape[0]
    for v in range(n):
        work[v] = sA[v]
    delta = 0.0
    for q in range(nchosen):
        c = chosen[q]
        for t in range(cyc_ptr[c], cyc_ptr[c + 1]):
            u = cyc_nodes[t]
            v = sA[u]
            w = pB[v]
            work[w] = v
            delta += costs[w, v] - costs[u, v]
    for v in range(n):
        pred[work[v]] = v
    # label subtours; every subtour holds a changed arc, but an O(n) sweep is simplest
    nsub = _label_cycles(work, ew.sub)
    if nsub > 1:
        delta += _merge_subtours(costs, sp.nbr_out, sp.nbr_in, work, ew.sub, nsub, sp.sym)
    return delta


@njit(cache=True)
def _shuffled_cycles(ew: EaxWork, ncyc, state):
    """``ew.order[:ncyc]``: a random order of the AB-cycles."""
    order = ew.order
    for c in range(ncyc):
        order[c] = c
    for c in range(ncyc - 1, 0, -1):
        j = rand_int(state, c + 1)
        t = order[c]
        order[c] = order[j]
        order[j] = t


@njit(cache=True)
def eax_crossover(sp: SearchSpace, sA, costA, sB, n_children, state, ew: EaxWork):
    """Best of up to ``n_children`` EAX offspring of (A, B); returns its cost (inf if none).

    E-sets: each AB-cycle alone (in random order), then random unions of AB-cycles
    (each in with probability 1/2) while the child budget lasts and there are at
    least two cycles. ``ew.child`` receives the best offspring's successor array.
    """
    ncyc = ab_cycles(sA, sB, ew.pB, ew.mark, ew.cyc_nodes, ew.cyc_ptr)
    if ncyc == 0:
        return np.inf
    one = int(1)  # typed, not a literal: a literal 1 would compile the callees apart
    _shuffled_cycles(ew, ncyc, state)
    chosen = ew.chosen
    best = np.inf
    made = 0
    local = sA.shape[0] > LOCAL_ABOVE  # offspring in time proportional to the change
    if local and ncyc > 1:
        prepare_local(sA, ew.work, ew.seg)
    for q in range(ncyc):
        if made >= n_children:
            break
        if ncyc == 1:
            break  # the only E-set turns A into B: nothing new
        chosen[0] = ew.order[q]
        made += 1
        if local:
            best = local_child(sp, sA, costA, ew, one, best)
            continue
        d = _child_from_eset(sp, sA, ew, one)
        if costA + d < best:
            best = costA + d
            ew.child[:] = ew.work
    tries = 0
    while made < n_children and ncyc >= 3 and tries < n_children:
        tries += 1
        m = int(0)
        for c in range(ncyc):
            if rand_float(state) < 0.5:
                chosen[m] = c
                m += 1
        if m < 2 or m >= ncyc:
            continue
        made += 1
        if local:
            best = local_child(sp, sA, costA, ew, m, best)
            continue
        d = _child_from_eset(sp, sA, ew, m)
        if costA + d < best:
            best = costA + d
            ew.child[:] = ew.work
    return best


@njit(cache=True)
def _start_at_changes(succ, parent, full, w: MemeticWork):
    """Put ``succ`` into the search's tour and position arrays and queue the nodes whose
    arcs differ from ``parent`` (every node when ``full``)."""
    n = succ.shape[0]
    tour = w.tour
    seeds = w.seeds
    succ_to_tour(succ, tour, int(0))
    fill_pos(tour, w.search.pos)
    m = 0
    for v in range(n):
        if full or succ[v] != parent[v]:
            seeds[m] = v
            m += 1
            u = succ[v]
            if not full and succ[u] == parent[u]:
                seeds[m] = u
                m += 1
    queue_nodes(seeds[:m], w.search.queue, w.search.inq, w.search.qs)


@njit(cache=True)
def improve_succ(sp: SearchSpace, succ, parent, full, w: MemeticWork):
    """Local search on the tour ``succ`` (in place), started at the nodes whose arcs
    differ from ``parent`` (or at every node when ``full``); returns its cost."""
    _start_at_changes(succ, parent, full, w)
    if not sp.sym:
        fill_prefix(sp.costs, w.tour, w.search.F, w.search.G)
    local_search(sp, w.tour, w.search, int(1 << 40))
    tour_to_succ(w.tour, succ)
    return succ_cost(sp.costs, succ)


@njit(cache=True)
def lk_improve_succ(m: Memetic, succ, parent, full, w: MemeticWork):
    """The variable-depth search of :mod:`_lk_kernels` on ``succ`` (in place), started at
    the nodes whose arcs differ from ``parent`` (or at every node when ``full``);
    returns its cost."""
    _start_at_changes(succ, parent, full, w)
    if m.lk2:
        ch = m.chain
        lk2_run(
            ch.costs,
            ch.cand,
            w.tour,
            w.search,
            w.lk2,
            m.lk2_depth,
            m.breadth1,
            m.breadth2,
            ch.eps,
            m.lk2_moves,
        )
    else:
        lk_run(m.chain, w.tour, w.chain, m.breadth1, m.breadth2, int(1 << 40), w.gain, w.info)
    tour_to_succ(w.tour, succ)
    return succ_cost(m.chain.costs, succ)


@njit(cache=True)
def memetic_step(m: Memetic, succ, parent, full, w: MemeticWork):
    """Take ``succ`` to a local optimum in place (the lk search when ``m.use_lk``, then the
    or-opt / 2-opt search when ``m.polish``; else that search alone), started at the arcs
    that differ from ``parent``; returns its cost."""
    if m.use_lk:
        cost = lk_improve_succ(m, succ, parent, full, w)
        if not m.polish:
            return cost
    return improve_succ(m.search, succ, parent, full, w)


@njit(cache=True)
def double_bridge(succ: np.ndarray, state: np.ndarray, tour: np.ndarray) -> None:
    """Random double bridge (the reversal-free 4-opt kick) applied to ``succ`` in place."""
    n = succ.shape[0]
    if n < 8:
        return
    succ_to_tour(succ, tour, int(0))
    # three distinct cut points 1 <= p1 < p2 < p3 <= n-1: A B C D -> A C B D
    p1 = 1 + rand_int(state, n - 3)
    p2 = p1 + 1 + rand_int(state, n - p1 - 2)
    p3 = p2 + 1 + rand_int(state, n - p2 - 1)
    a_end = tour[p1 - 1]
    b_start = tour[p1]
    b_end = tour[p2 - 1]
    c_start = tour[p2]
    c_end = tour[p3 - 1]
    d_start = tour[p3 % n]
    succ[a_end] = c_start
    succ[c_end] = b_start
    succ[b_end] = d_start


@njit(cache=True)
def pairing(state: np.ndarray, P: int) -> np.ndarray:
    """A random permutation r of the population: generation pairs are (r[i], r[i+1])."""
    r = np.arange(P)
    for i in range(P - 1, 0, -1):
        j = rand_int(state, i + 1)
        t = r[i]
        r[i] = r[j]
        r[j] = t
    return r


@njit(cache=True)
def _facing(pop, a, b, flipped):
    """Member ``b``, or ``b`` read backwards (written into ``flipped``) when that shares
    more arcs with member ``a``: a symmetric tour read backwards is the same tour, but
    directed EAX would see no shared arc."""
    n = pop.shape[1]
    same = 0
    back = 0
    for v in range(n):
        w = pop[b, v]
        flipped[w] = v
        if pop[a, v] == w:
            same += 1
    for v in range(n):
        if pop[a, v] == flipped[v]:
            back += 1
    if back > same:
        return flipped
    return pop[b]


@njit(cache=True)
def generation(
    pop: Population, r, first, last, n_children, use_ls, m: Memetic, state, ew: EaxWork, mw: MemeticWork
):
    """Pairs ``first .. last-1`` of one generation of Nagata's alternation: for the
    permutation r, A = pop[r[i]] and B = pop[r[i+1]] produce offspring; the best
    one, after the memetic step (when ``use_ls``), replaces A when it is strictly
    cheaper. The best member can only be replaced by a cheaper tour (elitism). Returns
    the replacements. (A generation is cut into pair ranges so the driver can check
    the clock.)"""
    P = pop.succ.shape[0]
    n = pop.succ.shape[1]
    sp = m.search
    replaced = 0
    flipped = np.empty(n, dtype=np.int64)
    for i in range(first, last):
        a = r[i]
        b = r[(i + 1) % P]
        sb = _facing(pop.succ, a, b, flipped) if sp.sym else pop.succ[b]
        cc = eax_crossover(sp, pop.succ[a], pop.cost[a], sb, n_children, state, ew)
        if cc == np.inf:
            continue
        if use_ls:
            cc = memetic_step(m, ew.child, pop.succ[a], bool(False), mw)
        else:
            cc = succ_cost(sp.costs, ew.child)
        if cc < pop.cost[a] - sp.eps:
            pop.succ[a, :] = ew.child
            pop.cost[a] = cc
            replaced += 1
    return replaced


@njit(cache=True)
def mutate_population(pop: Population, keep, m: Memetic, state, mw: MemeticWork, old):
    """Double-bridge kick + memetic step on every member except ``keep`` (the elite);
    the kicked tours are accepted whatever their cost, to restore diversity. ``old``
    is scratch (n)."""
    P = pop.succ.shape[0]
    for i in range(P):
        if i == keep:
            continue
        old[:] = pop.succ[i]
        double_bridge(pop.succ[i], state, mw.tour)
        pop.cost[i] = memetic_step(m, pop.succ[i], old, bool(False), mw)
