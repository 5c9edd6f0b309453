"""ga against lkh in the same run: ``covtsp compare --jobs 2`` with both side by side.

Instances are TSPLIB files (optima from an OPTIMA.csv beside them) or generated ones,
``family:n:seed`` (:data:`covtsp.generators.FAMILIES`), written as TSPLIB files into a
scratch folder first. Every instance runs ga and lkh with each solver seed; the table has,
per instance, the median cost of each (over the seeds), their ratio ga / lkh (as
``1 + (ga - lkh) / |lkh|``, so that below 1 is cheaper on negative costs too), the gap of
ga's median to the optimum when one is known, and ga's generations (median).

Examples (wrap timed runs in the shared lock)::

    flock /tmp/covtsp-bench.lock python benchmarks/bench_ga_symmetric.py \\
        /work/notes/tsplib-extra/fnl4461.tsp --time-limit 60 --seeds 3
    flock /tmp/covtsp-bench.lock python benchmarks/bench_ga_symmetric.py \\
        tsmat:1000:101 --time-limit 30 --seeds 3
    flock /tmp/covtsp-bench.lock python benchmarks/bench_ga_symmetric.py --families 1000 \\
        --instance-seed 201 --time-limit 30 --seeds 3      # every family, about 17 min
    flock /tmp/covtsp-bench.lock python benchmarks/bench_ga_symmetric.py --families 1000 \\
        --instance-seed 301 --time-limit 30 --seeds 3 --only smat,tsmat   # about 4 min a family
    python benchmarks/bench_ga_symmetric.py --quick        # smoke run: 2 small instances, 2 s
"""

from __future__ import annotations

import argparse
import os
import re
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from covtsp import generators, tsplib

SOLVERS = ("ga", "lkh")


def instance_paths(specs: list[str], scratch: Path) -> list[str]:
    """TSPLIB paths as given; ``family:n:seed`` specs generated into ``scratch``."""
    out = []
    for spec in specs:
        if spec.count(":") == 2 and not Path(spec).exists():
            fam, n, seed = spec.split(":")
            if fam not in generators.FAMILIES:
                raise SystemExit(f"unknown family {fam!r} (one of {', '.join(generators.FAMILIES)})")
            inst = generators.FAMILIES[fam](int(n), int(seed))
            path = scratch / f"{inst.name}.{'tsp' if inst.is_symmetric else 'atsp'}"
            tsplib.write(inst, path)
            out.append(str(path))
        else:
            out.append(spec)
    return out


def run_compare(paths: list[str], db: Path, seeds: int, time_limit: float, jobs: int) -> float:
    """One ``covtsp compare`` over ``paths`` with ga and lkh; returns its wall time."""
    cmd = [
        sys.executable, "-m", "covtsp", "compare", *paths, "--solvers", ",".join(SOLVERS),
        "--seeds", str(seeds), "--time-limit", str(time_limit), "--jobs", str(jobs),
        "--db", str(db), "--quiet",
    ]  # fmt: skip
    t0 = time.perf_counter()
    subprocess.run(cmd, check=False)
    return time.perf_counter() - t0


def table(db: Path) -> list[dict]:
    """Per instance: median costs of ga and lkh, ratio, gap to the optimum, generations."""
    con = sqlite3.connect(db)
    con.row_factory = sqlite3.Row
    query = "SELECT instance, solver, seed, cost, optimum, iterations, message FROM runs"
    rows = con.execute(query).fetchall()
    con.close()
    by: dict[tuple[str, str], list[sqlite3.Row]] = {}
    for r in rows:
        by.setdefault((r["instance"], r["solver"]), []).append(r)
    out = []
    for inst in sorted({r["instance"] for r in rows}):
        line: dict = {"instance": inst}
        for s in SOLVERS:
            costs = [r["cost"] for r in by.get((inst, s), []) if r["cost"] is not None]
            line[s] = statistics.median(costs) if costs else None
            line[f"{s}_runs"] = f"{len(costs)}/{len(by.get((inst, s), []))}"
        ga_runs = by.get((inst, "ga"), [])
        gens = [r["iterations"] for r in ga_runs if r["iterations"] is not None]
        line["generations"] = statistics.median(gens) if gens else None
        opt = next((r["optimum"] for r in ga_runs if r["optimum"] is not None), None)
        line["optimum"] = opt
        ga, lkh = line["ga"], line["lkh"]
        # 1 + (ga - lkh) / |lkh|: below 1 is cheaper than lkh, also on negative costs (shop)
        line["ratio"] = 1 + (ga - lkh) / abs(lkh) if ga is not None and lkh else None
        line["gap_opt"] = (ga / opt - 1) if ga is not None and opt else None
        line["lkh_gap_opt"] = (lkh / opt - 1) if lkh is not None and opt else None
        out.append(line)
    return out


def _f(v: float | None, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def markdown(lines: list[dict]) -> str:
    head = (
        "| instance | ga median | lkh median | ga / lkh | ga vs opt | lkh vs opt | ga gens | runs ga/lkh |\n"
        "|---|---:|---:|---:|---:|---:|---:|---|\n"
    )
    body = ""
    for x in lines:
        gap = "-" if x["gap_opt"] is None else f"{100 * x['gap_opt']:+.2f} %"
        lgap = "-" if x["lkh_gap_opt"] is None else f"{100 * x['lkh_gap_opt']:+.2f} %"
        body += (
            f"| {re.sub(r'[|]', '/', x['instance'])} | {_f(x['ga'], ',.0f')} | {_f(x['lkh'], ',.0f')} | "
            f"{_f(x['ratio'], '.4f')} | {gap} | {lgap} | {_f(x['generations'], '.0f')} | "
            f"{x['ga_runs']} / {x['lkh_runs']} |\n"
        )
    return head + body


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("instances", nargs="*", help="TSPLIB files or family:n:seed")
    ap.add_argument("--families", type=int, metavar="N", help="every DIMACS family at N nodes")
    ap.add_argument("--instance-seed", type=int, default=201, help="instance seed of --families (201)")
    ap.add_argument(
        "--only", metavar="FAM[,FAM]", help="with --families: these families alone (e.g. smat,tsmat)"
    )
    ap.add_argument("--seeds", type=int, default=3, help="solver seeds 1..K (default 3)")
    ap.add_argument("--time-limit", type=float, default=30.0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--db", type=Path, help="keep the compare store here (default: a scratch file)")
    ap.add_argument("--quick", action="store_true", help="smoke run: two small instances, 2 s, 1 seed")
    args = ap.parse_args(argv)
    specs = list(args.instances)
    if args.only and not args.families:
        ap.error("--only needs --families N")
    fams = list(generators.DIMACS_FAMILIES)
    if args.only:
        fams = [f.strip() for f in args.only.split(",") if f.strip()]
        unknown = [f for f in fams if f not in generators.DIMACS_FAMILIES]
        if unknown or not fams:
            ap.error(f"--only: unknown families {unknown} (one of {', '.join(generators.DIMACS_FAMILIES)})")
    if args.families:
        specs += [f"{fam}:{args.families}:{args.instance_seed}" for fam in fams]
    if args.quick:
        specs, args.seeds, args.time_limit = ["tsmat:60:1", "random_euclidean:60:1"], 1, 2.0
    if not specs:
        ap.error("no instances (give files, family:n:seed or --families N)")
    with tempfile.TemporaryDirectory(prefix="bench-ga-sym-") as tmp:
        scratch = Path(tmp)
        paths = instance_paths(specs, scratch)
        db = args.db or scratch / "store.sqlite"
        load = os.getloadavg()
        wall = run_compare(paths, db, args.seeds, args.time_limit, args.jobs)
        lines = table(db)
    after = os.getloadavg()
    print(
        f"ga vs lkh, {args.seeds} seed(s), {args.time_limit:g} s, compare --jobs {args.jobs}: "
        f"{wall:.0f} s wall, load average (1 min) {load[0]:.2f} before, {after[0]:.2f} after"
    )
    print(markdown(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
