"""One writer per run directory: a second process is refused; a kill -9 frees the lock."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cpartnr.errors import CpartnrError
from cpartnr.runner.lock import LOCK_FILE, RunLock, RunLockedError

HOLD = """
import os, sys, time
from cpartnr.runner.lock import RunLock
lock = RunLock(sys.argv[1])
lock.acquire()
worker = os.fork() if len(sys.argv) > 2 else -1  # a worker the sweep forks
if worker == 0:
    time.sleep(60)
    os._exit(0)
print("locked", worker, flush=True)
time.sleep(60)
"""


def holder(path: Path, fork_worker: bool = False) -> tuple[subprocess.Popen[str], int]:
    """A process holding the lock (and the pid of the worker it forked, or -1)."""
    args = [sys.executable, "-c", HOLD, str(path)] + (["fork"] if fork_worker else [])
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, text=True, env=dict(os.environ))
    assert proc.stdout is not None
    word, worker = proc.stdout.readline().split()
    assert word == "locked"
    return proc, int(worker)


def test_a_second_writer_is_refused_at_once_with_one_sentence(tmp_path: Path) -> None:
    proc, _ = holder(tmp_path / "run")
    try:
        started = time.perf_counter()
        with pytest.raises(RunLockedError) as info, RunLock(tmp_path / "run"):
            pass
        assert time.perf_counter() - started < 1.0
        assert isinstance(info.value, CpartnrError)
        message = str(info.value)
        assert f"pid {proc.pid}" in message and message.count(";") == 1
    finally:
        proc.kill()
        proc.wait()


def test_a_sweep_killed_by_sigkill_leaves_the_lock_free(tmp_path: Path) -> None:
    run = tmp_path / "run"
    proc, worker = holder(run, fork_worker=True)
    try:
        with pytest.raises(RunLockedError):
            RunLock(run).acquire()
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        os.kill(worker, 0)  # the forked worker outlives the sweep, as orphans do
        with RunLock(run) as lock:
            assert lock.lock_path == run / LOCK_FILE
            assert (run / LOCK_FILE).read_text().strip() == str(os.getpid())
    finally:
        os.kill(worker, signal.SIGKILL)


def test_the_same_process_cannot_lock_twice_and_release_reopens(tmp_path: Path) -> None:
    first = RunLock(tmp_path)
    first.acquire()
    with pytest.raises(RunLockedError):
        RunLock(tmp_path).acquire()
    first.release()
    first.release()
    with RunLock(tmp_path):
        pass


def test_a_refused_second_lock_in_this_process_keeps_the_first(tmp_path: Path) -> None:
    probe = "import sys; from cpartnr.runner.lock import RunLock; RunLock(sys.argv[1]).acquire()"
    with RunLock(tmp_path / "run"):
        with pytest.raises(RunLockedError, match=f"pid {os.getpid()}"):
            RunLock(tmp_path / "run").acquire()
        other = subprocess.run(
            [sys.executable, "-c", probe, str(tmp_path / "run")], capture_output=True, text=True
        )
        assert other.returncode == 1 and "RunLockedError" in other.stderr
