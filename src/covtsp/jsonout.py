"""JSON output for the command line: strict JSON (no NaN/Infinity tokens).

Python's json module writes ``NaN`` and ``Infinity``, which other JSON parsers
reject; every command that prints or writes JSON goes through :func:`json_safe`,
which turns non-finite floats into ``null``.
"""

from __future__ import annotations

import math
from typing import Any


def json_safe(obj: Any) -> Any:
    """``obj`` with non-finite floats replaced by None, tuples as lists (recursively)."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj
