"""The sweep's progress: a rich bar on a terminal, else a plain line at a fixed interval."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Protocol, TextIO

from cpartnr.runner.episode import Finished

if TYPE_CHECKING:
    from rich.console import Console
    from rich.progress import Progress as Bar
    from rich.progress import TaskID


class Progress(Protocol):
    """What a sweep reports while it runs (the CLI shows a rich bar)."""

    def begin(self, total: int, done: int) -> None:
        """The sweep has ``total`` tasks, ``done`` of them finished before (resume)."""

    def advance(self, finished: Finished) -> None:
        """One more task finished."""

    def end(self) -> None:
        """The sweep is over."""


class NullProgress:
    """Reports nothing."""

    def begin(self, total: int, done: int) -> None:
        """Nothing."""

    def advance(self, finished: Finished) -> None:
        """Nothing."""

    def end(self) -> None:
        """Nothing."""


def progress_for(description: str, every: float = 30.0) -> RichProgress | LineProgress:
    """A bar when stderr is a terminal, else whole lines (never cut to a width in a log)."""
    import sys

    if sys.stderr.isatty():
        return RichProgress(description)
    return LineProgress(description, every)


class RichProgress:
    """A rich progress bar on stderr (results and summaries go to stdout)."""

    def __init__(self, description: str = "episodes", console: Console | None = None) -> None:
        self.description = description
        self._console = console
        self._progress: Bar | None = None
        self._task: TaskID | None = None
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
        if self._progress is None or self._task is None:
            return  # not begun: nothing shown
        self._progress.update(
            self._task, advance=1, rate=f"{self._ran / elapsed:,.0f} ep/s", success=success
        )

    def end(self) -> None:
        """Leave the final bar on screen."""
        if self._progress is not None:
            self._progress.stop()


class LineProgress:
    """A plain progress line on stderr every ``every`` seconds (for logs: stderr not a TTY).

    ``progress: <command> 12/40 done (2 before), 1 errors, 0.21 ep/s, ETA 2m13s``; a
    thread prints it, so a line comes even while no episode finishes.
    """

    def __init__(
        self, description: str = "episodes", every: float = 30.0, stream: TextIO | None = None
    ):
        import threading

        self.description = description
        self.every = every
        self._stream = stream
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._total = self._before = self._ran = self._errors = 0
        self._started = 0.0

    def begin(self, total: int, done: int) -> None:
        """Start the clock and the thread that prints."""
        import threading

        self._total, self._before = total, done
        self._started = time.perf_counter()
        self._thread = threading.Thread(target=self._loop, name="progress", daemon=True)
        self._thread.start()

    def advance(self, finished: Finished) -> None:
        """Count one more task."""
        with self._lock:
            self._ran += 1
            self._errors += int(not finished.ok)

    def end(self) -> None:
        """Stop the thread and print the last line."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        self._print()

    def line(self) -> str:
        """The progress line as it stands."""
        with self._lock:
            ran, errors = self._ran, self._errors
        elapsed = max(time.perf_counter() - self._started, 1e-9)
        rate = ran / elapsed
        left = self._total - self._before - ran
        eta = _duration(left / rate) if rate > 0 else "-"
        done = self._before + ran
        before = f" ({self._before} before)" if self._before else ""
        return (
            f"progress: {self.description} {done}/{self._total} done{before}, "
            f"{errors} errors, {rate:.2f} ep/s, ETA {eta}"
        )

    def _loop(self) -> None:
        while not self._stop.wait(self.every):
            self._print()

    def _print(self) -> None:
        import sys

        stream = self._stream or sys.stderr
        print(self.line(), file=stream, flush=True)


def _duration(seconds: float) -> str:
    """``1h02m``, ``2m13s`` or ``9s``."""
    s = round(seconds)
    if s >= 3600:
        return f"{s // 3600}h{s % 3600 // 60:02d}m"
    if s >= 60:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s}s"
