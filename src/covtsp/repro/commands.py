"""``covtsp repro ...``: the paper's experiments from one command (light import)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

DEFAULT_OUT = Path("paper_repro") / "results"


def _add_common(p: argparse.ArgumentParser) -> None:
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--quick", action="store_true", help="small setting (about 2 minutes)")
    mode.add_argument("--smoke", action="store_true", help=argparse.SUPPRESS)  # the tests' setting
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT}/)")
    p.add_argument("--db", type=Path, help="SQLite store for resuming (default OUT/repro.sqlite)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--jobs", type=int, metavar="N", help="local worker processes (default: one per core)")
    where.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler address, e.g. tcp://host:8786")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _setting(args: argparse.Namespace) -> str:
    return "smoke" if args.smoke else "quick" if args.quick else "full"


def cmd_fig6(args: argparse.Namespace) -> int:
    import sys

    from covtsp.repro import fig6

    config = fig6.Fig6Config.named(_setting(args))
    db = args.db or args.out / "repro.sqlite"
    args.out.mkdir(parents=True, exist_ok=True)
    summary = fig6.run(config, args.out, db=db, jobs=args.jobs, scheduler=args.scheduler,
                       progress=not args.quiet and sys.stdout.isatty())
    print(fig6.markdown(summary))
    print(f"\nwrote {args.out / 'fig6.csv'}, {args.out / 'fig6.md'}, {args.out / 'fig6.png'} (store {db})")
    if not args.quiet:
        print(json.dumps(summary["ga_beats_two_opt"]))
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add ``repro`` and its subcommands."""
    repro = sub.add_parser("repro", help="reproduce the paper's figures and tables",
                           description="Reproduce the paper's evaluation. Every experiment is resumable: "
                           "run the same command again after an interruption.")
    rsub = repro.add_subparsers(dest="repro_command", metavar="EXPERIMENT")
    p = rsub.add_parser("fig6", help="Fig. 6: eight TSP algorithms on 100/500/1000 random cities",
                        description="Fig. 6: eight TSP algorithms on seeded random uniform Euclidean instances "
                        "(3 per size); budgeted solvers get the paper's 0.1/4/7 s. Writes fig6.csv, fig6.md, "
                        "fig6_summary.json and fig6.png/pdf.")
    _add_common(p)
    p.set_defaults(func=cmd_fig6)
    repro.set_defaults(func=lambda args: (repro.print_help(), 2)[1])
