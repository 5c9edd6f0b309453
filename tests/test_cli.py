"""The CLI end to end: `covtsp solve/solvers/info`, JSON contract, exit codes.

Costs are checked against an independent reader written here (FULL_MATRIX and
EUC_2D, the kinds in ../shared/tsplib), not against covtsp's own parser.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar, Literal

import numpy as np
import pytest

import covtsp
from covtsp import registry
from covtsp.cli import main
from covtsp.errors import ParameterError
from covtsp.solver import Capabilities
from covtsp.textvalues import params_from_text
from tests.shared_data import tsplib_files

JSON_KEYS = {
    "instance",
    "n",
    "solver",
    "seed",
    "params",
    "status",
    "stop_reason",
    "cost",
    "lower_bound",
    "bound_gap",
    "bound_kind",
    "bound_seconds",
    "bound_cut_short",
    "runtime_s",
    "tour",
}


def independent_matrix(path: Path) -> np.ndarray:
    """A deliberately simple second reader for FULL_MATRIX and EUC_2D files."""
    header: dict[str, str] = {}
    lines = path.read_text().splitlines()
    k = 0
    while k < len(lines) and ":" in lines[k] and not lines[k].strip().endswith("SECTION"):
        key, value = lines[k].split(":", 1)
        header[key.strip()] = value.strip()
        k += 1
    n = int(header["DIMENSION"])
    body = []
    for line in lines[k + 1 :]:
        if line.strip() in {"EOF", "-1"} or line.strip().endswith("SECTION"):
            break
        body.extend(line.split())
    if header["EDGE_WEIGHT_TYPE"] == "EXPLICIT":
        assert header["EDGE_WEIGHT_FORMAT"] == "FULL_MATRIX"
        return np.array([float(x) for x in body[: n * n]]).reshape(n, n)
    assert header["EDGE_WEIGHT_TYPE"] == "EUC_2D"
    xy = np.array([float(x) for x in body]).reshape(n, 3)[:, 1:]
    c = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            c[i, j] = int(math.sqrt((xy[i, 0] - xy[j, 0]) ** 2 + (xy[i, 1] - xy[j, 1]) ** 2) + 0.5)
    return c


def closed_cost(c: np.ndarray, tour: list[int]) -> float:
    return float(sum(c[tour[k], tour[(k + 1) % len(tour)]] for k in range(len(tour))))


def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse's own usage errors
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


def write_full_matrix(path: Path, c: np.ndarray, per_line: int = 7) -> None:
    n = c.shape[0]
    nums = [f"{int(v):>6}" for v in c.ravel()]
    rows = [" ".join(nums[k : k + per_line]) for k in range(0, len(nums), per_line)]
    path.write_text(
        f"NAME: {path.stem}\nTYPE: ATSP\nDIMENSION: {n}\nEDGE_WEIGHT_TYPE: EXPLICIT\n"
        "EDGE_WEIGHT_FORMAT: FULL_MATRIX\nEDGE_WEIGHT_SECTION\n" + "\n".join(rows) + "\nEOF\n"
    )


def write_euc2d(path: Path, xy: np.ndarray) -> None:
    lines = [f"{k + 1} {x:.1f} {y:.1f}" for k, (x, y) in enumerate(xy)]
    path.write_text(
        f"NAME : {path.stem}\nTYPE : TSP\nDIMENSION : {len(xy)}\nEDGE_WEIGHT_TYPE : EUC_2D\n"
        "NODE_COORD_SECTION\n" + "\n".join(lines) + "\nEOF\n"
    )


@pytest.fixture(scope="module")
def own_files(tmp_path_factory) -> list[Path]:
    """Files of the same kinds as ../shared/tsplib, made here from fixed seeds."""
    d = tmp_path_factory.mktemp("own")
    rng = np.random.default_rng(20261213)
    files = []
    for n in (5, 23, 61, 14):
        c = rng.integers(0, 1000, (n, n))
        np.fill_diagonal(c, 9999999)
        write_full_matrix(d / f"rand{n}.atsp", c)
        files.append(d / f"rand{n}.atsp")
    for n in (7, 40):
        write_euc2d(d / f"cities{n}.tsp", rng.uniform(0, 1000, (n, 2)).round(1))
        files.append(d / f"cities{n}.tsp")
    return files


@pytest.mark.parametrize("path", tsplib_files(), ids=lambda p: p.name)
@pytest.mark.parametrize("seed", [0, 7])
def test_greedy_json_cost_matches_independent_recomputation(capsys, path, seed):
    # seed 0 under the default bound (Held-Karp, 5 s at most), seed 7 under the assignment bound
    # (the Held-Karp ascent twice on each file was a quarter of this file's time)
    bound = [] if seed == 0 else ["--bound", "assignment"]
    argv = ["solve", str(path), "--solver", "greedy", "--json", "--seed", str(seed), *bound]
    code, out, err = run_cli(capsys, *argv)
    assert code == 0, err
    result = json.loads(out)
    assert JSON_KEYS <= result.keys()
    c = independent_matrix(path)
    tour = result["tour"]
    assert sorted(tour) == list(range(c.shape[0])) and tour[0] == 0
    assert result["cost"] == closed_cost(c, tour)
    assert result["seed"] == seed and result["status"] in {"feasible", "optimal"}
    assert result["lower_bound"] <= result["cost"]


def test_own_files_of_the_same_kinds(capsys, own_files):
    for path in own_files:
        for solver in ("greedy", "held-karp"):
            code, out, err = run_cli(capsys, "solve", str(path), "--solver", solver, "--json", "--seed", "3")
            result = json.loads(out) if out else None
            c = independent_matrix(path)
            if solver == "held-karp" and c.shape[0] > 13:
                assert code == 1 and result["status"] == "error" and "n <= 13" in result["message"]
                continue
            assert code == 0, err
            assert result["cost"] == closed_cost(c, result["tour"])
            if solver == "held-karp":
                assert result["status"] == "optimal" and result["lower_bound"] == result["cost"]


def test_human_summary_and_tour_out(capsys, own_files, tmp_path):
    out_tour = tmp_path / "t.tour"
    code, out, _ = run_cli(
        capsys, "solve", str(own_files[0]), "--solver", "held-karp", "--tour-out", str(out_tour)
    )
    assert code == 0
    assert "status    optimal" in out and "cost" in out
    text = out_tour.read_text()
    assert "TOUR_SECTION" in text
    ids = [int(t) for t in text.split("TOUR_SECTION")[1].split() if t.lstrip("-").isdigit()]
    assert ids[-1] == -1 and sorted(ids[:-1]) == [1, 2, 3, 4, 5]


def test_open_path_and_end_node(capsys, own_files):
    path = own_files[0]  # 5 nodes
    c = independent_matrix(path)
    code, out, _ = run_cli(capsys, "solve", str(path), "--solver", "held-karp", "--end-node", "3", "--json")
    r = json.loads(out)
    assert code == 0 and r["tour"][0] == 0 and r["tour"][-1] == 3 and r["end_node"] == 3
    assert r["cost"] == sum(c[a, b] for a, b in zip(r["tour"][:-1], r["tour"][1:], strict=True))
    code, out, _ = run_cli(capsys, "solve", str(path), "--solver", "held-karp", "--open-path", "--json")
    r = json.loads(out)
    assert (
        code == 0
        and r["open_path"]
        and r["cost"] == sum(c[a, b] for a, b in zip(r["tour"][:-1], r["tour"][1:], strict=True))
    )


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["--solver", "no-such-solver"], "unknown solver"),
        (["--param", "nope=1"], "has no parameter nope"),
        (["--param", "novalue"], "KEY=VALUE"),
        (["--seed", "-4"], "non-negative"),
        (["--time-limit", "-1"], "positive"),
        (["--max-iterations", "101"], "without a time limit"),
        (["--solver", "two-opt", "--param", "neighbours=abc"], "parameter neighbours expects int, got 'abc'"),
        (["--solver", "two-opt", "--param", "neighbours=\u0661\u0662"], "parameter neighbours expects int"),
        (["--solver", "two-opt", "--param", "neighbours=0"], "neighbours must be >= 1"),
        (["--solver", "two-opt", "--param", "strategy=worst"], "must be one of 'first', 'best'"),
        (["--solver", "held-karp", "--param", "force=maybe"], "parameter force expects a boolean"),
        (["--time-limit", "abc"], "argument --time-limit: expected a number, got 'abc'"),
        (["--time-limit", "1_0"], "argument --time-limit: expected a number, got '1_0'"),
        (["--time-limit", "nan"], "time limit must be a positive, finite number"),
        (["--seed", "\u0661"], "argument --seed: expected an integer (ASCII digits), got '\u0661'"),
        (["--max-iterations", "1e3"], "argument --max-iterations: expected an integer (ASCII digits)"),
        (["--end-node", "two"], "argument --end-node: expected an integer (ASCII digits), got 'two'"),
        (["--param", "=1"], "--param expects KEY=VALUE, got '=1'"),
        (["--param", "k=1", "--param", "k=2"], "--param k given twice with different values: '1', then '2'"),
        (["--solver", "two-opt", "--param", "neighbours=1e400"], "parameter neighbours expects int"),
        (["--end-node", "99"], "out of range"),
        (["--bound", "exact"], "invalid choice: 'exact'"),
        (["--bound-time", "0"], "bound time must be a positive"),
        (["--bound-time", "-2"], "bound time must be a positive"),
        (["--bound-time", "nan"], "bound time must be a positive"),
        (["--bound-time", "1e300"], "at most 1e+07"),
        (["--bound-time", "soon"], "argument --bound-time: expected a number, got 'soon'"),
    ],
)
def test_usage_errors_exit_2_without_traceback(capsys, own_files, argv, fragment):
    code, out, err = run_cli(capsys, "solve", str(own_files[0]), *argv)
    assert code == 2 and out == ""
    assert "covtsp: error: " in err
    assert fragment in err and "Traceback" not in err


def test_param_strings_are_coerced_to_the_declared_types(capsys, own_files):
    code, out, _ = run_cli(
        capsys,
        "solve",
        str(own_files[1]),
        "--solver",
        "or-opt",
        "--param",
        "neighbours=4",
        "--param",
        "variant=or-3opt",
        "--json",
    )
    r = json.loads(out)
    assert code == 0 and r["params"]["neighbours"] == 4 and r["params"]["variant"] == "or-3opt"
    # --param force=true means the harness's force for any solver
    code, out, _ = run_cli(capsys, "solve", str(own_files[1]), "--solver", "greedy", "--param", "force=yes")
    assert code == 0 and "status    feasible" in out


@pytest.mark.parametrize("how", [["--force"], ["--param", "force=true"], ["--param", "force=ON"]])
def test_force_runs_a_solver_beyond_its_max_size(capsys, own_files, how):
    fourteen = own_files[3]  # just above held-karp's limit of 13
    code, out, err = run_cli(capsys, "solve", str(fourteen), "--solver", "held-karp", "--json")
    r = json.loads(out)
    assert code == 1 and r["status"] == "error" and r["tour"] == []
    assert "held-karp is limited to n <= 13" in r["message"] and "--force" in r["message"]
    code, out, _ = run_cli(capsys, "solve", str(fourteen), "--solver", "held-karp", *how, "--json")
    r = json.loads(out)
    assert code == 0 and r["params"] == {} and r["status"] == "optimal"
    assert "forced beyond max_size 13" in r["message"]


def test_solvers_listing(capsys):
    code, out, _ = run_cli(capsys, "solvers")
    assert code == 0 and "greedy" in out and "held-karp" in out
    code, out, _ = run_cli(capsys, "solvers", "--json")
    rows = {r["name"]: r for r in json.loads(out)}
    assert rows["held-karp"]["capabilities"]["exact"] is True
    assert rows["held-karp"]["capabilities"]["max_size"] == 13
    assert rows["held-karp"]["capabilities"]["max_size_reason"]
    assert rows["two-opt"]["capabilities"]["uses_initial_tour"] is True
    assert rows["greedy"]["capabilities"]["uses_initial_tour"] is False


def test_info(capsys, own_files):
    code, out, _ = run_cli(capsys, "info", str(own_files[2]), "--json")
    info = json.loads(out)
    assert code == 0 and info["n"] == 61 and info["symmetric"] is False
    from scipy.optimize import linear_sum_assignment

    c = independent_matrix(own_files[2])
    np.fill_diagonal(c, np.inf)
    r, k = linear_sum_assignment(c)
    assert info["assignment_bound"] == c[r, k].sum()
    assert info["lower_bound_kind"] == "assignment" and info["lower_bound"] == info["assignment_bound"]
    assert info["bound_seconds"] >= 0 and info["bound_cut_short"] is False
    code, out, _ = run_cli(capsys, "info", str(own_files[4]))
    assert code == 0 and "symmetric" in out and "yes" in out and "held-karp bound" in out
    code, out, _ = run_cli(capsys, "info", str(own_files[5]), "--json")
    sym = json.loads(out)
    tour = covtsp.solve(covtsp.read(own_files[5]), "two-opt", bound=False)
    assert sym["lower_bound_kind"] == "held-karp" and sym["assignment_bound"] is None
    code, out, _ = run_cli(capsys, "info", str(own_files[5]), "--json", "--bound", "assignment")
    ap = json.loads(out)
    assert ap["lower_bound_kind"] == "assignment" and ap["assignment_bound"] == ap["lower_bound"]
    assert ap["lower_bound"] <= sym["lower_bound"] <= tour.cost + 1e-9
    code, out, _ = run_cli(capsys, "info", str(own_files[5]), "--json", "--bound", "none")
    none = json.loads(out)
    assert none["lower_bound"] is None and none["lower_bound_kind"] is None
    for bad in (["--bound", "exact"], ["--bound-time", "-1"]):
        code, out, err = run_cli(capsys, "info", str(own_files[5]), *bad)
        assert code == 2 and out == "" and "covtsp: error:" in err and "Traceback" not in err


def test_solve_says_which_bound_how_long_and_whether_cut_short(capsys, own_files):
    sym = str(own_files[5])  # 40 cities, symmetric
    code, out, _ = run_cli(capsys, "solve", sym, "--json", "--seed", "1")
    auto = json.loads(out)
    assert code == 0 and auto["bound_kind"] == "held-karp" and auto["bound_seconds"] >= 0
    assert auto["bound_cut_short"] is False
    assert auto["bound_gap"] == pytest.approx((auto["cost"] - auto["lower_bound"]) / abs(auto["lower_bound"]))
    code, out, _ = run_cli(capsys, "solve", sym, "--json", "--seed", "1", "--bound", "assignment")
    ap = json.loads(out)
    assert ap["bound_kind"] == "assignment" and ap["lower_bound"] <= auto["lower_bound"]
    code, out, _ = run_cli(capsys, "solve", sym, "--json", "--seed", "1", "--bound", "none")
    none = json.loads(out)
    assert none["lower_bound"] is None and none["bound_kind"] is None and none["bound_gap"] is None
    assert none["tour"] == auto["tour"]  # the bound never changes greedy's tour
    code, out, _ = run_cli(capsys, "solve", sym, "--seed", "1", "--bound-time", "0.5")
    assert code == 0 and "(held-karp, " in out and "of the bound)" in out


@pytest.mark.parametrize("sub", [[], ["solve"], ["solvers"], ["info"]])
def test_help_everywhere(sub):
    out = subprocess.run([sys.executable, "-m", "covtsp", *sub, "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "usage: covtsp" in out.stdout


def test_no_command_prints_help_and_exits_2():
    out = subprocess.run([sys.executable, "-m", "covtsp"], capture_output=True, text=True)
    assert out.returncode == 2 and "usage" in out.stderr


@dataclass(frozen=True)
class TypedParams:
    count: int = 1
    ratio: float = 0.5
    flag: bool = False
    label: str = "x"
    mode: Literal["a", "b"] = "a"
    limit: int | None = None
    scale: float | None = None


class TypedSolver:
    name: ClassVar[str] = "typed"
    capabilities: ClassVar[Capabilities] = Capabilities()
    Params = TypedParams

    def warmup(self) -> None:
        return None

    def solve(self, ctx):  # type: ignore[no-untyped-def]
        raise AssertionError("not called")


def test_param_text_is_converted_to_the_declared_types():
    raw = {"count": "3", "ratio": "2.5", "flag": "Yes", "label": "7", "mode": "b", "limit": "none"}
    typed = TypedSolver()
    got = params_from_text(typed, raw)
    assert got == {"count": 3, "ratio": 2.5, "flag": True, "label": "7", "mode": "b", "limit": None}
    assert type(got["count"]) is int and type(got["ratio"]) is float
    assert params_from_text(typed, {"limit": "12", "scale": "1e-3", "flag": "off"}) == {
        "limit": 12,
        "scale": 0.001,
        "flag": False,
    }
    with registry.registered("typed", TypedSolver):
        for bad, fragment in [
            ({"count": "1.5"}, "count expects int"),
            ({"count": "1_000"}, "count expects int"),
            ({"count": "\uff11"}, "count expects int"),  # a full-width digit
            ({"ratio": "fast"}, "ratio expects float"),
            ({"flag": "maybe"}, "flag expects a boolean"),
            ({"mode": "c"}, "mode must be one of 'a', 'b'"),
            ({"limit": "lots"}, "limit expects int or None"),
            ({"nope": "1"}, "has no parameter nope"),
        ]:
            with pytest.raises(ParameterError, match=fragment) as err:
                params_from_text(registry.get("typed"), bad)
            assert str(err.value).startswith("--param: ")  # the flag, then the solver and parameter


def test_a_huge_param_value_is_shortened_in_the_message(capsys, own_files):
    code, out, err = run_cli(
        capsys, "solve", str(own_files[0]), "--solver", "two-opt", "--param", "neighbours=" + "x" * 100_000
    )
    assert code == 2 and "parameter neighbours expects int" in err and "(100,000 characters)" in err
    assert len(err) < 500


# every command reads its numeric flags by covtsp.textvalues' rules: ASCII only, the flag named
@pytest.mark.parametrize(
    "argv, flag",
    [
        (["solve", "x.atsp", "--seed"], "--seed"),
        (["solve", "x.atsp", "--end-node"], "--end-node"),
        (["compare", "x.atsp", "--solvers", "greedy", "--jobs"], "--jobs"),
        (["compare", "x.atsp", "--solvers", "greedy", "--seed-list", "1,"], "--seed-list"),
        (["slam", "--log", "d", "--save-state", "s.npz", "--out", "o", "--robot"], "--robot"),
        (["slam", "--log", "d", "--save-state", "s.npz", "--out", "o", "--until"], "--until"),
        (
            ["slam", "--log", "d", "--save-state", "s.npz", "--out", "o", "--save-state-at", "1,"],
            "--save-state-at",
        ),
        (["build-instance", "-o", "x.atsp", "--state"], "--state"),
        (["build-instance", "-o", "x.atsp", "--lambda"], "--lambda"),
        (["plan", "--slam-state", "s.npz", "-o", "d", "--seed"], "--seed"),
        (["simulate", "--state"], "--state"),
        (["pareto", "--generations"], "--generations"),
        (["pareto", "--lambdas", "0,"], "--lambdas"),
        (["repro", "fig6", "--jobs"], "--jobs"),
    ],
)
def test_numeric_flags_refuse_non_ascii_digits_naming_the_flag(capsys, argv, flag):
    arg = argv[-1] + "\u0661" if argv[-1].endswith(",") else "\u0661"
    argv = argv[:-1] + [arg] if argv[-1].endswith(",") else [*argv, arg]
    with pytest.raises(SystemExit) as exc:
        main(argv)
    err = capsys.readouterr().err
    assert exc.value.code == 2 and f"argument {flag}: expected " in err and "'\u0661'" in err
    assert "Traceback" not in err


def test_info_on_a_coordinate_file_answers_without_the_matrix(capsys, tmp_path, monkeypatch):
    """A coordinate file is read without its matrix (tsplib.read_lazy): the same fields as
    the Instance gives, and a 1-tree bound from the points that no tour beats."""
    from covtsp import tsplib

    xy = np.round(np.random.default_rng(41).uniform(0, 1000, (60, 2)), 2)
    lines = [
        "NAME: pts60",
        "TYPE: TSP",
        "DIMENSION: 60",
        "EDGE_WEIGHT_TYPE: EUC_2D",
        "COMMENT : start_node=3",
    ]
    lines += ["NODE_COORD_SECTION", *(f"{i + 1} {x} {y}" for i, (x, y) in enumerate(xy.tolist())), "EOF"]
    path = tmp_path / "pts60.tsp"
    path.write_text("\n".join(lines) + "\n")

    def no_matrix(*_a, **_k):
        raise AssertionError("info built the matrix")

    monkeypatch.setattr(tsplib.reader, "metric_matrix", no_matrix)
    monkeypatch.setattr("covtsp.bounds._DENSE_MAX_N", 10)  # the sparse path: no matrix at all
    code, out, _ = run_cli(capsys, "info", str(path), "--json")
    monkeypatch.undo()
    info = json.loads(out)
    inst = covtsp.read(path)
    assert code == 0 and info["n"] == 60 and info["start"] == inst.start == 2
    assert info["symmetric"] is inst.is_symmetric and info["integral"] is inst.is_integral
    assert info["has_coords"] is True and info["header"] == {
        k: v for k, v in inst.meta.items() if k != "source"
    }
    tour = covtsp.solve(inst, "two-opt", bound=False, seed=1)
    assert info["lower_bound_kind"] == "held-karp" and 0.8 * tour.cost <= info["lower_bound"] <= tour.cost
    code, out, _ = run_cli(capsys, "info", str(path), "--json", "--bound", "none")
    assert code == 0 and json.loads(out)["lower_bound"] is None
