"""One ``covtsp repro all --smoke`` run shared by the repro tests (it is the slow part)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest


@pytest.fixture(scope="session")
def smoke_all(tmp_path_factory):
    """(out folder, command, stdout) of ``covtsp repro all --smoke`` in a fresh folder."""
    out = tmp_path_factory.mktemp("repro")
    cmd = [
        sys.executable,
        "-m",
        "covtsp",
        "repro",
        "all",
        "--smoke",
        "--out",
        str(out),
        "--jobs",
        "2",
        "--quiet",
    ]
    # Not measured by coverage (its COVERAGE_* variables are left out): the run's ~30 SLAM
    # simulations are pure-Python numerics that the tracer slows by about half (71 -> 105 CPU s,
    # `repro all --smoke --jobs 2` with and without `coverage run`). What they run is measured in
    # process by the slam/, planning/ and repro/ tests: the lines only this run reached (the
    # experiments' call task, covtsp.repro.runs) by tests/repro/test_runs.py.
    env = {k: v for k, v in os.environ.items() if not k.startswith("COVERAGE_")}
    proc = subprocess.run(cmd, check=False, capture_output=True, text=True, timeout=900, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out, cmd, proc.stdout
