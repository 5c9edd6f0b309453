"""Small calls of every numba kernel file's entry points, run twice by tests/test_kernels_python.py:
compiled in the test process, and as plain Python (``NUMBA_DISABLE_JIT=1``) in a subprocess started
with ``python -m tests.kernel_cases OUT.json``, where coverage traces the kernels' source lines.

Every case is deterministic (seeded, iteration caps, no clock) and returns plain JSON data, so
that the two runs can be compared value by value: a difference in integer width, dtype
promotion or rounding between numba's reading of the source and Python's shows as a mismatch.
The instances are tiny because the Python run is 100-1000x slower than the compiled one.
"""

from __future__ import annotations

import json
import math
import sys
import traceback
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from covtsp.instance import read_only

Case = Callable[[], dict[str, Any]]
CASES: dict[str, Case] = {}


def case(fn: Case) -> Case:
    CASES[fn.__name__] = fn
    return fn


def plain(v: Any) -> Any:
    """``v`` as JSON data (numpy arrays and scalars to lists and Python numbers; NaN/inf as text)."""
    if isinstance(v, dict):
        return {str(k): plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [plain(x) for x in v]
    if isinstance(v, np.ndarray):
        return plain(v.tolist())
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        f = float(v)
        return f if math.isfinite(f) else repr(f)
    return v


def random_costs(n: int, seed: int, *, symmetric: bool, integral: bool = True) -> np.ndarray:
    rng = np.random.default_rng(seed)
    c = rng.integers(1, 100, size=(n, n)).astype(np.float64) if integral else rng.random((n, n)) * 10
    if symmetric:
        c = np.triu(c, 1) + np.triu(c, 1).T
    np.fill_diagonal(c, 0.0)
    return read_only(c)  # as an Instance's matrix reaches the kernels: one compiled signature


def complete_csr(n: int) -> tuple[np.ndarray, np.ndarray]:
    """CSR (row pointers, columns) of the complete graph on ``n`` nodes without loops."""
    indptr = np.arange(0, n * (n - 1) + 1, n - 1, dtype=np.int64)
    adj = np.array([j for i in range(n) for j in range(n) if j != i], dtype=np.int64)
    return indptr, adj


# ---------------------------------------------------------------- covtsp._tsplib_kernels


@case
def tsplib_text() -> dict[str, Any]:
    from covtsp import _tsplib_kernels as k

    texts = [
        b"0 1 -2 +3\n 45 678\t9012 -0\r\n123456789012345\n",
        b"7 8 9",
        b"1.5 2",  # a decimal point: not plain
        b"12a 3",
        b"- 3",
        b"1234567890123456",  # 16 digits
        b"",
    ]
    counts, parsed = [], []
    for t in texts:
        buf = np.frombuffer(t, dtype=np.uint8)
        n = k.count_plain_integers(buf)
        out = np.full(max(n, 0), np.nan)
        got = k.parse_plain_integers(buf, out)
        counts.append(n)
        parsed.append([got, out[: max(got, 0)].tolist(), [math.copysign(1.0, x) for x in out[: max(got, 0)]]])
    small = np.empty(2)
    too_many = k.parse_plain_integers(np.frombuffer(b"1 2 3", dtype=np.uint8), small)
    mats = [
        np.array([[0.0, 12.0, -305.0], [7.0, 0.0, 2.0**52]]),
        np.array([[1.0, 0.5]]),
        np.array([[-0.0, 1.0]]),
        np.array([[2.0**53, 1.0]]),
        np.array([[np.inf, 1.0]]),
    ]
    integral = [k.integral_for_text(m) for m in mats]
    text = bytes(k.format_integer_rows(mats[0])).decode()
    return {"counts": counts, "parsed": parsed, "too_many": too_many, "integral": integral, "text": text}


@case
def tsplib_metrics() -> dict[str, Any]:
    from covtsp import _tsplib_kernels as k

    rng = np.random.default_rng(3)
    x = np.round(rng.uniform(-500, 500, 7), 1)
    y = np.round(rng.uniform(-500, 500, 7), 1)
    out = {}
    for name, kind in (
        ("EUC_2D", k.EUC_2D),
        ("CEIL_2D", k.CEIL_2D),
        ("MAN_2D", k.MAN_2D),
        ("MAX_2D", k.MAX_2D),
        ("ATT", k.ATT),
    ):
        m = np.empty((7, 7))
        k.metric_rows(kind, x, y, m)
        out[name] = m
    return {"x": x, "y": y, **out}


# ---------------------------------------------------------------- covtsp._held_karp_kernels


@case
def held_karp_dense() -> dict[str, Any]:
    from covtsp import _held_karp_kernels as k
    from covtsp.bounds import held_karp_ascent

    c = random_costs(7, 1, symmetric=True)
    nbr = np.empty((7, 3), dtype=np.int64)
    big, frac = k.scan(c, nbr)
    frac_real = k.scan(random_costs(5, 2, symmetric=True, integral=False), np.empty((5, 2), dtype=np.int64))[
        1
    ]
    tour = k.nn_tour_candidates(c, nbr, 2)
    nn = tour.copy()
    moves = k.two_opt(c, tour, nbr, 21)
    pi = np.random.default_rng(4).normal(0.0, 5.0, 7)
    trees = {}
    for name, p in (("zero", np.zeros(7)), ("pi", pi)):
        deg = np.zeros(7, dtype=np.int64)
        parent = np.empty(7, dtype=np.int64)
        length = k.one_tree(c, p, deg, np.empty(7), parent)
        trees[name] = {"length": length, "deg": deg, "parent": parent}
    asc = held_karp_ascent(c, max_iter=300)
    return {
        "costs": c,
        "scan": [big, frac, frac_real],
        "nbr": nbr,
        "nn": nn,
        "two_opt": [moves, tour, k.tour_length(c, tour)],
        "trees": trees,
        "pi": pi,
        "ascent": [asc.value, asc.iterations, asc.cut_short, asc.penalties],
    }


@case
def held_karp_sparse() -> dict[str, Any]:
    from covtsp import _held_karp_kernels as k

    n = 7
    c = random_costs(n, 5, symmetric=True)
    indptr, adj = complete_csr(n)
    src = np.repeat(np.arange(n), np.diff(indptr))
    wt = c[src, adj]
    pi = np.random.default_rng(6).normal(0.0, 5.0, n)
    deg = np.zeros(n, dtype=np.int64)
    length = k.sparse_one_tree(indptr, adj, wt, pi, deg, np.empty(adj.size + 2 * n))
    # the ascent over a thinner graph: each node's 3 cheapest neighbours and a ring
    nbr = np.empty((n, 3), dtype=np.int64)
    k.scan(c, nbr)
    pairs = {(min(i, j), max(i, j)) for i in range(n) for j in [*nbr[i].tolist(), (i + 1) % n]}
    rows = [[j for j in range(n) if (min(i, j), max(i, j)) in pairs and j != i] for i in range(n)]
    ptr = np.cumsum([0] + [len(r) for r in rows]).astype(np.int64)
    thin = np.array([j for r in rows for j in r], dtype=np.int64)
    w2 = c[np.repeat(np.arange(n), np.diff(ptr)), thin]
    tour = k.nn_tour_candidates(c, nbr, 0)
    upper = k.tour_length(c, tour)
    p, p_best = np.zeros(n), np.zeros(n)
    state = np.zeros(4 + n)
    state[0], state[1] = -np.inf, 2.0
    done = k.sparse_ascent(ptr, thin, w2, upper, 300, 20, p, p_best, state)
    return {
        "costs": c,
        "pi": pi,
        "complete": [length, deg],
        "ascent": [done, p_best, state[:4]],
    }


@case
def held_karp_points() -> dict[str, Any]:
    """The ``*_xy`` kernels (costs from coordinates) beside the matrix kernels on the
    reader's matrix of the same points: test_kernels_python checks they agree."""
    from covtsp import _held_karp_kernels as k
    from covtsp import _tsplib_kernels as tk

    n = 8
    rng = np.random.default_rng(12)
    x = np.round(rng.uniform(0, 300, n), 1)
    y = np.round(rng.uniform(0, 300, n), 1)
    pi = rng.normal(0.0, 4.0, n)
    out: dict[str, Any] = {}
    for kind in (tk.EUC_2D, tk.CEIL_2D, tk.MAN_2D, tk.MAX_2D, tk.ATT):
        c = np.empty((n, n))
        tk.metric_rows(kind, x, y, c)
        np.fill_diagonal(c, 0.0)
        c = read_only(c)
        nbr = np.empty((n, 3), dtype=np.int64)
        k.scan(c, nbr)
        trees = []
        for one_tree, args in ((k.one_tree, (c,)), (k.one_tree_xy, (kind, x, y))):
            deg = np.zeros(n, dtype=np.int64)
            parent = np.empty(n, dtype=np.int64)
            trees.append([one_tree(*args, pi, deg, np.empty(n), parent), deg, parent])
        tours = [k.nn_tour_candidates(c, nbr, 1), k.nn_tour_xy(kind, x, y, nbr, 1)]
        moves = [k.two_opt(c, tours[0], nbr, 20), k.two_opt_xy(kind, x, y, tours[1], nbr, 20)]
        a, b = np.arange(n), np.roll(np.arange(n), 3)
        out[str(kind)] = {
            "costs": c,
            "trees": trees,
            "tours": tours,
            "moves": moves,
            "pairs": [c[a, b], k.pair_costs_xy(kind, x, y, a, b)],
        }
    return out


# ---------------------------------------------------------------- covtsp._arborescence_kernels


def _arb(ct: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[float, np.ndarray]:
    from covtsp import _arborescence_kernels as ak

    n = ct.shape[0]
    pred = np.empty(n, dtype=np.int64)
    length = ak.arborescence(ct, a, b, np.empty((n, n)), np.empty((n, n), dtype=np.int32), pred)
    return length, pred


@case
def arborescence_dense() -> dict[str, Any]:
    from covtsp.bounds import atsp_held_karp

    out: dict[str, Any] = {}
    for n, seed in ((5, 7), (8, 8), (8, 9)):
        c = random_costs(n, seed, symmetric=False)
        rng = np.random.default_rng(seed)
        a, b = rng.normal(0, 10, n), rng.normal(0, 10, n)
        length, pred = _arb(read_only(np.ascontiguousarray(c.T)), a, b)
        out[f"n{n}s{seed}"] = {"costs": c, "a": a, "b": b, "length": length, "pred": pred}
    c = random_costs(7, 10, symmetric=False)
    asc = atsp_held_karp(c, max_iter=300)
    out["ascent"] = {
        "costs": c,
        "value": asc.value,
        "iterations": asc.iterations,
        "a": asc.penalties,
        "b": asc.in_penalties,
    }
    return out


@case
def arborescence_sparse() -> dict[str, Any]:
    from covtsp import _arborescence_kernels as ak
    from covtsp import _held_karp_kernels as k

    n = 8
    c = random_costs(n, 11, symmetric=False)
    ct = read_only(np.ascontiguousarray(c.T))
    rng = np.random.default_rng(11)
    a, b = rng.normal(0, 10, n), rng.normal(0, 10, n)
    out: dict[str, Any] = {"costs": c, "a": a, "b": b, "dense": _arb(ct, a, b)[0]}
    for kk in (n - 1, 3):
        ptr, tails = ak.in_candidates(ct, a, kk)
        size = 8 * tails.size
        pools = (np.empty(size, dtype=np.int64), np.empty(size), np.empty(size, dtype=np.int64))
        pred = np.empty(n, dtype=np.int64)
        length = ak.sparse_arborescence(ct, ptr, tails, a, b, *pools, pred)
        # room for the candidate arcs but none for a contraction: NaN, the caller grows the pools
        m = tails.size
        small = (np.empty(m, dtype=np.int64), np.empty(m), np.empty(m, dtype=np.int64))
        too_small = ak.sparse_arborescence(ct, ptr, tails, a, b, *small, np.empty(n, dtype=np.int64))
        nbr = np.empty((n, 3), dtype=np.int64)
        k.scan(c, nbr)
        upper = k.tour_length(c, k.nn_tour_candidates(c, nbr, 0))
        p, p_best = a.copy(), a.copy()
        state = np.zeros(4 + n)
        state[0], state[1] = -np.inf, 2.0
        done = ak.sparse_atsp_ascent(ct, ptr, tails, upper, 200, 40, p, p_best, b, state, pools)
        out[f"k{kk}"] = {
            "ptr": ptr,
            "tails": tails,
            "length": length,
            "pred": pred,
            "too_small": repr(float(too_small)),
            "ascent": [done, p_best, state[:4]],
        }
    return out


# ---------------------------------------------------------------- covtsp.assignment


@case
def assignment() -> dict[str, Any]:
    from covtsp.assignment import solve_assignment

    rng = np.random.default_rng(12)
    mats = {
        "real": rng.random((7, 7)) * 10,
        "ties": rng.integers(0, 3, (9, 9)).astype(np.float64),
        "negative": rng.integers(-50, 50, (6, 6)).astype(np.float64),
    }
    sparse = rng.random((7, 7))
    sparse[rng.random((7, 7)) < 0.5] = np.inf
    for i in range(7):  # a feasible cycle stays allowed
        sparse[i, (i + 1) % 7] = rng.random()
    mats["forbidden"] = sparse
    blocked = np.ones((5, 5))
    blocked[:, 3] = np.inf  # no row may enter column 3
    mats["no_column"] = blocked
    hall = np.full((5, 5), np.inf)
    hall[:, 0] = 1.0
    hall[0, :] = 1.0  # rows 1..4 all need column 0
    mats["no_matching"] = hall
    out: dict[str, Any] = {}
    for name, m in mats.items():
        try:
            r = solve_assignment(m)
            out[name] = {"costs": m, "cols": r.cols, "u": r.u, "v": r.v, "value": r.value}
        except ValueError as e:
            out[name] = {"costs": m, "error": str(e)}
    return out


# ---------------------------------------------------------------- covtsp.planning._cost_kernel


@case
def leg_costs() -> dict[str, Any]:
    from covtsp.planning.costs import leg_table
    from covtsp.slam.scenario import PAPER

    rng = np.random.default_rng(13)
    nodes = np.array([[0.0, 0.0], [1.2, 0.4], [0.3, -0.9]])
    means = rng.uniform(-3, 3, (6, 2))
    A = rng.normal(size=(6, 2, 2)) * 0.1
    blocks = A @ np.transpose(A, (0, 2, 1)) + np.eye(2) * 1e-3
    out: dict[str, Any] = {"nodes": nodes, "means": means, "blocks": blocks}
    for name, sc in (("wide", PAPER.replace(observe_every=3)), ("narrow", PAPER.replace(fov=1.5, r_max=2.0))):
        t = leg_table(nodes, sc, means, blocks, heading=0.4)
        out[name] = {
            f: getattr(t, f)
            for f in ("arrival", "integrated", "growth", "steps", "driven", "reached", "covariance")
        }
    return out


# ---------------------------------------------------------------- covtsp.slam._ekf_kernels


@case
def ekf() -> dict[str, Any]:
    from covtsp.slam._ekf_kernels import gated_update, predict_steps

    rng = np.random.default_rng(14)
    pose = np.array([0.5, -0.2, 3.0])
    A = rng.normal(size=(3, 3)) * 0.1
    P3 = A @ A.T + np.eye(3) * 1e-3
    steps = 6
    u = np.column_stack([rng.uniform(0.2, 1.0, steps), rng.uniform(-1.0, 1.0, steps)])
    dt = np.array([0.1, 0.2, 0.0, 0.15, -1.0, 0.3])
    scale = rng.uniform(0.5, 2.0, steps)
    p1, P1, trace = pose.copy(), P3.copy(), np.empty((steps, 6))
    AB = predict_steps(p1, P1, 0.01, 0.02, u, dt, scale, trace)
    # the stacked update: the robot and 3 landmarks; measurements of landmarks 0 and 2, one far off
    n = 3 + 2 * 3
    x = np.concatenate([pose, rng.uniform(-4, 4, 6)])
    B = rng.normal(size=(n, n)) * 0.2
    P = B @ B.T + np.eye(n) * 1e-2
    slots = np.array([0, 2], dtype=np.int64)
    R = np.diag([0.05**2, 0.02**2])
    z = np.empty((2, 2))
    for a, s in enumerate(slots):
        dx, dy = x[3 + 2 * s] - x[0], x[4 + 2 * s] - x[1]
        z[a] = [math.hypot(dx, dy) + 0.03, math.atan2(dy, dx) - x[2] - 0.01]
    z_far = z.copy()
    z_far[1, 0] += 5.0
    out: dict[str, Any] = {
        "pose": pose,
        "P3": P3,
        "u": u,
        "dt": dt,
        "scale": scale,
        "AB": AB,
        "pose_after": p1,
        "P3_after": P1,
        "trace": trace,
    }
    out["update_in"] = {"x": x, "P": P, "slots": slots, "z": z, "z_far": z_far, "R": R}
    for name, zz in (("both", z), ("gated", z_far)):
        x1, Pu = x.copy(), P.copy()
        ok, nis = np.zeros(2, dtype=np.bool_), np.zeros(2)
        done = gated_update(x1, Pu, slots, zz, R, 9.21, ok, nis)
        out[name] = {"done": done, "x": x1, "P": Pu, "ok": ok, "nis": nis}
    x1, Pbad = x.copy(), -np.eye(n)  # not positive definite: refused, nothing changed
    ok, nis = np.zeros(2, dtype=np.bool_), np.zeros(2)
    out["indefinite"] = {
        "done": gated_update(x1, Pbad, slots, z, np.zeros((2, 2)) - 1.0, 1e9, ok, nis),
        "x": x1,
    }
    return out


@case
def ekf_history() -> dict[str, Any]:
    from covtsp.slam._ekf_kernels import history_stats, pairwise_sum

    rng = np.random.default_rng(15)
    n = 3 + 2 * 140  # 140 landmarks: the tracked sum crosses numpy's 128-element block
    B = rng.normal(size=(n, n)) * 0.1
    P = B @ B.T + np.eye(n) * 1e-3
    x = rng.uniform(-5, 5, n)
    true_pose = x[:3] + rng.normal(size=3) * 0.1
    tracked = np.arange(0, 140, 1, dtype=np.int64)
    return {
        "tracked": history_stats(P, x, true_pose, tracked, True),
        "untracked": history_stats(P, x, true_pose, tracked[:0], False),
        "sums": [pairwise_sum(rng.random(m)) for m in (0, 5, 8, 100, 129, 300, 1000)],
    }


# ---------------------------------------------------------------- the solvers' kernels
# (solvers/_local_search.py, _lk_kernels.py, _ga_kernels.py, greedy_edge.py), through covtsp.solve

#: (case, solver, symmetric, n, params, max_iterations)
SOLVES: list[tuple[str, str, bool, int, dict[str, Any], int | None]] = [
    ("two_opt_sym", "two-opt", True, 9, {}, None),
    ("two_opt_asym", "two-opt", False, 9, {}, None),
    ("or_opt_sym", "or-opt", True, 9, {}, None),
    ("or_opt_asym", "or-opt", False, 9, {}, None),
    ("greedy_edge_sym", "greedy-edge", True, 9, {}, None),
    ("greedy_edge_asym", "greedy-edge", False, 9, {}, None),
    ("greedy_edge_thin", "greedy-edge", False, 9, {"neighbours": 2}, None),
    ("greedy_edge_thin_sym", "greedy-edge", True, 9, {"neighbours": 2}, None),
    ("lk_sym", "lk", True, 9, {"kicks": 3, "kick_segment": 3}, None),
    ("lk_asym", "lk", False, 9, {"kicks": 3, "kick_segment": 3, "start": "patch"}, None),
    (
        "ga_or_opt_sym",
        "ga",
        True,
        9,
        {"population": 4, "children": 4, "memetic": "or-opt", "restart_generations": 2},
        4,
    ),
    (
        "ga_or_opt_asym",
        "ga",
        False,
        9,
        {"population": 4, "children": 4, "memetic": "or-opt", "init": "nn"},
        4,
    ),
    (
        "ga_lk_asym",
        "ga",
        False,
        9,
        {"population": 4, "children": 4, "memetic": "lk", "init": "patch", "restart_generations": 2},
        4,
    ),
    ("ga_lk_sym", "ga", True, 9, {"population": 4, "children": 4, "memetic": "lk", "mutation": True}, 4),
]


def _solve_case(
    solver: str, symmetric: bool, n: int, params: dict[str, Any], iters: int | None
) -> dict[str, Any]:
    from covtsp import Instance, solve

    c = random_costs(n, 20 + n + int(symmetric), symmetric=symmetric)
    r = solve(Instance("kernel-case", c), solver, seed=5, max_iterations=iters, bound="none", params=params)
    return {
        "costs": c,
        "tour": list(r.tour),
        "cost": r.cost,
        "iterations": r.iterations,
        "status": str(r.status),
        "stop": str(r.stop_reason),
    }


def _solve_factory(row: tuple[str, str, bool, int, dict[str, Any], int | None]) -> Case:
    name, solver, symmetric, n, params, iters = row

    def run() -> dict[str, Any]:
        return _solve_case(solver, symmetric, n, params, iters)

    run.__name__ = name
    return run


for _row in SOLVES:
    case(_solve_factory(_row))


@case
def local_search_kernels() -> dict[str, Any]:
    from covtsp.solvers import _local_search as ls

    c = random_costs(8, 30, symmetric=False)
    t = np.array([3, 1, 4, 0, 5, 7, 2, 6], dtype=np.int64)
    pos = np.empty(8, dtype=np.int64)
    ls.fill_pos(t, pos)
    F, G = np.empty(9), np.empty(9)
    ls.fill_prefix(c, t, F, G)
    deltas = [ls.two_opt_delta(c, t, pos, x, y) for x in range(8) for y in range(8) if x != y]
    state = np.array([np.uint64(0x9E3779B97F4A7C15)], dtype=np.uint64)
    draws = [int(ls.rand_u64(state)) for _ in range(4)]
    ints = [ls.rand_int(state, 7) for _ in range(6)]
    floats = [ls.rand_float(state) for _ in range(3)]
    search = ls.LocalSearch(c, 4, ls.TWO_OPT | ls.OR_OPT | ls.OR_3OPT | ls.TWO_OPT_BEST)
    tour, moves, early = search.run(t, max_moves=50)
    return {
        "costs": c,
        "pos": pos,
        "F": F,
        "G": G,
        "deltas": deltas,
        "draws": [str(d) for d in draws],
        "ints": ints,
        "floats": floats,
        "search": [tour, moves, early],
    }


@case
def matrix_checks() -> dict[str, Any]:
    from covtsp import _matrix_kernels as k

    sym = random_costs(9, 40, symmetric=True)
    asym = random_costs(9, 41, symmetric=False)
    frac = sym + 0.5
    bad = sym.copy()
    bad[2, 3] = np.nan
    neg = -asym
    named = {"sym": sym, "asym": asym, "frac": frac, "nan": bad, "neg": neg}
    mats = {name: read_only(m) for name, m in named.items()}
    return {
        "mats": mats,
        "largest": {name: k.largest_abs(m) for name, m in mats.items()},
        "symmetric": {name: [k.is_symmetric(m, t) for t in (1, 2, 4, 16)] for name, m in mats.items()},
        "integral": {name: k.is_integral(m) for name, m in mats.items()},
    }


@case
def neighbour_lists() -> dict[str, Any]:
    from covtsp.solvers import _neighbour_kernels as k

    rng = np.random.default_rng(42)
    c = rng.integers(1, 6, size=(10, 10)).astype(np.float64)  # many ties
    np.fill_diagonal(c, 0.0)
    c = read_only(c)
    u, v = rng.random(10), rng.random(10)
    out: dict[str, Any] = {"costs": c, "u": u, "v": v}
    for kk in (1, 3, 9):
        succ = np.empty((10, kk), dtype=np.int64)
        pred = np.empty((10, kk), dtype=np.int64)
        red = np.empty((10, kk), dtype=np.int64)
        k.cheapest_successors(c, succ)
        k.cheapest_predecessors(c, pred)
        k.cheapest_reduced(c, u, v, red)
        out[str(kk)] = {"succ": succ, "pred": pred, "red": red}
    return out


@case
def alpha_candidates() -> dict[str, Any]:
    from covtsp.solvers import _candidates as k

    c = random_costs(10, 44, symmetric=True)
    pi = np.random.default_rng(45).normal(0.0, 3.0, 10)
    out: dict[str, Any] = {"costs": c}
    for kk, pen in ((3, None), (9, pi)):
        cand, alpha = k.alpha_candidates(c, pen, kk)
        out[str(kk)] = {"cand": cand, "alpha": alpha, "by_cost": k.by_cost(c, cand)}
    return out


@case
def lk2_kernels() -> dict[str, Any]:
    from covtsp.solvers import _ga_kernels as gk
    from covtsp.solvers import _lk2_kernels as k
    from covtsp.solvers import _local_search as ls

    n = 12
    c = random_costs(n, 46, symmetric=True)
    nbr, _ = ls.neighbour_lists(c, 4, symmetric=True)
    out: dict[str, Any] = {"costs": c}
    for depth, b1, b2, moves in ((1, 1, 1, 2), (4, 4, 2, 2), (8, 9, 9, 2), (4, 3, 1, 3), (8, 9, 9, 3)):
        tour = np.random.default_rng(47 + depth).permutation(n).astype(np.int64)
        sw = ls.SearchWork.empty(n)
        ls.fill_pos(tour, sw.pos)
        ls.queue_nodes(tour.copy(), sw.queue, sw.inq, sw.qs)
        w = k.Lk2Work.empty(depth, 4)
        gain = k.lk2_run(c, nbr, tour, sw, w, depth, b1, b2, 1e-9, moves)
        out[f"{depth}/{moves}"] = {"tour": tour, "gain": gain}
    # symmetric subtour merging (cycles joined walked backwards too)
    succ = np.array([1, 2, 0, 4, 5, 6, 3, 8, 9, 10, 11, 7], dtype=np.int64)
    delta = gk.patch_cycles(c, succ, nbr, nbr, gk.SubtourWork.empty(n), True)
    out["merged"] = {"succ": succ, "delta": delta}
    return out


@case
def eax_local() -> dict[str, Any]:
    from covtsp.solvers import _eax_kernels as ek
    from covtsp.solvers import _ga_kernels as gk
    from covtsp.solvers import _local_search as ls

    n = 14
    c = random_costs(n, 46, symmetric=True)
    out, inn = ls.neighbour_lists(c, 1, symmetric=True)  # short lists: some merges scan all nodes
    space = ls.SearchSpace(c, out, inn, ls.TWO_OPT, 3, True, ls.move_eps(c))
    a = np.roll(np.arange(n), -1).astype(np.int64)
    ew = gk.EaxWork.empty(n)._replace(seg=ek.SegWork.empty(n))
    cost_a = gk.succ_cost(c, a)
    out_rows: dict[str, Any] = {"costs": c}
    for seed in (53, 63, 71):
        b = np.zeros(n, dtype=np.int64)
        gk.tour_to_succ(np.random.default_rng(seed).permutation(n).astype(np.int64), b)
        ncyc = gk.ab_cycles(a, b, ew.pB, ew.mark, ew.cyc_nodes, ew.cyc_ptr)
        ek.prepare_local(a, ew.work, ew.seg)
        rows = []
        for q in range(ncyc + (ncyc >= 3)):
            m = 1 if q < ncyc else ncyc - 1  # every cycle alone, then all but the last
            ew.chosen[:m] = [q] if q < ncyc else list(range(m))
            rows.append([ek.local_child(space, a, cost_a, ew, m, np.inf), ew.child.copy()])
        kept = ek.local_child(space, a, cost_a, ew, 1, -np.inf)  # dropped: nothing beats -inf
        out_rows[str(seed)] = {"ncyc": ncyc, "rows": rows, "kept": kept, "work": ew.work.copy()}
    return out_rows


@case
def lk_segment_list() -> dict[str, Any]:
    from covtsp.solvers import _lk_kernels as k
    from covtsp.solvers._local_search import cheapest, fill_pos

    n = 12
    out: dict[str, Any] = {}
    for sym in (True, False):
        c = random_costs(n, 48 + int(sym), symmetric=sym).copy()
        np.fill_diagonal(c, np.inf)
        cand = cheapest(c, 4)
        np.fill_diagonal(c, 0.0)
        c = read_only(c)
        zero = read_only(np.zeros(n))
        sp = k.ChainSpace(c, zero, zero, cand, 1e-9, 5)
        tour = np.random.default_rng(50).permutation(n).astype(np.int64)
        rows = []
        for s in range(n):
            w = k.ChainWork.empty(n, 5)
            fill_pos(tour, w.pos)
            info = np.zeros(1, dtype=np.int64)
            g = k.best_chain(sp, tour, w, s, 3, 2, info, True)
            rows.append([g, int(info[0]), tour.copy()])
        out[str(sym)] = {"costs": c, "rows": rows}
    return out


def run_all(names: list[str]) -> dict[str, Any]:
    """Every case in ``names``: its JSON result, or ``{"error": traceback}``."""
    results: dict[str, Any] = {}
    for name in names:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # numpy scalar wrap-around (xorshift)
                results[name] = plain(CASES[name]())
        except Exception:  # noqa: BLE001 - reported to the test, which fails on it
            results[name] = {"error": traceback.format_exc()}
    return results


def main(argv: list[str]) -> int:
    out, names = argv[0], argv[1:] or list(CASES)
    with open(out, "w", encoding="utf-8") as f:
        json.dump(run_all(names), f)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
