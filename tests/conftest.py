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
