"""The sweep's progress bar (rich): runs done / total, failures, elapsed, ETA.

Shown only when asked for and stdout is a terminal; otherwise every call is a no-op,
so the runner never needs to know whether a bar is on.
"""

from __future__ import annotations

import sys
from typing import Any


class SweepProgress:
    """A context manager around a rich Progress (or nothing)."""

    def __init__(self, total: int, *, enabled: bool, description: str = "compare") -> None:
        self.total = total
        self.enabled = bool(enabled) and sys.stdout.isatty()
        self.description = description
        self.failed = 0
        self._progress: Any = None
        self._task: Any = None

    def __enter__(self) -> SweepProgress:
        if self.enabled:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self._progress = Progress(
                TextColumn("[bold]{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("runs  [red]{task.fields[failed]} failed[/red]"),
                TimeElapsedColumn(),
                TextColumn("ETA"),
                TimeRemainingColumn(),
                transient=False,
            )
            self._progress.__enter__()
            self._task = self._progress.add_task(self.description, total=self.total, failed=0)
        return self

    def advance(self, *, failed: bool = False) -> None:
        """One more run done."""
        if failed:
            self.failed += 1
        if self._progress is not None:
            self._progress.update(self._task, advance=1, failed=self.failed)

    def __exit__(self, *exc: object) -> None:
        if self._progress is not None:
            self._progress.__exit__(*exc)
            self._progress = None
