"""Where the tests find TSPLIB data.

TSPLIB instances are read from ``../shared/tsplib`` next to the repository (never
copied into it); tests that need them skip with a reason when it is absent.
"""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_TSPLIB = REPO.parent / "shared" / "tsplib"


def tsplib_dir() -> Path:
    """The shared TSPLIB folder, or skip the calling test."""
    if not (SHARED_TSPLIB / "OPTIMA.csv").is_file():
        pytest.skip(f"shared TSPLIB files not found at {SHARED_TSPLIB}")
    return SHARED_TSPLIB


def tsplib_optima() -> dict[str, float]:
    """Known optima by instance name, from OPTIMA.csv."""
    with open(tsplib_dir() / "OPTIMA.csv", newline="") as fh:
        return {row["name"]: float(row["optimum"]) for row in csv.DictReader(fh)}


def tsplib_files() -> list[Path]:
    """Every .tsp/.atsp file in the shared folder (empty when it is absent)."""
    if not SHARED_TSPLIB.is_dir():
        return []
    return sorted(p for p in SHARED_TSPLIB.iterdir() if p.suffix in {".tsp", ".atsp"})
