"""Shared fixtures; the data locations live in tests/shared_data.py."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.shared_data import tsplib_dir, tsplib_optima


@pytest.fixture
def shared_tsplib() -> Path:
    return tsplib_dir()


@pytest.fixture
def optima() -> dict[str, float]:
    return tsplib_optima()


#: the warm-up part compiled in a second process while the controller compiles the rest: on a
#: fresh checkout (empty numba cache) ga's kernels are most of the whole warm-up (104 of 162 s, then
#: bounds 38 s: `warm_all(kernels_only=True)` in one process, quiet machine, 21 Dec 2026, 21:45 UTC),
#: and the child is not traced by coverage, so ga compiles there while the controller does the rest
SECOND_PROCESS_WARM = ("solver ga",)


def _warm_kernels() -> str:
    """Compile (or load) every kernel, in two processes at once: this one and a child for
    :data:`SECOND_PROCESS_WARM`. The child is not measured by coverage (compiling under a
    tracer is slower; those lines run in the tests). Returns a line for the report header:
    the seconds each process took, by part."""
    import json
    import os
    import subprocess
    import sys
    import time

    from covtsp.warm import warm_all

    env = {k: v for k, v in os.environ.items() if not k.startswith("COVERAGE_")}
    code = (
        "import json; from covtsp.warm import warm_all; "
        f"print(json.dumps(warm_all(kernels_only=True, only={SECOND_PROCESS_WARM!r})))"
    )
    t0 = time.perf_counter()
    child = subprocess.Popen(
        [sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        here = warm_all(kernels_only=True, skip=SECOND_PROCESS_WARM)
        t_here = time.perf_counter() - t0
    finally:
        out, err = child.communicate()
    t_all = time.perf_counter() - t0
    if child.returncode != 0:
        raise pytest.UsageError(f"compiling the kernels {SECOND_PROCESS_WARM} failed:\n{err[-3000:]}")
    there = json.loads(out.strip().splitlines()[-1])

    def parts(seconds: dict[str, float]) -> str:
        big = sorted(seconds.items(), key=lambda kv: -kv[1])[:3]
        return ", ".join(f"{k} {v:.1f}" for k, v in big)

    return (
        f"numba kernels ready in {t_all:.1f} s: this process {t_here:.1f} s ({parts(here)}), "
        f"child {sum(there.values()):.1f} s ({parts(there)})"
    )


#: the header line of :func:`_warm_kernels` (set by :func:`pytest_configure`)
_WARM_REPORT: list[str] = []


class _CompileLog:
    """numba compiles made by the tests themselves (after the warm-up), in this process: a
    kernel signature that the warm-up does not cover is compiled again in every fresh checkout's
    test run (under coverage, several times slower), so the summary names them. Only the
    outermost compile of a nest is timed (a kernel compiles its callees inside its own)."""

    def __init__(self) -> None:
        self.test = "(outside a test)"
        self.depth = 0
        self.t0 = 0.0
        self.kernel = ""
        self.found: list[tuple[str, str, float]] = []  # (test id, kernel, seconds)

    def listener(self) -> object:
        import time

        from numba.core import event

        log = self

        class Listener(event.Listener):
            def on_start(self, ev: event.Event) -> None:
                if log.depth == 0:
                    log.t0 = time.perf_counter()
                    d = ev.data["dispatcher"]
                    log.kernel = f"{d.py_func.__module__}.{d.py_func.__qualname__}"
                log.depth += 1

            def on_end(self, ev: event.Event) -> None:
                log.depth -= 1
                if log.depth == 0:
                    log.found.append((log.test, log.kernel, time.perf_counter() - log.t0))

        return Listener()


_COMPILES = _CompileLog()
#: the compiles each process of the run reported: (test id, kernel, seconds)
_ALL_COMPILES: list[tuple[str, str, float]] = []


@pytest.hookimpl(wrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None) -> object:
    _COMPILES.test = item.nodeid
    try:
        return (yield)
    finally:
        _COMPILES.test = "(outside a test)"


def pytest_sessionfinish(session: pytest.Session) -> None:
    workeroutput = getattr(session.config, "workeroutput", None)
    if workeroutput is not None:  # an xdist worker: hand the list to the controller
        workeroutput["covtsp_compiles"] = _COMPILES.found
    else:
        _ALL_COMPILES.extend(_COMPILES.found)


def pytest_testnodedown(node: object, error: object) -> None:
    """xdist's hook on the controller: a worker's compile list (see :class:`_CompileLog`)."""
    out = getattr(node, "workeroutput", {}) or {}
    _ALL_COMPILES.extend(tuple(row) for row in out.get("covtsp_compiles", ()))  # type: ignore[misc]


def _compile_summary() -> list[str]:
    import json
    import os

    if os.environ.get("COVTSP_TEST_COMPILES"):  # the whole list, for a closer look
        with open(os.environ["COVTSP_TEST_COMPILES"], "w", encoding="utf-8") as f:
            json.dump(_ALL_COMPILES, f, indent=0)
    if not _ALL_COMPILES:
        return []
    by_file: dict[str, list[float]] = {}
    for test, _kernel, seconds in _ALL_COMPILES:
        by_file.setdefault(test.split("::")[0], []).append(seconds)
    total = sum(s for _t, _k, s in _ALL_COMPILES)
    worst = sorted(by_file.items(), key=lambda kv: -sum(kv[1]))[:5]
    where = "; ".join(f"{t} {len(v)} ({sum(v):.1f} s)" for t, v in worst)
    slowest = sorted(_ALL_COMPILES, key=lambda row: -row[2])[:5]
    kernels = "; ".join(
        f"{k.rsplit('.', 2)[-2]}.{k.rsplit('.', 1)[-1]} {s:.1f} s ({t.split('::')[0]})" for t, k, s in slowest
    )
    return [
        f"numba compiles inside the tests (signatures the warm-up does not cover): "
        f"{len(_ALL_COMPILES)}, {total:.1f} s: {where}",
        f"  slowest: {kernels}",
    ]


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    """Say how long the kernels took to be ready (also under ``-q``): on a fresh checkout that
    is the compile, the largest fixed cost of a test run; and which tests compiled kernels
    themselves (:class:`_CompileLog`)."""
    for line in _WARM_REPORT + _compile_summary():
        terminalreporter.write_line(line)


def pytest_configure(config: pytest.Config) -> None:
    """Compile every numba kernel once per test run, in the controlling process (and one
    child, :func:`_warm_kernels`), before any test (or xdist worker) starts: the kernels are
    cached on disk (``cache=True``), so the CLI and worker subprocesses the tests start load
    them instead of each compiling them again on a fresh checkout. ``COVTSP_TEST_NO_WARM=1``
    skips it."""
    import os

    if hasattr(config.option, "loadscopereorder"):
        config.option.loadscopereorder = False  # the order of pytest_collection_modifyitems
    from numba.core import event

    if hasattr(config, "workerinput") or os.environ.get("COVTSP_TEST_NO_WARM") == "1":
        event.register("numba:compile", _COMPILES.listener())  # type: ignore[arg-type]
        return  # an xdist worker: the controller has warmed the cache already
    if config.option.collectonly:
        return
    _WARM_REPORT.append(_warm_kernels())
    event.register("numba:compile", _COMPILES.listener())  # type: ignore[arg-type]


#: the test groups that take longest (busy seconds on one worker, README command at 18:00 on
#: 21 Dec 2026, machine at load 3-7; only the order matters). xdist hands out groups in
#: collection order; these go first, so that no long group starts last and runs alone while
#: the other worker idles.
HEAVY_GROUPS: dict[str, float] = {
    "repro-smoke": 150,
    "tests/compare/test_runner.py": 141,
    "tests/compare/test_store_safety.py": 93,
    "tests/compare/test_isolation.py": 61,
    "tests/compare/test_dask.py": 58,
    "tests/planning/test_state_and_cli.py": 52,
    "tests/slam/test_twin.py": 49,
    "tests/solvers/test_conformance.py": 48,
    "tests/solvers/test_exact.py": 44,
    "tests/test_cli.py": 43,
    "tests/test_tsplib.py": 39,
    "tests/test_bad_input.py": 36,
    "tests/planning/test_plan_figures.py": 35,
    "tests/fuzz/test_fuzz_store.py": 35,
    "tests/test_kernels_python.py": 31,
    "tests/planning/test_pareto.py": 25,
    "tests/compare/test_commands.py": 24,
    "tests/solvers/test_local_search.py": 23,
    "tests/compare/test_html_report.py": 21,
    "tests/solvers/test_backends.py": 19,
}


def _group(item: pytest.Item) -> str:
    own = item.get_closest_marker("xdist_group")  # a test may name its group itself
    if own is not None:
        return str(own.args[0] if own.args else own.kwargs.get("name", "default"))
    return "repro-smoke" if "smoke_all" in getattr(item, "fixturenames", ()) else item.nodeid.split("::")[0]


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Under pytest-xdist (``-n 2 --dist loadgroup``), keep each test file on one worker so
    that its module fixtures are built once, and every test of the shared
    ``covtsp repro all --smoke`` run (tests/repro/conftest.py) on the same worker so that
    the run happens once per test run. The longest groups (:data:`HEAVY_GROUPS`) come first,
    the others after them by their number of tests (xdist's own order, which it is told not
    to apply on top: ``loadscopereorder``, see :func:`pytest_configure`)."""
    groups = {id(item): _group(item) for item in items}
    sizes: dict[str, int] = {}
    for g in groups.values():
        sizes[g] = sizes.get(g, 0) + 1
    first: dict[str, int] = {}
    for i, item in enumerate(items):
        first.setdefault(groups[id(item)], i)

    def rank(item: pytest.Item) -> tuple[float, int, int]:
        g = groups[id(item)]
        return (-HEAVY_GROUPS.get(g, 0.0), -sizes[g], first[g])

    items.sort(key=rank)  # stable: each group keeps its tests' order
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(groups[id(item)]))
