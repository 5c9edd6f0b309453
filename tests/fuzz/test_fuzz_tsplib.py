"""Fuzz the TSPLIB boundary: Hypothesis-driven hostile files through ``covtsp info/solve``.

Each example is a structured mutation of a valid TSPLIB file (see tests/fuzz/cases.py)
run through the command line's ``main()`` in a worker process, under a 10 s time cap
and a 1 GiB memory cap (``RLIMIT_AS``). It must end in exit 2 with a one-line message,
or in a certified result; never a traceback, a hang, a memory failure, a replaced
link/FIFO/directory or a half-written file. ``benchmarks/fuzz_long.py`` runs the same
cases 100,000 times and more.
"""

from __future__ import annotations

import os
import random
from collections.abc import Iterator

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.fuzz.cases import Case, tsplib_case
from tests.fuzz.runner import FuzzRunner, findings

pytestmark = pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="the fuzz worker needs POSIX")

#: examples of the default run (quick: ~0.35 s each), and of the long one (``-m long``, CI)
EXAMPLES = 50
LONG_EXAMPLES = 400


@pytest.fixture(scope="module")
def runner() -> Iterator[FuzzRunner]:
    with FuzzRunner(memory_mb=1024, time_cap=10.0) as r:
        yield r


def _fuzz(examples: int):  # noqa: ANN202 - a Hypothesis test body under its settings
    @settings(
        max_examples=examples,
        deadline=None,
        derandomize=True,  # the same cases on every run: a failure here is reproducible
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    )
    @given(st.randoms(use_true_random=False))
    def run(runner: FuzzRunner, rng: random.Random) -> None:
        case = tsplib_case(rng)
        outcome = runner.run(case)
        problems = findings(case, outcome)
        assert not problems, f"{case.argv} {case.notes}: {problems}"

    return run


test_hostile_tsplib_files_are_refused_cleanly_or_certified = _fuzz(EXAMPLES)
test_hostile_tsplib_files_long = pytest.mark.long(_fuzz(LONG_EXAMPLES))


def test_the_checks_catch_what_they_look_for(runner: FuzzRunner) -> None:
    # the judge must fail a replaced link, a traceback and a refused valid file
    good = b"NAME : g\nTYPE : ATSP\nDIMENSION : 3\nEDGE_WEIGHT_TYPE : EXPLICIT\n"
    good += b"EDGE_WEIGHT_FORMAT : FULL_MATRIX\nEDGE_WEIGHT_SECTION\n0 1 2\n3 0 4\n5 6 0\nEOF\n"
    case = Case(["solve", "{file}", "--json", "--tour-out", "{out}"], {"file": good}, "symlink")
    outcome = runner.run(case)
    assert outcome["code"] == 2 and findings(case, outcome) == []
    fake = dict(outcome, code=0, out_after="regular", link_target_intact=True)
    assert any("exit 0 although --tour-out is a symlink" in f for f in findings(case, fake))
    assert findings(case, {"exception": "Traceback ..."})[0].startswith("traceback")
    clean = Case(["info", "{file}", "--json"], {"file": good[:-20]}, None, clean=True)
    assert any("a valid case was refused" in f for f in findings(clean, runner.run(clean)))
    certified = Case(
        ["solve", "{file}", "--json"],
        {"file": good},
        None,
        clean=True,
        costs=[[0, 1, 2], [3, 0, 4], [5, 6, 0]],
    )
    assert findings(certified, runner.run(certified)) == []
    wrong = Case(
        ["solve", "{file}", "--json"],
        {"file": good},
        None,
        clean=True,
        costs=[[0, 1, 2], [3, 0, 4], [5, 7, 0]],
    )
    assert any("differs from the matrix" in f for f in findings(wrong, runner.run(wrong)))
