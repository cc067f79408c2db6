"""One writer per run directory: an advisory lock that dies with its process.

:class:`RunLock` takes a POSIX record lock (``fcntl.lockf``, exclusive, non-blocking) on
``.lock`` in the run directory. The kernel drops it when the process ends however it
ends, so a ``kill -9`` leaves nothing to clean up: the file stays, the lock does not.
Record locks belong to the process, not to the open file: the worker processes a sweep
forks do not inherit it, so workers orphaned by a killed sweep cannot keep the directory
locked (an ``flock`` lock would be shared with them). The other side of that rule is
that two locks of one process never conflict, so the lock also keeps a set of the
directories this process holds.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path
from types import TracebackType

from cpartnr.errors import CpartnrError
from cpartnr.io import inside, write_error

LOCK_FILE = ".lock"

_HELD: set[Path] = set()
"""The run directories this process has locked."""


class RunLockedError(CpartnrError):
    """Another process (or another sweep of this one) is writing the run directory."""


def _holder(path: Path) -> str:
    try:
        text = path.read_text(encoding="utf-8").strip()
    except OSError:
        return ""
    return f" (pid {text})" if text.isdigit() else ""


def held(path: Path | str) -> bool:
    """Whether this process holds the lock of the run directory ``path``."""
    return Path(path).resolve() in _HELD


class RunLock:
    """An exclusive lock on a run directory, as a context manager.

    Args:
        path: the run directory (created if missing).

    Raises:
        RunLockedError: on entry, when another process holds the lock.
    """

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)
        self._fd: int | None = None

    @property
    def lock_path(self) -> Path:
        """``<run dir>/.lock``."""
        return self.path / LOCK_FILE

    def acquire(self) -> None:
        """Take the lock now, or refuse at once.

        Raises:
            RunLockedError: another process (or this one) holds it.
            WriteError: the folder cannot be written (read-only, full, a planted link).
        """
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise write_error(self.path, exc) from None
        key = self.path.resolve()
        if key in _HELD:
            # Not _holder(): opening and closing .lock here would drop this process's lock.
            raise self._busy(f" (pid {os.getpid()})")
        lock_path = inside(self.path, LOCK_FILE)
        try:
            # O_NOFOLLOW: a link planted as .lock is refused, never truncated through.
            fd = os.open(lock_path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
        except OSError as exc:
            raise write_error(lock_path, exc) from None
        try:
            fcntl.lockf(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise self._busy(_holder(self.lock_path)) from None
        try:
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode("ascii"))
        except OSError as exc:
            os.close(fd)
            raise write_error(lock_path, exc) from None
        self._fd = fd
        _HELD.add(key)

    def _busy(self, holder: str) -> RunLockedError:
        return RunLockedError(
            f"{self.path} is being written by another process{holder} (a sweep, an oracle "
            "run or a merge); wait for it to finish or choose another --out"
        )

    def release(self) -> None:
        """Give the lock back (the file stays); safe to call twice."""
        if self._fd is None:
            return
        _HELD.discard(self.path.resolve())
        # Closing the only descriptor of the file releases the record lock.
        os.close(self._fd)
        self._fd = None

    def __enter__(self) -> RunLock:
        self.acquire()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.release()
