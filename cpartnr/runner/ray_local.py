"""A local Ray instance, stopped at once: SIGKILL to its processes and all their children.

``ray.shutdown`` stops the processes of an instance that ``ray.init`` started one by one,
with a SIGTERM and up to a second's wait each, which is most of what a Ctrl-C on a Ray
sweep once took. :func:`detach_local_instance` takes them from Ray (so that
``ray.shutdown`` only disconnects the driver), and :func:`kill_processes` kills them and
every process below them. Only for an instance this process started: a cluster the driver
connected to has no processes here and is never touched.
"""

from __future__ import annotations

import contextlib
import importlib
import subprocess
import time
from collections.abc import Sequence
from typing import Protocol, cast

import psutil


class _ProcessInfo(Protocol):
    @property
    def process(self) -> subprocess.Popen[bytes]: ...


class _Node(Protocol):
    """Ray's record of the instance this process started (``ray._private.node.Node``)."""

    @property
    def all_processes(self) -> dict[str, list[_ProcessInfo]]: ...
    def is_head(self) -> bool: ...
    def destroy_external_storage(self) -> None: ...


def detach_local_instance() -> list[subprocess.Popen[bytes]]:
    """Take the processes of the local Ray instance from Ray (the caller stops them).

    ``ray.shutdown`` then only disconnects the driver (:func:`kill_processes` follows).

    Only processes this process started are listed (none when the driver connected to a
    cluster). Spilled objects are deleted as ``ray.shutdown`` would.
    """
    worker = importlib.import_module("ray._private.worker")
    node = cast("_Node | None", getattr(worker, "_global_node", None))
    if node is None:
        return []
    setattr(worker, "_global_node", None)  # noqa: B010 (a module attribute of Ray's)
    if node.is_head():
        with contextlib.suppress(Exception):
            node.destroy_external_storage()
    return [info.process for infos in node.all_processes.values() for info in infos]


def kill_processes(processes: Sequence[subprocess.Popen[bytes]], wait_s: float) -> list[int]:
    """SIGKILL to ``processes`` and all their descendants; the pids running after ``wait_s``.

    A zombie counts as gone: it runs nothing.

    Each process is stopped (SIGSTOP) before its children are listed, so that a raylet
    cannot start a worker that escapes the list.
    """
    tops: list[psutil.Process] = []
    for popen in processes:
        if popen.poll() is None:
            with contextlib.suppress(psutil.Error):
                top = psutil.Process(popen.pid)
                top.suspend()
                tops.append(top)
    every = list(tops)
    for top in tops:
        with contextlib.suppress(psutil.Error):
            every.extend(top.children(recursive=True))
    for proc in every:
        with contextlib.suppress(psutil.Error):
            proc.kill()
    deadline = time.monotonic() + wait_s
    while True:
        for popen in processes:
            popen.poll()  # reap this process's own children
        alive = [p.pid for p in every if _running(p)]
        if not alive or time.monotonic() >= deadline:
            return alive
        time.sleep(0.01)


def _running(proc: psutil.Process) -> bool:
    try:
        return bool(proc.status() != psutil.STATUS_ZOMBIE)
    except psutil.Error:
        return False
