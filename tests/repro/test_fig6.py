"""Fig. 6 pipeline on the smoke setting: CSV shape, invariants, figure, resume."""

from __future__ import annotations

import csv
import json
import sqlite3
import subprocess
import sys

import pytest

from covtsp.repro import fig6


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("fig6")
    cmd = [sys.executable, "-m", "covtsp", "repro", "fig6", "--smoke", "--out", str(out), "--jobs", "2", "--quiet"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return out, cmd


def test_csv_has_one_row_per_size_instance_algorithm(smoke_run):
    out, _ = smoke_run
    with open(out / "fig6.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    config = fig6.Fig6Config.named("smoke")
    algos = fig6.available_algorithms()
    assert len(algos) == 8
    assert len(rows) == len(config.sizes) * config.instances_per_size * len(algos)
    assert {"size", "instance", "algorithm", "distance", "seconds"} <= set(rows[0])
    keys = {(r["size"], r["instance"], r["algorithm"]) for r in rows}
    assert len(keys) == len(rows)
    for r in rows:
        assert r["status"] in {"optimal", "feasible"}
        assert float(r["distance"]) > 0 and float(r["seconds"]) >= 0
        assert float(r["gap_to_best"]) >= 0
    best = {}
    for r in rows:
        best[r["instance"]] = min(best.get(r["instance"], float("inf")), float(r["distance"]))
    assert any(float(r["gap_to_best"]) == 0 for r in rows)
    for r in rows:
        assert float(r["gap_to_best"]) == pytest.approx((float(r["distance"]) - best[r["instance"]]) / best[r["instance"]])


def test_summary_markdown_and_figure(smoke_run):
    out, _ = smoke_run
    summary = json.loads((out / "fig6_summary.json").read_text())
    assert summary["setting"] == "smoke" and set(summary["ga_beats_two_opt"]) == {"40"}
    totals = {t["algorithm"]: t["total_distance"] for t in summary["table"]}
    with open(out / "fig6.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    for label, total in totals.items():
        assert total == pytest.approx(sum(float(r["distance"]) for r in rows if r["algorithm"] == label))
    md = (out / "fig6.md").read_text()
    assert "| n | algorithm |" in md and "ga beats two-opt" in md
    assert (out / "fig6.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "fig6.pdf").read_bytes()[:5] == b"%PDF-"


def test_rerun_resumes_from_the_store(smoke_run):
    out, cmd = smoke_run
    db = out / "repro.sqlite"
    with sqlite3.connect(db) as con:
        before = con.execute("SELECT COUNT(*), MAX(id) FROM runs WHERE experiment = 'fig6'").fetchone()
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    with sqlite3.connect(db) as con:
        after = con.execute("SELECT COUNT(*), MAX(id) FROM runs WHERE experiment = 'fig6'").fetchone()
    assert after == before  # nothing re-solved, nothing stored twice
