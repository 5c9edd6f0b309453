"""Benchmarks of the TSPLIB reader.

Run with ``python -m pytest benchmarks/test_bench_tsplib.py --benchmark-only``.

The claim checked here: reading a 443-node EXPLICIT FULL_MATRIX file (196 249
numbers, the size of TSPLIB's rbg443) takes at most 50 ms (median). rbg323 is read
from ``../shared/tsplib`` next to the repository root when present (the TSPLIB files
are not copied into the repository). tsplib95 is timed for comparison when installed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pytest_benchmark.fixture import BenchmarkFixture

from covtsp import tsplib

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "tsplib"
N = 443
BUDGET_S = 0.050


@pytest.fixture(scope="module")
def full_matrix_443(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A random integer 443-node FULL_MATRIX file laid out like TSPLIB's rbg files.

    Right-aligned columns, 17 numbers a line, each row wrapped over several lines and
    a 9999 diagonal, so the parser meets the same whitespace as in the real files.
    """
    rng = np.random.default_rng(443)
    costs = rng.integers(0, 1000, size=(N, N))
    np.fill_diagonal(costs, 9999)
    lines = [
        "NAME: rand443",
        "TYPE: ATSP",
        "COMMENT: random integer FULL_MATRIX benchmark instance",
        f"DIMENSION: {N}",
        "EDGE_WEIGHT_TYPE: EXPLICIT",
        "EDGE_WEIGHT_FORMAT: FULL_MATRIX",
        "EDGE_WEIGHT_SECTION",
    ]
    for row in costs.tolist():
        cells = [f"{v:5d}" for v in row]
        lines += ("".join(cells[k : k + 17]) for k in range(0, N, 17))
    lines.append("EOF")
    path = tmp_path_factory.mktemp("bench") / "rand443.atsp"
    path.write_text("\n".join(lines) + "\n")
    return path


def _median(benchmark: BenchmarkFixture) -> float | None:
    stats = getattr(benchmark, "stats", None)
    return None if stats is None else stats.stats.median


def test_read_full_matrix_443(benchmark: BenchmarkFixture, full_matrix_443: Path) -> None:
    inst = benchmark(tsplib.read, full_matrix_443)
    assert inst.n == N and inst.costs[0, 0] == 0
    median = _median(benchmark)
    if median is not None:
        assert median <= BUDGET_S, f"median {median * 1000:.1f} ms > {BUDGET_S * 1000:.0f} ms"


@pytest.mark.skipif(not (SHARED / "rbg323.atsp").is_file(), reason=f"rbg323.atsp not found in {SHARED}")
def test_read_rbg323(benchmark: BenchmarkFixture) -> None:
    inst = benchmark(tsplib.read, SHARED / "rbg323.atsp")
    assert inst.n == 323


def test_write_full_matrix_443(benchmark: BenchmarkFixture, full_matrix_443: Path, tmp_path: Path) -> None:
    inst = tsplib.read(full_matrix_443)
    benchmark(tsplib.write, inst, tmp_path / "out.atsp")
    assert tsplib.read(tmp_path / "out.atsp").costs.tobytes() == inst.costs.tobytes()


def test_tsplib95_load_full_matrix_443(benchmark: BenchmarkFixture, full_matrix_443: Path) -> None:
    """tsplib95 for comparison: only its parse (weights stay nested lists, no matrix)."""
    tsplib95 = pytest.importorskip("tsplib95")
    problem = benchmark(tsplib95.load, str(full_matrix_443))
    assert problem.dimension == N
