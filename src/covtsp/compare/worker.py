"""The isolated worker process: ``python -m covtsp.compare.worker --in FD --out FD --parent PID``.

(:class:`~covtsp.compare.isolation.IsolatedWorker` starts it through a few lines of
``python -c`` that set the parent-death signal before covtsp is imported, then call
:func:`main`.)

One worker runs one run at a time for the compare process (or for a Dask worker,
which then plays the parent). It talks over two inherited pipe file descriptors
wrapped as :class:`multiprocessing.connection.Connection` (pickled messages):

parent -> worker
    ``("warm", solvers, plugins)``, ``("run", payload, instance, plugins)``, ``("stop",)``;
    a payload with ``kind == "call"`` is a generic task (:mod:`covtsp.compare.calls`:
    call a function, return its dict) and has no instance
worker -> parent
    ``("ready", pid)`` once at start; ``("warmed", {solver: error})``;
    for a run ``("started",)`` after imports and warm-up (the parent's deadline starts
    there, so compiling kernels never counts against a run) and then
    ``("result", outcome)``: :meth:`covtsp.outcome.RunOutcome.to_dict` of the run's
    outcome (the parent reads it back through ``RunOutcome.from_dict``).

It must never outlive its parent, even one killed with SIGKILL: Linux's
``prctl(PR_SET_PDEATHSIG, SIGKILL)`` makes the kernel kill it when the parent dies;
a watchdog thread polling :func:`os.getppid` is the fallback elsewhere (and covers the
window before prctl took effect). A solver that hangs while holding the GIL stops
the watchdog but not the kernel's signal.
"""

from __future__ import annotations

import argparse
import ctypes
import ctypes.util
import os
import signal
import sys
import threading
import time
import traceback
from multiprocessing.connection import Connection
from typing import Any

PR_SET_PDEATHSIG = 1
WATCHDOG_PERIOD = 0.25
#: test hook: disable prctl so that the watchdog fallback alone can be tested
NO_PDEATHSIG_ENV = "COVTSP_WORKER_NO_PDEATHSIG"


def set_parent_death_signal() -> bool:
    """Ask the Linux kernel to SIGKILL this process when its parent dies (False elsewhere)."""
    if not sys.platform.startswith("linux") or os.environ.get(NO_PDEATHSIG_ENV):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def start_watchdog(parent: int) -> threading.Thread:
    """Exit at once when the parent is gone (we get re-parented, so getppid changes)."""

    def watch() -> None:
        while True:
            if os.getppid() != parent:
                os._exit(0)
            time.sleep(WATCHDOG_PERIOD)

    t = threading.Thread(target=watch, name="covtsp-parent-watchdog", daemon=True)
    t.start()
    return t


def _tiny_solve(bound: str) -> None:
    """greedy on 4 nodes (the harness answers n <= 3 itself, without the solver and the
    certification), with the bound ``bound``: loads what a run needs first."""
    import numpy as np

    import covtsp
    from covtsp.instance import Instance

    covtsp.solve(Instance("warmup", np.ones((4, 4)) - np.eye(4)), "greedy", bound=bound)


class _Worker:
    def __init__(self, out: Connection) -> None:
        self.out = out
        self.warmed: dict[str, str] = {}  # solver -> "" or the warm-up error
        self.harness_warm = False
        self.bounds_warm = False

    def warm_harness(self) -> None:
        """One tiny solve: imports what every run needs after the solver (the certification
        path), so a fresh worker's first run is not charged for those imports. Without a
        bound: compare and the call sweeps compute every instance's bound (and assignment)
        once in the parent and hand it to each run, so a worker loading the bound's numba
        kernels (about 1 CPU s) would do it for nothing; a run that computes its own bound
        does so outside the solver's clock."""
        if not self.harness_warm:
            _tiny_solve("none")
            self.harness_warm = True

    def warm_bounds(self) -> None:
        """Load the lower bounds' kernels (numba, ~1 CPU s): done before the start signal of
        the first run that computes its own bound (none was handed in), so that the load is
        not charged to that run's deadline."""
        if not self.bounds_warm:
            # what a run's own bound needs first, not every bound kernel (bounds.warmup's
            # 301-node ascents made each fresh worker seconds slower under coverage)
            _tiny_solve("auto")
            self.bounds_warm = True

    def warm(self, solver: str) -> str:
        self.warm_harness()
        if solver not in self.warmed:
            from covtsp import registry

            try:
                registry.get(solver).warmup()
                self.warmed[solver] = ""
            except Exception as exc:  # noqa: BLE001 - reported; the harness records it as the run's error
                self.warmed[solver] = f"{type(exc).__name__}: {exc}"
        return self.warmed[solver]

    def run(self, payload: dict[str, Any], instance: tuple[Any, ...], plugins: list[str]) -> dict[str, Any]:
        import covtsp
        from covtsp.compare import plugins as plugin_mod
        from covtsp.instance import Instance
        from covtsp.outcome import RunOutcome

        started = False
        try:
            plugin_mod.load_all(plugins)
            from covtsp.bounds import LowerBound
            from covtsp.context import assignment_from_payload

            # (name, costs, start[, cached bound[, assignment]]): computed once per instance by the
            # sweep before dispatch, else (None or absent) the harness computes its own, before
            # the solver's clock (inside the parent's deadline, which has the bound's share of slack)
            name, costs, start = instance[:3]
            cached = instance[3] if len(instance) > 3 else None
            solution = instance[4] if len(instance) > 4 else None
            inst = Instance(name, costs, start)
            bound: str | LowerBound = str(payload.get("bound") or "auto")
            if cached is not None:
                kind, value, *more = cached
                seconds, cut = (float(more[0] or 0.0), bool(more[1])) if len(more) == 2 else (0.0, False)
                bound = LowerBound(float(value), str(kind), seconds, cut)
            ap = None if solution is None else assignment_from_payload(solution, inst)
            self.warm(payload["solver"])
            if cached is None and bound != "none":
                self.warm_bounds()
            self.out.send(("started",))
            started = True
            res = covtsp.solve(
                inst,
                payload["solver"],
                time_limit=payload["time_limit"],
                max_iterations=payload["max_iterations"],
                seed=payload["seed"],
                params=payload["params"],
                force=bool(payload.get("force", False)),
                bound=bound,
                bound_time=payload.get("bound_time"),
                assignment=ap,
            )
            outcome = RunOutcome.of_result(res)
        except Exception as exc:  # noqa: BLE001 - bad input or a plug-in failure: this run's error
            if not started:
                self.out.send(("started",))
            tb = traceback.format_exc(limit=-2).strip().splitlines()
            where = f" [{tb[-2].strip()}]" if len(tb) > 1 else ""
            outcome = RunOutcome.failure(f"{type(exc).__name__}: {exc}{where}")
        return outcome.to_dict()


def serve(inp: Connection, out: Connection) -> None:
    """The worker's loop; returns when the parent says stop or closes the pipe."""
    worker = _Worker(out)
    out.send(("ready", os.getpid()))
    while True:
        try:
            msg = inp.recv()
        except (EOFError, OSError):
            return
        kind = msg[0]
        if kind == "stop":
            return
        if kind == "warm":
            from covtsp.compare import plugins as plugin_mod

            errors: dict[str, str] = {}
            try:
                plugin_mod.load_all(msg[2])
            except Exception as exc:  # noqa: BLE001 - the run will report it again, per run
                errors["*"] = str(exc)
            else:
                for solver in msg[1]:
                    try:
                        errors[solver] = worker.warm(solver)
                    except Exception as exc:  # noqa: BLE001 - unknown solver in this worker
                        errors[solver] = f"{type(exc).__name__}: {exc}"
            out.send(("warmed", errors))
        elif kind == "run":
            payload = msg[1]
            if payload.get("kind") == "call":  # a generic task (covtsp.compare.calls)
                from covtsp.compare import plugins as plugin_mod
                from covtsp.compare.calls import execute_call

                try:
                    plugin_mod.load_all(msg[3])
                except Exception:  # noqa: BLE001, S110 - the call reports its own import errors
                    pass
                out.send(("started",))
                out.send(("result", execute_call(payload)))
            else:
                out.send(("result", worker.run(payload, msg[2], msg[3])))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m covtsp.compare.worker")
    parser.add_argument("--in", dest="fd_in", type=int, required=True)
    parser.add_argument("--out", dest="fd_out", type=int, required=True)
    parser.add_argument("--parent", type=int, required=True)
    args = parser.parse_args(argv)
    set_parent_death_signal()
    # the parent may have died before prctl took effect: then we are already orphaned
    if os.getppid() != args.parent:
        return 0
    start_watchdog(args.parent)
    # Ctrl-C in the terminal reaches the whole process group: the parent decides what
    # happens to a run (it kills us if it stops), so a worker never dies of SIGINT.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    inp = Connection(args.fd_in, writable=False)
    out = Connection(args.fd_out, readable=False)
    try:
        serve(inp, out)
    except (BrokenPipeError, EOFError):
        pass
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
