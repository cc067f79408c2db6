"""Ctrl-C during a sweep, and a failed start: what a batch run left overnight needs.

:class:`Interrupts` turns the first SIGINT into a cancellation of the sweep's driving task
(the run directory closed, every finished line kept, :class:`SweepInterrupted` raised for
the command line's one line), and the second into an exit at once. :func:`exit_now` ends
an interrupted command without the interpreter's slow teardown. :func:`no_half_run`
removes a run directory that a failed start made without writing a line.
"""

from __future__ import annotations

import asyncio
import atexit
import contextlib
import os
import shutil
import signal
import sys
import threading
from collections.abc import Callable, Coroutine, Iterator
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, NoReturn, Protocol, TypeVar

if TYPE_CHECKING:
    from cpartnr.runner.executor import Executor

T = TypeVar("T")
Handler = Callable[[int, FrameType | None], object] | int | None
"""What ``signal.signal`` returns: a function, SIG_DFL or SIG_IGN, or None (not Python's)."""


class Tally(Protocol):
    """What a sweep had done when it stopped (its :class:`~cpartnr.runner.sweep.SweepStats`)."""

    @property
    def total(self) -> int:
        """Tasks planned."""

    @property
    def skipped(self) -> int:
        """Tasks with a line before this run."""

    @property
    def ran(self) -> int:
        """Tasks this run finished."""


class SweepInterrupted(KeyboardInterrupt):
    """A sweep stopped by Ctrl-C (SIGINT): every line written before it is kept.

    Attributes:
        path: the run directory.
        stats: what the sweep did before it stopped (its
            :class:`~cpartnr.runner.sweep.SweepStats`).
    """

    def __init__(self, path: Path, stats: Tally) -> None:
        super().__init__(f"interrupted: {path}")
        self.path = path
        self.stats = stats

    @property
    def done(self) -> int:
        """Tasks with a line, this time and before."""
        return self.stats.skipped + self.stats.ran


class Interrupts:
    """Ctrl-C while a sweep drives its executor.

    The first SIGINT cancels the driving task (the executor's tasks are cancelled, its
    workers stopped, the run directory closed, :class:`SweepInterrupted` raised); a second
    one kills the workers and exits at once (code 130). Outside the main thread (the API
    on a worker thread) nothing is installed.
    """

    def __init__(self, executor: Executor) -> None:
        self.executor = executor
        self.count = 0
        self.loop: asyncio.AbstractEventLoop | None = None
        self.task: asyncio.Task[object] | None = None
        self._old: Handler = None

    def __enter__(self) -> Interrupts:
        if threading.current_thread() is threading.main_thread():
            self._old = signal.signal(signal.SIGINT, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
            self._old = None

    def _handle(self, signum: int, frame: object) -> None:
        self.count += 1
        if self.count == 1 and self.loop is not None and self.task is not None:
            self.loop.call_soon_threadsafe(self.task.cancel)
            return
        # An executor's abort (Ray: SIGKILL to its local instance) or else its kill.
        kill = getattr(self.executor, "abort", None) or getattr(self.executor, "kill", None)
        if kill is not None:
            with contextlib.suppress(Exception):
                kill()
        print("interrupted again: stopped at once", file=sys.stderr, flush=True)
        os._exit(130)

    async def run(self, coro: Coroutine[object, object, T]) -> T:
        """Await ``coro`` as a task the first Ctrl-C cancels."""
        self.loop = asyncio.get_running_loop()
        task = asyncio.ensure_future(coro)
        self.task = task
        return await task


def exit_now(code: int) -> NoReturn:
    """End the process with ``code`` once a command has written all it writes.

    The standard streams are flushed and the ``atexit`` handlers run, as at a normal exit;
    what is skipped is the interpreter's teardown of every module and object, which takes
    a second or more once Ray is imported. Only for a command whose files are closed (an
    interrupted sweep, exit 130).
    """
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(code)


@contextlib.contextmanager
def no_half_run(out: Path) -> Iterator[None]:
    """Remove ``out`` if the block fails having made it without writing a result line.

    A directory that existed before is never touched; parent folders made for it go too
    if they are left empty (a failed start leaves nothing that blocks a retry).
    """
    made: list[Path] = []
    current = Path(out).absolute()
    while not current.exists() and current != current.parent:
        made.append(current)
        current = current.parent
    try:
        yield
    except BaseException:
        results = Path(out) / "results.jsonl"
        if made and Path(out).is_dir() and (not results.exists() or results.stat().st_size == 0):
            shutil.rmtree(out, ignore_errors=True)
            for folder in made[1:]:
                with contextlib.suppress(OSError):
                    folder.rmdir()
        raise
