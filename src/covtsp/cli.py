"""Command-line interface: parses, calls the API, prints. No logic of its own.

Exit codes: 0 success (a tour was produced), 1 the solver produced none or failed,
2 bad input or usage (``covtsp: error: FILE:LINE: ...`` on stderr, no traceback).
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import time
from collections.abc import Sequence
from typing import Any

import covtsp
from covtsp.context import add_bound_arguments
from covtsp.errors import CovtspError, CovtspInputError
from covtsp.jsonout import json_safe
from covtsp.textvalues import integer_flag, number_flag, params_from_text, parse_key_values, pop_force

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2
#: ``covtsp info``'s default wall time: its bound ends this long after the command started
#: (issue 17's target is 10 s for any TSPLIB file up to 20,000 nodes; the rest is margin
#: for a loaded machine and for the last dense 1-tree, which the deadline does not cut)
INFO_SECONDS = 7.0
#: the least bound budget ``covtsp info`` gives by default, however long the read took
INFO_MIN_BOUND_SECONDS = 1.0

#: Modules that add their own subcommands: each has ``add_commands(subparsers)`` and
#: must stay light to import (heavy imports go inside the command functions).
COMMAND_MODULES: tuple[str, ...] = (
    "covtsp.compare.commands",
    "covtsp.planning.commands",
    "covtsp.planning.pareto_commands",
    "covtsp.slam.commands",
    "covtsp.repro.commands",
)


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors in covtsp's one error format."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        self.exit(EXIT_USAGE, f"covtsp: error: {message}\n")


def _fmt(x: float | None) -> str:
    if x is None:
        return "-"
    if float(x).is_integer() and abs(x) < 1e15:
        return str(int(x))
    return f"{x:.10g}"


def cmd_solve(args: argparse.Namespace) -> int:
    from covtsp import context, registry, safeio, tsplib

    context.bound_seconds(args.bound_time, None)  # a bad --bound-time is refused before the file is read
    if args.tour_out:
        # refused before the solve, so that a run is never spent on an unwritable target
        safeio.check_output(args.tour_out, kind="file")
    raw = parse_key_values(args.param)
    # force is a run option that --param also spells (textvalues.pop_force), for any solver
    force = pop_force(raw) or args.force
    params = params_from_text(registry.get(args.solver), raw)
    inst = tsplib.read(args.file)
    initial = tsplib.read_tour(args.initial_tour) if args.initial_tour else None
    result = covtsp.solve(
        inst,
        args.solver,
        time_limit=args.time_limit,
        max_iterations=args.max_iterations,
        seed=args.seed,
        initial_tour=initial,
        open_path=args.open_path,
        end_node=args.end_node,
        bound=args.bound,
        bound_time=args.bound_time,
        force=force,
        params=params,
    )
    _print_result(args, inst, result)
    if args.tour_out and result.ok:
        # after printing: a failed write (exit 2) still leaves the result on stdout
        comment = f"{result.solver} seed {result.seed}: cost {_fmt(result.cost)} ({result.status.value})"
        tsplib.write_tour(list(result.tour), args.tour_out, name=f"{inst.name}.tour", comment=comment)
    return EXIT_OK if result.ok else EXIT_FAILED


def _print_result(args: argparse.Namespace, inst: covtsp.Instance, result: covtsp.SolveResult) -> None:
    if args.json:
        print(json.dumps(json_safe(result.to_dict()), allow_nan=False))
    else:
        kind = "symmetric" if inst.is_symmetric else "asymmetric"
        route = "closed tour"
        if result.end_node is not None:
            route = f"path {inst.start} -> {result.end_node}"
        elif result.open_path:
            route = f"open path from {inst.start}"
        lines = [
            f"instance  {inst.name} (n={inst.n}, {kind}, {route})",
            f"solver    {result.solver}  seed {result.seed}  params {dict(result.params) or '{}'}",
            f"status    {result.status.value} ({result.stop_reason.value})",
            f"cost      {_fmt(result.cost)}",
        ]
        if result.lower_bound is not None:
            gap = "" if result.bound_gap is None else f"  (gap {100 * result.bound_gap:.3f} % of the bound)"
            lines.append(f"bound     {_fmt(result.lower_bound)} ({_bound_source(result)}){gap}")
        lines.append(f"runtime   {result.runtime:.4f} s  iterations {result.iterations}")
        if result.message:
            lines.append(f"message   {result.message}")
        if result.tour:
            shown = " ".join(map(str, result.tour[:30])) + (" ..." if len(result.tour) > 30 else "")
            lines.append(f"tour      {shown}")
        print("\n".join(lines))
    sys.stdout.flush()


def _bound_source(result: covtsp.SolveResult) -> str:
    """What gave the bound, and what it cost: ``held-karp, 0.41 s, cut short``."""
    parts = [result.bound_kind or "?"]
    if result.bound_kind not in ("solver", "enumeration") and result.bound_seconds is not None:
        parts.append(f"{result.bound_seconds:.2f} s")
    if result.bound_cut_short and result.bound_kind != "solver":
        parts.append("cut short")
    return ", ".join(parts)


def cmd_solvers(args: argparse.Namespace) -> int:
    from covtsp import registry

    infos = registry.describe()
    if args.json:
        rows = [
            {
                "name": i.name,
                "origin": i.origin,
                "target": i.target,
                "available": i.available,
                "problem": i.problem,
                "capabilities": i.capabilities.as_dict() if i.capabilities else None,
            }
            for i in infos
        ]
        print(json.dumps(rows))
        return EXIT_OK
    yes = lambda b: "yes" if b else "-"  # noqa: E731
    cols = f"{'name':<14} {'exact':<5} {'seeded':<6} {'time':<4} {'iters':<5} {'init':<4} {'max n':>8}"
    print(f"{cols}  {'origin':<10} summary")
    for i in infos:
        c = i.capabilities
        if c is None:
            print(f"{i.name:<14} {'unavailable: ' + i.problem}")
            continue
        print(
            f"{i.name:<14} {yes(c.exact):<5} {yes(c.seeded):<6} {yes(c.honours_time_limit):<4} "
            f"{yes(c.uses_iterations):<5} {yes(c.uses_initial_tour):<4} {_max_n(c):>8}  "
            f"{i.origin:<10} {c.summary}"
        )
    print(
        "\ntime = honours --time-limit; iters = honours --max-iterations; init = starts from "
        "--initial-tour; solvers that need a budget get "
        f"{covtsp.solver.DEFAULT_TIME_LIMIT:g} s when none is given; max n is A/S where asymmetric and "
        "symmetric instances differ; larger instances than max n "
        "need --force."
    )
    return EXIT_OK


def _max_n(c: Any) -> str:
    if c.max_size_symmetric is not None and c.max_size_symmetric != c.max_size:
        return f"{c.max_size or '-'}/{c.max_size_symmetric}"
    return str(c.max_size or "-")


def _info_bound(args: argparse.Namespace, source: Any) -> Any:
    """The lower bound ``covtsp info`` prints (None for ``--bound none``), from the file's
    coordinates when it was read without its matrix (:func:`covtsp.tsplib.read_lazy`).

    Without ``--bound-time`` the default budget counts the whole command: the bound ends
    :data:`INFO_SECONDS` after the command started (reading the file and loading the
    kernels come first), or :data:`covtsp.bounds.DEFAULT_BOUND_SECONDS` after the ascent
    starts if that is sooner, with at least :data:`INFO_MIN_BOUND_SECONDS` whatever the
    read took."""
    from covtsp import bounds, context
    from covtsp.tsplib import CoordinateFile

    if args.bound == "none":
        return None
    points = isinstance(source, CoordinateFile) and source.n >= 3
    inst = source.instance() if isinstance(source, CoordinateFile) and not points else source
    # the kernels first (from numba's cache: seconds on a busy machine), then what is left
    if points:
        bounds.load_point_kernels()
    elif args.bound != "assignment" and inst.n >= 3 and inst.is_symmetric:
        bounds.load_symmetric_kernels()
    budget = context.bound_seconds(args.bound_time, None)
    if args.bound_time is None:
        left = INFO_SECONDS - (time.perf_counter() - getattr(args, "started", time.perf_counter()))
        budget = max(INFO_MIN_BOUND_SECONDS, min(bounds.DEFAULT_BOUND_SECONDS, left))
    if points:
        return bounds.point_bound(source.weight_type, source.points, time_budget=budget)
    return bounds.instance_bound(inst, kind=args.bound, time_budget=budget)


def cmd_info(args: argparse.Namespace) -> int:
    from covtsp import context, tsplib

    context.bound_seconds(args.bound_time, None)  # a bad --bound-time is refused before the file is read
    # the assignment bound needs the matrix; the 1-tree bound is computed from the coordinates
    source = tsplib.read(args.file) if args.bound == "assignment" else tsplib.read_lazy(args.file)
    lb = _info_bound(args, source)
    header = {k: v for k, v in source.meta.items() if k != "source"}
    has_coords = isinstance(source, tsplib.CoordinateFile) or source.coords is not None
    info = {
        "name": source.name,
        "n": source.n,
        "symmetric": source.is_symmetric,
        "integral": source.is_integral,
        "start": source.start,
        "has_coords": has_coords,
        # kept for readers of the earlier output: set when the bound is the assignment bound
        "assignment_bound": lb.value if lb is not None and lb.kind == "assignment" else None,
        "lower_bound": None if lb is None else lb.value,
        "lower_bound_kind": None if lb is None else lb.kind,
        "bound_seconds": None if lb is None else lb.seconds,
        "bound_cut_short": False if lb is None else lb.cut_short,
        "header": header,
        "comment": source.comment,
    }
    if args.json:
        print(json.dumps(json_safe(info)))
        return EXIT_OK
    for key, value in header.items():
        print(f"{key:<20} {value}")
    print(f"{'n':<20} {source.n}")
    print(f"{'symmetric':<20} {'yes' if source.is_symmetric else 'no'}")
    print(f"{'integral costs':<20} {'yes' if source.is_integral else 'no'}")
    print(f"{'start node':<20} {source.start}")
    print(f"{'coordinates':<20} {'yes' if has_coords else 'no'}")
    if lb is not None:
        cut = ", cut short" if lb.cut_short else ""
        print(f"{lb.kind + ' bound':<20} {_fmt(lb.value)} ({lb.seconds:.2f} s{cut})")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="covtsp",
        description="Covariance-TSP revisit planning for EKF-SLAM, and an (A)TSP solver bench.",
        epilog="Run 'covtsp COMMAND --help' for a command's options.",
    )
    parser.add_argument("--version", action="version", version=f"covtsp {covtsp.__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser(
        "solve",
        help="solve a TSPLIB (A)TSP file with one solver",
        description="Solve a TSPLIB TSP/ATSP file. The printed cost is recomputed from the tour on "
        "the file's matrix, never taken from the solver. Exit 0 when a tour was produced, 1 when "
        "the solver produced none or failed, 2 for bad input.",
    )
    p.add_argument("file", help="TSPLIB .tsp/.atsp file")
    p.add_argument("--solver", default="greedy", help="solver name (see 'covtsp solvers'; default greedy)")
    p.add_argument("--time-limit", type=number_flag, metavar="S", help="time budget in seconds")
    p.add_argument(
        "--max-iterations", type=integer_flag, metavar="N", help="iteration budget (solver-defined)"
    )
    p.add_argument("--seed", type=integer_flag, metavar="N", help="random seed (default: drawn and reported)")
    p.add_argument(
        "--param",
        action="append",
        metavar="KEY=VALUE",
        help="solver parameter, converted to the type the solver declares (repeatable; "
        "'covtsp solvers --json' lists each solver's capabilities)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="run even if the instance is larger than the solver's max size (--param force=true is the "
        "same option)",
    )
    p.add_argument("--initial-tour", metavar="FILE", help="TSPLIB .tour to start from (improving solvers)")
    p.add_argument("--open-path", action="store_true", help="start at the start node, no return arc")
    p.add_argument(
        "--end-node", type=integer_flag, metavar="K", help="finish at node K (0-based; implies an open path)"
    )
    add_bound_arguments(p)
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the summary")
    p.add_argument(
        "--tour-out",
        metavar="FILE",
        help="write the tour as a TSPLIB .tour file (1-based); FILE must be new or a regular file, "
        "which is replaced atomically (links, devices and FIFOs are refused before solving)",
    )
    p.set_defaults(func=cmd_solve)

    p = sub.add_parser("solvers", help="list the registered solvers and their capabilities")
    p.add_argument("--json", action="store_true", help="print a JSON list")
    p.set_defaults(func=cmd_solvers)

    p = sub.add_parser("info", help="print a TSPLIB file's header, size, symmetry and lower bound")
    p.add_argument("file", help="TSPLIB .tsp/.atsp file")
    add_bound_arguments(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_info)

    for module in COMMAND_MODULES:
        importlib.import_module(module).add_commands(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``covtsp`` console script; returns the exit code."""
    started = time.perf_counter()
    parser = build_parser()
    args = parser.parse_args(argv)
    args.started = started  # the command's start: covtsp info's default bound budget counts from it
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        return int(args.func(args))
    except CovtspInputError as exc:  # bad files, flags, parameters, unknown solver names
        print(f"covtsp: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except CovtspError as exc:  # a run that could not finish (e.g. an interrupted experiment)
        print(f"covtsp: error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print("covtsp: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return EXIT_OK
