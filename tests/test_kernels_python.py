"""Every numba kernel file run as plain Python (``NUMBA_DISABLE_JIT=1``, in one subprocess, so that
coverage traces the kernels' source) against the compiled kernels on the same inputs, and the
compiled results against independent references (brute force, scipy, numpy formulas).

The cases live in tests/kernel_cases.py. Python and numba read the same source with different
integer and float rules (numpy scalars wrap at their dtype's width and promote differently;
numba widens to int64): every case's results must agree value by value (floats to 1e-9
relative, for the last-bit differences of sums and libm), so such a divergence fails here.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.kernel_cases import CASES, SOLVES, run_all

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def python_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """Every case run once as plain Python, in one subprocess (coverage's subprocess
    patch measures it like the CLI subprocesses)."""
    out = tmp_path_factory.mktemp("kernels") / "python.json"
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    proc = subprocess.run(
        [sys.executable, "-m", "tests.kernel_cases", str(out)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(out.read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def compiled_run() -> dict[str, Any]:
    return run_all(list(CASES))


def same(py: Any, jit: Any, where: str = "") -> None:
    """``py`` equals ``jit`` exactly, except floats (1e-9 relative, 1e-12 absolute)."""
    if isinstance(jit, dict):
        assert isinstance(py, dict) and py.keys() == jit.keys(), where
        for k in jit:
            same(py[k], jit[k], f"{where}.{k}")
    elif isinstance(jit, list):
        assert isinstance(py, list) and len(py) == len(jit), f"{where}: {py!r} != {jit!r}"
        for i, (a, b) in enumerate(zip(py, jit, strict=True)):
            same(a, b, f"{where}[{i}]")
    elif isinstance(jit, float) and not isinstance(py, bool) and isinstance(py, (int, float)):
        assert math.isclose(py, jit, rel_tol=1e-9, abs_tol=1e-12), f"{where}: python {py!r}, compiled {jit!r}"
    else:
        assert type(py) is type(jit) and py == jit, f"{where}: python {py!r}, compiled {jit!r}"


@pytest.mark.parametrize("name", list(CASES))
def test_python_reading_equals_compiled(
    name: str, python_run: dict[str, Any], compiled_run: dict[str, Any]
) -> None:
    jit, py = compiled_run[name], python_run[name]
    assert "error" not in jit, jit.get("error")
    assert "error" not in py, py.get("error")
    same(py, jit, name)


# ------------------------------------------------------------------ references for the compiled results


def brute_tour(c: np.ndarray) -> float:
    n = c.shape[0]
    best = math.inf
    for perm in itertools.permutations(range(1, n)):
        t = (0, *perm)
        best = min(best, sum(c[t[i], t[(i + 1) % n]] for i in range(n)))
    return best


def cycle_cost(c: np.ndarray, tour: list[int]) -> float:
    return float(sum(c[tour[i], tour[(i + 1) % len(tour)]] for i in range(len(tour))))


def test_tsplib_text_kernels_match_python_parsing(compiled_run: dict[str, Any]) -> None:
    r = compiled_run["tsplib_text"]
    # the plain texts, read by int(): counts and values (and -0 keeps its sign)
    first = b"0 1 -2 +3\n 45 678\t9012 -0\r\n123456789012345\n".split()
    assert r["counts"][0] == len(first)
    assert r["parsed"][0][1] == [float(int(t)) for t in first]
    assert r["parsed"][0][2][-2] == -1.0
    assert r["parsed"][1][1] == [7.0, 8.0, 9.0]
    assert r["counts"][2:6] == [-1] * 4 and [p[0] for p in r["parsed"][2:6]] == [-1] * 4
    assert r["counts"][6] == 0 and r["too_many"] == -2
    assert r["integral"] == [True, False, False, False, False]
    m = [[0, 12, -305], [7, 0, 2**52]]
    assert r["text"] == "".join(" ".join(str(v) for v in row) + "\n" for row in m)


def test_tsplib_metric_kernel_matches_the_formulas(compiled_run: dict[str, Any]) -> None:
    r = compiled_run["tsplib_metrics"]
    x, y = np.array(r["x"]), np.array(r["y"])
    dx, dy = x[:, None] - x[None, :], y[:, None] - y[None, :]
    d = np.sqrt(dx**2 + dy**2)
    att = np.sqrt((dx**2 + dy**2) / 10.0)
    t = np.floor(att + 0.5)
    want = {
        "EUC_2D": np.floor(d + 0.5),
        "CEIL_2D": np.ceil(d),
        "MAN_2D": np.floor(np.abs(dx) + np.abs(dy) + 0.5),
        "MAX_2D": np.floor(np.maximum(np.abs(dx), np.abs(dy)) + 0.5),
        "ATT": np.where(t < att, t + 1.0, t),
    }
    for name, m in want.items():
        np.testing.assert_array_equal(np.array(r[name]), m, err_msg=name)


def test_held_karp_kernels_against_brute_force(compiled_run: dict[str, Any]) -> None:
    r = compiled_run["held_karp_dense"]
    c = np.array(r["costs"])
    n = c.shape[0]
    off = c[~np.eye(n, dtype=bool)]
    assert r["scan"][0] == np.abs(off).max() and r["scan"][1] == 0.0 and r["scan"][2] > 0.0
    for i, row in enumerate(r["nbr"]):  # the 3 cheapest other nodes, sorted
        assert i not in row and sorted(c[i, row]) == list(c[i, row])
        assert c[i, row[-1]] <= min(c[i, j] for j in range(n) if j != i and j not in row)
    assert sorted(r["nn"]) == list(range(n)) and r["nn"][0] == 2
    moves, tour, length = r["two_opt"]
    assert sorted(tour) == list(range(n)) and length == cycle_cost(c, tour)
    assert length <= cycle_cost(c, r["nn"]) and moves >= 0
    # the 1-tree without penalties: an MST of nodes 1..n-1 plus node 0's two cheapest edges
    from scipy.sparse.csgraph import minimum_spanning_tree

    mst = minimum_spanning_tree(c[1:, 1:]).sum()
    assert r["trees"]["zero"]["length"] == pytest.approx(mst + sum(sorted(c[0, 1:])[:2]))
    assert sum(r["trees"]["pi"]["deg"]) == 2 * n
    opt = brute_tour(c)
    value, iters, _cut, pi = r["ascent"]
    assert value <= opt and iters > 0
    # the reported value is w(pi) of its penalties (less the float margin, rounded up)
    pen = c + np.add.outer(pi, pi)
    mst_pi = minimum_spanning_tree(np.where(np.eye(n - 1, dtype=bool), 0, pen[1:, 1:] - pen.min() + 1)).sum()
    w = mst_pi + (pen.min() - 1) * (n - 2) + sum(sorted(pen[0, 1:])[:2]) - 2 * sum(pi)
    assert value <= math.ceil(w - 1e-9) and value >= w - 1.0


def test_point_kernels_are_the_matrix_kernels_on_the_readers_matrix(compiled_run: dict[str, Any]) -> None:
    """one_tree_xy, nn_tour_xy, two_opt_xy and pair_costs_xy compute their costs from the
    coordinates; on every metric they give what the matrix kernels give on metric_rows'
    matrix (the same tree, length and tours), so a bound from the points is one on the file."""
    for kind, r in compiled_run["held_karp_points"].items():
        (l_mat, deg_mat, par_mat), (l_xy, deg_xy, par_xy) = r["trees"]
        assert l_mat == l_xy and deg_mat == deg_xy and par_mat == par_xy, kind
        assert sum(deg_xy) == 2 * len(deg_xy)  # a 1-tree: n edges
        assert r["tours"][0] == r["tours"][1] and r["moves"][0] == r["moves"][1], kind
        assert sorted(r["tours"][1]) == list(range(len(r["costs"])))
        assert r["pairs"][0] == r["pairs"][1], kind


def test_sparse_one_tree_on_the_complete_graph_is_the_dense_one(compiled_run: dict[str, Any]) -> None:
    from covtsp import _held_karp_kernels as k

    r = compiled_run["held_karp_sparse"]
    c, pi = np.array(r["costs"]), np.array(r["pi"])
    n = c.shape[0]
    deg = np.zeros(n, dtype=np.int64)
    dense = k.one_tree(c, pi, deg, np.empty(n), np.empty(n, dtype=np.int64))
    assert r["complete"][0] == pytest.approx(dense) and r["complete"][1] == deg.tolist()
    done, p_best, state = r["ascent"]
    assert done > 0 and state[0] <= brute_tour(c) + 1e-9  # the thin graph's best w stays below the optimum


def brute_arborescence(c: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Minimum 1-arborescence rooted at 0 by enumeration (n <= 6)."""
    n = c.shape[0]
    w = c + a[:, None] + b[None, :]
    best = math.inf
    for pred in itertools.product(range(n), repeat=n - 1):
        p = (0, *pred)
        if any(p[y] == y for y in range(1, n)):
            continue
        ok = True
        for y in range(1, n):
            seen, v = set(), y
            while v != 0 and ok:
                if v in seen:
                    ok = False
                seen.add(v)
                v = p[v]
        if ok:
            best = min(best, sum(w[p[y], y] for y in range(1, n)))
    return best + min(w[x, 0] for x in range(1, n))


def test_arborescence_kernel_against_enumeration(compiled_run: dict[str, Any]) -> None:
    r = compiled_run["arborescence_dense"]
    for key in ("n5s7",):
        e = r[key]
        c, a, b = (np.array(e[f]) for f in ("costs", "a", "b"))
        assert e["length"] == pytest.approx(brute_arborescence(c, a, b))
    for key in ("n5s7", "n8s8", "n8s9"):  # pred is a 1-arborescence of that length
        e = r[key]
        c, a, b = (np.array(e[f]) for f in ("costs", "a", "b"))
        n, pred = c.shape[0], e["pred"]
        for y in range(1, n):
            v, hops = y, 0
            while v != 0:
                v, hops = pred[v], hops + 1
                assert hops < n
        assert e["length"] == pytest.approx(sum(c[pred[y], y] + a[pred[y]] + b[y] for y in range(n)))
    asc = r["ascent"]
    c = np.array(asc["costs"])
    from covtsp.assignment import solve_assignment

    assert solve_assignment(c).value - 1e-9 <= asc["value"] <= brute_tour(c)


def test_sparse_arborescence_on_all_arcs_is_the_dense_one(compiled_run: dict[str, Any]) -> None:
    r = compiled_run["arborescence_sparse"]
    n = len(r["a"])
    full = r[f"k{n - 1}"]
    assert full["tails"] and len(full["tails"]) == n * (n - 1)
    assert full["length"] == pytest.approx(r["dense"])
    thin = r["k3"]
    assert thin["length"] >= r["dense"] - 1e-9  # fewer arcs: never cheaper
    assert all(0 in thin["tails"][thin["ptr"][y] : thin["ptr"][y + 1]] for y in range(1, n))
    assert full["too_small"] == "nan" or full["pred"]  # no room to contract: NaN, the caller grows the pools
    assert thin["ascent"][0] > 0


def test_assignment_against_scipy(compiled_run: dict[str, Any]) -> None:
    from scipy.optimize import linear_sum_assignment

    r = compiled_run["assignment"]
    for name in ("real", "ties", "negative", "forbidden"):
        e = r[name]
        c = np.array([[math.inf if v == "inf" else v for v in row] for row in e["costs"]], dtype=float)
        n = c.shape[0]
        big = np.where(np.isfinite(c), c, 1e9)
        np.fill_diagonal(big, 1e9)
        rows, cols = linear_sum_assignment(big)
        assert e["value"] == pytest.approx(big[rows, cols].sum()), name
        assert sorted(e["cols"]) == list(range(n)) and all(e["cols"][i] != i for i in range(n))
        u, v = np.array(e["u"]), np.array(e["v"])
        allowed = np.isfinite(c) & ~np.eye(n, dtype=bool)
        assert np.all((c - u[:, None] - v[None, :])[allowed] >= -1e-9), name  # dual feasible
        assert u.sum() + v.sum() == pytest.approx(e["value"]), name  # and optimal
    assert "column" in r["no_column"]["error"] and "perfect matching" in r["no_matching"]["error"]


def test_leg_kernel_against_the_numpy_simulation(compiled_run: dict[str, Any]) -> None:
    from covtsp.planning.costs import simulate_leg, start_headings
    from covtsp.slam.scenario import PAPER

    r = compiled_run["leg_costs"]
    nodes, means, blocks = (np.array(r[f]) for f in ("nodes", "means", "blocks"))
    H = start_headings(nodes, 0.4)
    for name, sc in (("wide", PAPER.replace(observe_every=3)), ("narrow", PAPER.replace(fov=1.5, r_max=2.0))):
        t = r[name]
        for i, j in [(0, 1), (1, 2), (2, 0)]:
            leg = simulate_leg(nodes[i], H[i, j], nodes[j], sc, means, blocks)
            assert t["steps"][i][j] == leg.steps and t["reached"][i][j] == leg.reached
            assert t["arrival"][i][j] == pytest.approx(leg.arrival, rel=1e-8)
            assert t["integrated"][i][j] == pytest.approx(leg.integrated, rel=1e-8)
            assert t["growth"][i][j] == pytest.approx(leg.growth, rel=1e-8)
            np.testing.assert_allclose(t["covariance"][i][j], leg.P, rtol=1e-8, atol=1e-18)


def test_ekf_kernels_against_numpy(compiled_run: dict[str, Any]) -> None:
    r = compiled_run["ekf"]
    pose, P = np.array(r["pose"]), np.array(r["P3"])
    A = B = 0.0
    for i, (h, (v, w), s) in enumerate(zip(r["dt"], r["u"], r["scale"], strict=True)):
        if h > 0:
            co, si = math.cos(pose[2]), math.sin(pose[2])
            F = np.array([[1, 0, -v * h * si], [0, 1, v * h * co], [0, 0, 1.0]])
            G = h * np.array([[co, 0], [si, 0], [0, 1.0]])
            P = F @ P @ F.T + G @ np.diag([0.01, 0.02]) @ G.T * s
            A, B = A - v * h * si, B + v * h * co
            th = (pose[2] + w * h + math.pi) % (2 * math.pi) - math.pi
            pose = np.array([pose[0] + v * h * co, pose[1] + v * h * si, th])
        np.testing.assert_allclose(r["trace"][i], [*pose, P[0, 0], P[1, 1], P[2, 2]], rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(r["AB"], [A, B], rtol=1e-10)
    np.testing.assert_allclose(r["P3_after"], P, rtol=1e-10, atol=1e-14)
    inp = r["update_in"]
    x, P, slots, R = np.array(inp["x"]), np.array(inp["P"]), inp["slots"], np.array(inp["R"])
    n = x.size
    for name, z in (("both", np.array(inp["z"])), ("gated", np.array(inp["z_far"]))):
        Hs, nus, nis = [], [], []
        for a, s in enumerate(slots):
            c = 3 + 2 * s
            dx, dy = x[c] - x[0], x[c + 1] - x[1]
            q = dx * dx + dy * dy
            H = np.zeros((2, n))
            H[0, [0, 1, c, c + 1]] = np.array([-dx, -dy, dx, dy]) / math.sqrt(q)
            H[1, [0, 1, 2, c, c + 1]] = [dy / q, -dx / q, -1.0, -dy / q, dx / q]
            nu = np.array(
                [
                    z[a, 0] - math.sqrt(q),
                    (z[a, 1] - math.atan2(dy, dx) + x[2] + math.pi) % (2 * math.pi) - math.pi,
                ]
            )
            S = H @ P @ H.T + R
            nis.append(float(nu @ np.linalg.solve(S, nu)))
            Hs.append(H)
            nus.append(nu)
        e = r[name]
        np.testing.assert_allclose(e["nis"], nis, rtol=1e-8)
        keep = [a for a in range(len(slots)) if nis[a] <= 9.21]
        assert e["ok"] == [a in keep for a in range(len(slots))] and e["done"] is True
        assert keep == ([0, 1] if name == "both" else [0])
        H = np.vstack([Hs[a] for a in keep])
        nu = np.concatenate([nus[a] for a in keep])
        S = H @ P @ H.T + np.kron(np.eye(len(keep)), R)
        K = P @ H.T @ np.linalg.inv(S)
        x1 = x + K @ nu
        x1[2] = (x1[2] + math.pi) % (2 * math.pi) - math.pi
        np.testing.assert_allclose(e["x"], x1, rtol=1e-8, atol=1e-12)
        np.testing.assert_allclose(e["P"], P - K @ S @ K.T, rtol=1e-7, atol=1e-12)
    assert r["indefinite"]["done"] is False and r["indefinite"]["x"] == inp["x"]


@pytest.mark.parametrize("name", [row[0] for row in SOLVES])
def test_solver_kernels_give_a_tour_no_better_than_the_optimum(
    name: str, compiled_run: dict[str, Any]
) -> None:
    r = compiled_run[name]
    c = np.array(r["costs"])
    assert sorted(r["tour"]) == list(range(c.shape[0]))
    assert r["cost"] == pytest.approx(cycle_cost(c, r["tour"]))
    assert r["cost"] >= brute_tour(c) - 1e-9


def test_local_search_helpers(compiled_run: dict[str, Any]) -> None:
    r = compiled_run["local_search_kernels"]
    c = np.array(r["costs"])
    t = [3, 1, 4, 0, 5, 7, 2, 6]
    assert [r["pos"][v] for v in t] == list(range(8))
    fw = [0.0] + list(itertools.accumulate(c[t[k], t[(k + 1) % 8]] for k in range(8)))
    bw = [0.0] + list(itertools.accumulate(c[t[(k + 1) % 8], t[k]] for k in range(8)))
    np.testing.assert_allclose(r["F"], fw)
    np.testing.assert_allclose(r["G"], bw)
    # xorshift64* in Python integers
    x, draws = 0x9E3779B97F4A7C15, []
    mask = (1 << 64) - 1
    for _ in range(4):
        x ^= x >> 12
        x ^= (x << 25) & mask
        x ^= x >> 27
        draws.append(str((x * 2685821657736338717) & mask))
    assert r["draws"] == draws
    assert all(0 <= i < 7 for i in r["ints"]) and all(0.0 <= f < 1.0 for f in r["floats"])
    tour, _moves, _early = r["search"]
    assert sorted(tour) == list(range(8)) and cycle_cost(c, tour) <= cycle_cost(c, t)


def test_matrix_checks_against_numpy(compiled_run: dict[str, Any]) -> None:
    r = compiled_run["matrix_checks"]
    for name, rows in r["mats"].items():
        m = np.array(rows, dtype=float)
        finite = bool(np.isfinite(m).all())
        want = float(np.abs(m).max()) if finite else math.inf
        got = r["largest"][name]
        assert (got == "inf") if not finite else got == want, name
        assert r["symmetric"][name] == [bool(np.array_equal(m, m.T))] * 4, name
        assert r["integral"][name] == (finite and bool(np.array_equal(m, np.round(m)))), name
    assert r["symmetric"]["sym"] == [True] * 4 and r["symmetric"]["asym"] == [False] * 4
    assert r["integral"]["sym"] and not r["integral"]["frac"] and not r["integral"]["nan"]


def test_neighbour_lists_are_a_sort_by_cost_then_id(compiled_run: dict[str, Any]) -> None:
    r = compiled_run["neighbour_lists"]
    c, u, v = np.array(r["costs"]), np.array(r["u"]), np.array(r["v"])
    n = c.shape[0]
    for kk in (1, 3, 9):
        lists = r[str(kk)]
        for i in range(n):
            others = [j for j in range(n) if j != i]
            assert lists["succ"][i] == sorted(others, key=lambda j: (c[i, j], j))[:kk]
            assert lists["pred"][i] == sorted(others, key=lambda j: (c[j, i], j))[:kk]
            assert lists["red"][i] == sorted(others, key=lambda j: ((c[i, j] - u[i]) - v[j], j))[:kk]


def test_alpha_candidates_are_ranked_and_nonnegative(compiled_run: dict[str, Any]) -> None:
    r = compiled_run["alpha_candidates"]
    c = np.array(r["costs"])
    for kk in ("3", "9"):
        cand, alpha, by_cost = r[kk]["cand"], np.array(r[kk]["alpha"]), r[kk]["by_cost"]
        for i, row in enumerate(cand):
            assert i not in row and len(set(row)) == len(row) == int(kk)
            assert sorted(by_cost[i], key=lambda j: (c[i, j], j)) == by_cost[i] and set(by_cost[i]) == set(
                row
            )
        assert (alpha >= -1e-9).all() and (np.diff(alpha, axis=1) >= -1e-9).all()
