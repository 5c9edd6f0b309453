"""Big TSPLIB files through the command line: wall time, bound quality and peak memory (issue 17).

Each command runs as a fresh ``covtsp`` process (what a user types), ``--repeats``
times; printed are the medians of the wall time, of the peak resident memory of the
child (``ru_maxrss`` from ``os.wait4``) and, for ``solve``, of the bound as a share of
the optimum in the directory's ``OPTIMA.csv``. The targets of issue 17:

* ``covtsp solve FILE --solver greedy``: fnl4461 <= 5 s wall, usa13509 <= 20 s, with
  the bound >= 0.98 x optimum (fnl4461) and >= 0.95 x optimum (usa13509) under the
  default bound budget (the smaller of 10 % of the limit and 5 s);
* ``covtsp info FILE`` on any TSPLIB file up to 20,000 nodes <= 10 s;
* peak memory of ``covtsp solve`` <= 2.5 x the cost matrix (``--solvers``).

Files that are not in ``--tsplib`` are skipped (the big ones are benchmark-only copies,
never committed). Run it under the benchmark lock, alone::

    flock /tmp/covtsp-bench.lock python benchmarks/bench_big.py --tsplib /work/notes/tsplib-extra

Further files for ``info`` (e.g. a seeded 20,000-node coordinate file and an explicit
matrix made in /tmp): ``--info-files PATH,PATH``.

Peak memory per solver at a short limit (the lock is not needed for memory)::

    python benchmarks/bench_big.py --tsplib DIR --files usa13509 --no-info \\
        --solvers greedy,two-opt,or-opt,ga,lk,greedy-edge,ortools --time-limit 10 --repeats 1
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

#: (file stem, wall-time target of solve greedy, bound share target), per issue 17
SOLVE_TARGETS = {"fnl4461": (5.0, 0.98), "usa13509": (20.0, 0.95)}
INFO_TARGET_S = 10.0
MEMORY_TARGET = 2.5  # x the cost matrix


@dataclass(frozen=True)
class Run:
    wall: float
    rss_bytes: int
    code: int
    out: str


def run(argv: list[str]) -> Run:
    """One child process: its wall time, peak RSS and output (stdout)."""
    with tempfile.TemporaryFile() as out:
        t0 = time.perf_counter()
        proc = subprocess.Popen(argv, stdout=out, stderr=subprocess.DEVNULL)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        text = out.read().decode("utf-8", errors="replace")
    return Run(wall, int(usage.ru_maxrss) * 1024, proc.returncode, text)


def covtsp_command() -> list[str]:
    exe = shutil.which("covtsp")
    return [exe] if exe else [sys.executable, "-m", "covtsp"]


def optima(directory: Path) -> dict[str, float]:
    """``name -> optimum`` from the directory's OPTIMA.csv (columns ``name`` and ``optimum``)."""
    path = directory / "OPTIMA.csv"
    if not path.is_file():
        return {}
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    found = {}
    for row in rows:
        try:
            found[row["name"].strip()] = float(row["optimum"])
        except (KeyError, TypeError, ValueError):
            continue
    return found


def dimension(path: Path) -> int | None:
    with path.open("rb") as fh:
        head = fh.read(4096).decode("ascii", errors="replace")
    for line in head.splitlines():
        key, _, value = line.partition(":")
        if key.strip().upper() == "DIMENSION":
            try:
                return int(value.strip())
            except ValueError:
                return None
    return None


def _median(values: list[float]) -> float:
    return float(statistics.median(values))


def _runs(walls: list[float]) -> str:
    return "runs " + ", ".join(f"{w:.1f}" for w in walls)


def bench_solve(path: Path, solver: str, args: argparse.Namespace, optimum: float | None) -> None:
    argv = [*covtsp_command(), "solve", str(path), "--solver", solver, "--json"]
    if args.time_limit is not None:
        argv += ["--time-limit", str(args.time_limit)]
    runs = [run(argv) for _ in range(args.repeats)]
    walls = [r.wall for r in runs]
    rss = [r.rss_bytes for r in runs]
    n = dimension(path) or 0
    matrix = 8.0 * n * n
    shares, bound_s, cut = [], [], []
    for r in runs:
        try:
            res = json.loads(r.out)
        except ValueError:
            continue
        if optimum and res.get("lower_bound") is not None:
            shares.append(res["lower_bound"] / optimum)
        if res.get("bound_seconds") is not None:
            bound_s.append(res["bound_seconds"])
        cut.append(bool(res.get("bound_cut_short")))
    ratio = _median(rss) / matrix if matrix else float("nan")
    line = f"solve {path.stem:10s} {solver:12s} wall {_median(walls):7.2f} s ({_runs(walls)})"
    line += f"  peak {_median(rss) / 2**30:5.2f} GiB = {ratio:4.2f} x matrix"
    if shares:
        line += f"  bound {_median(shares):.4f} x opt in {_median(bound_s):.2f} s"
        line += " (cut short)" if any(cut) else ""
    line += f"  exit {','.join(str(r.code) for r in runs)}"
    if solver == "greedy" and path.stem in SOLVE_TARGETS and args.time_limit is None:
        wall_target, share_target = SOLVE_TARGETS[path.stem]
        ok_wall = _median(walls) <= wall_target
        ok_bound = bool(shares) and _median(shares) >= share_target
        line += f"  [targets: wall <= {wall_target:g} s {'met' if ok_wall else 'MISSED'}, "
        line += f"bound >= {share_target} {'met' if ok_bound else 'MISSED'}]"
    elif n >= 5000:  # below, the interpreter (numba, scipy: ~0.2 GB) outweighs the matrix
        ok = _median(rss) <= MEMORY_TARGET * matrix
        line += f"  [memory <= {MEMORY_TARGET} x {'met' if ok else 'MISSED'}]"
    print(line, flush=True)


def bench_info(path: Path, args: argparse.Namespace, optimum: float | None) -> None:
    runs = [run([*covtsp_command(), "info", str(path), "--json"]) for _ in range(args.repeats)]
    walls = [r.wall for r in runs]
    ok = _median(walls) <= INFO_TARGET_S
    peak = _median([r.rss_bytes for r in runs]) / 2**30
    line = f"info  {path.stem:10s} wall {_median(walls):7.2f} s ({_runs(walls)})  peak {peak:5.2f} GiB"
    bounds = []
    for r in runs:
        try:
            bounds.append(float(json.loads(r.out)["lower_bound"]))
        except (ValueError, KeyError, TypeError):
            continue
    if bounds and optimum:
        line += f"  bound {_median(bounds) / optimum:.4f} x opt"
    elif bounds:
        line += f"  bound {_median(bounds):.10g}"
    line += f"  exit {','.join(str(r.code) for r in runs)}"
    line += f"  [target <= {INFO_TARGET_S:g} s {'met' if ok else 'MISSED'}]"
    print(line, flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--tsplib", type=Path, default=Path("../shared/tsplib"), help="directory of the files"
    )
    parser.add_argument(
        "--files", default="fnl4461,usa13509", help="comma-separated stems (default: %(default)s)"
    )
    parser.add_argument(
        "--solvers", default="greedy", help="comma-separated solvers for solve (default: greedy)"
    )
    parser.add_argument(
        "--time-limit", type=float, default=None, help="solve --time-limit (default: none given)"
    )
    parser.add_argument(
        "--repeats", type=int, default=3, help="runs per command; medians printed (default: 3)"
    )
    parser.add_argument("--no-info", action="store_true", help="skip covtsp info")
    parser.add_argument("--info-max-n", type=int, default=20000, help="info on every file up to this n")
    parser.add_argument(
        "--info-files", default="", help="comma-separated paths of further files to time info on"
    )
    args = parser.parse_args(argv)
    best = optima(args.tsplib)
    stamp = time.strftime("%Y-%m-%d %H:%M:%S")
    print(f"# {stamp}, load average {os.getloadavg()[0]:.1f}, medians of {args.repeats}")
    for stem in [s for s in args.files.split(",") if s]:
        path = args.tsplib / f"{stem}.tsp"
        if not path.is_file():
            print(f"solve {stem}: skipped ({path} not present)")
            continue
        for solver in [s for s in args.solvers.split(",") if s]:
            bench_solve(path, solver, args, best.get(stem))
    if not args.no_info:
        paths = sorted(args.tsplib.glob("*.tsp")) + sorted(args.tsplib.glob("*.atsp"))
        paths += [Path(p) for p in args.info_files.split(",") if p]
        for path in paths:
            n = dimension(path)
            if n is not None and n <= args.info_max_n:
                bench_info(path, args, best.get(path.stem))
    print(f"# done, load average {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
