"""The sweep's progress bar: episodes done, rate, ETA and the running success rate (rich)."""

from __future__ import annotations

import time
from typing import Any

from cpartnr.runner.episode import Finished


class RichProgress:
    """A rich progress bar on stderr (results and summaries go to stdout)."""

    def __init__(self, description: str = "episodes", console: Any = None) -> None:
        self.description = description
        self._console = console
        self._progress: Any = None
        self._task: Any = None
        self._ran = 0
        self._ok = 0
        self._successes = 0
        self._started = 0.0

    def begin(self, total: int, done: int) -> None:
        """Show the bar, with ``done`` tasks already finished by an earlier run."""
        from rich.console import Console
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
            TextColumn("{task.fields[rate]}"),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            TextColumn("success {task.fields[success]}"),
            console=self._console or Console(stderr=True),
        )
        self._progress.start()
        self._task = self._progress.add_task(
            self.description, total=total, completed=done, rate="- ep/s", success="-"
        )
        self._started = time.perf_counter()

    def advance(self, finished: Finished) -> None:
        """One more task: update the counts, the rate and the running success rate."""
        self._ran += 1
        self._ok += int(finished.ok)
        self._successes += int(finished.success and finished.ok)
        elapsed = max(time.perf_counter() - self._started, 1e-9)
        success = f"{self._successes / self._ok:.3f}" if self._ok else "-"
        self._progress.update(
            self._task, advance=1, rate=f"{self._ran / elapsed:,.0f} ep/s", success=success
        )

    def end(self) -> None:
        """Leave the final bar on screen."""
        if self._progress is not None:
            self._progress.stop()
