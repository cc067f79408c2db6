"""Where the episodes of a sweep run: a small interface and three executors.

An :class:`Executor` is started once (before any thread exists, so forking is safe),
then yields :class:`~cpartnr.runner.episode.Finished` items as tasks finish, in any
order, and is closed. The sweep driver writes each line as it arrives.

- :class:`InlineExecutor`: one task after another in this process (tests, debugging).
- :class:`ProcessExecutor`: CPU-bound sweeps of scripted agents over worker processes;
  tasks go out in small chunks, each worker plays its chunk in one event loop.
- :class:`AsyncExecutor`: LLM agents; many episodes in flight in one process, so the
  only limit is the server.
- :class:`~cpartnr.runner.ray_executor.RayExecutor` (its own module, so that ``ray`` is
  imported only when used): the same three methods over the actors of a Ray cluster.
"""

from __future__ import annotations

import asyncio
import contextlib
import multiprocessing as mp
import os
import queue
import signal
import sys
import threading
import traceback
from collections.abc import AsyncIterator, Callable, Mapping, Sequence
from contextlib import AbstractAsyncContextManager
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

from cpartnr.errors import InfrastructureError
from cpartnr.runner.episode import Finished, Task

if TYPE_CHECKING:
    from multiprocessing.context import ForkContext, ForkProcess
    from multiprocessing.queues import Queue

    from cpartnr.tasks.models import Episode


class TaskRunner(Protocol):
    """Plays one task (an :class:`~cpartnr.runner.episode.EpisodeRunner`, the oracle's)."""

    async def run(self, task: Task) -> Finished:
        """Play one task and return its line."""
        ...


class EpisodesRunner(TaskRunner, Protocol):
    """A runner whose tasks are episodes of a run (what an error line needs to name)."""

    episodes: Mapping[str, Episode]
    run_id: str
    label: str | None


class GuardedRunner:
    """An :class:`~cpartnr.runner.episode.EpisodeRunner` whose agent errors stay in their episode.

    An exception out of an episode (an agent's ``reset`` or ``act`` that raised, a factory
    that refused its options) becomes that task's ``error`` line: the exception's one-line
    summary in ``error``, its traceback in :attr:`Finished.log` (the sweep appends it to the
    run's ``errors.log``). The sweep goes on; ``--max-error-rate`` decides the exit code.
    """

    def __init__(self, inner: EpisodesRunner) -> None:
        self.inner = inner

    async def run(self, task: Task) -> Finished:
        """Play one task; an exception is its ``error`` line."""
        try:
            finished: Finished = await self.inner.run(task)
        except Exception as exc:
            return self.failed(task, exc)
        return finished

    def failed(self, task: Task, exc: Exception) -> Finished:
        """The ``error`` line of a task whose episode raised ``exc``."""
        from cpartnr.runner.records import ResultRecord

        episode = self.inner.episodes[task.episode_id]
        text = str(exc).strip().splitlines()
        summary = f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__
        record = ResultRecord(
            run_id=self.inner.run_id,
            episode_id=task.episode_id,
            scene_id=episode.scene_id,
            condition=task.condition,
            agents=self.inner.label or "unknown",
            categories=list(episode.categories),
            sample=task.sample,
            status="error",
            error=f"the episode raised {summary}",
        )
        where = "/".join(map(str, record.key))
        log = f"{where}: {summary}\n{traceback.format_exc()}"
        return Finished(record.key, record.model_dump_json(), False, False, log)


RunnerFactory = Callable[[], TaskRunner]
"""Builds the per-process runner (called once in each process that plays episodes)."""


class Executor(Protocol):
    """Runs tasks and yields them as they finish."""

    def start(self) -> None:
        """Get ready (fork workers now, before the caller starts threads)."""

    def results(self, tasks: Sequence[Task]) -> AsyncIterator[Finished]:
        """Play every task; yield each as it finishes."""
        ...

    def close(self) -> None:
        """Release workers; safe to call twice."""


class InlineExecutor:
    """Plays tasks one after another in this process."""

    def __init__(self, make_runner: RunnerFactory) -> None:
        self._make_runner = make_runner
        self._runner: TaskRunner | None = None

    def start(self) -> None:
        """Build the runner."""
        self._runner = self._make_runner()

    async def results(self, tasks: Sequence[Task]) -> AsyncIterator[Finished]:
        """Yield each task's result in order."""
        runner = self._runner or self._make_runner()
        for task in tasks:
            yield await runner.run(task)

    def close(self) -> None:
        """Nothing to release."""


class AsyncExecutor:
    """Plays up to ``max_in_flight`` episodes at once in one event loop (LLM agents).

    Args:
        make_runner: builds the runner from the shared client that ``context`` yields
            (or from None when there is no context).
        max_in_flight: episodes in flight at once.
        context: an async context manager around the whole sweep (the LLM client).
    """

    def __init__(
        self,
        make_runner: Callable[[object], TaskRunner],
        max_in_flight: int,
        context: Callable[[], AbstractAsyncContextManager[object]] | None = None,
    ) -> None:
        self._make_runner = make_runner
        self._max = max(1, max_in_flight)
        self._context = context

    def start(self) -> None:
        """Nothing to fork."""

    async def results(self, tasks: Sequence[Task]) -> AsyncIterator[Finished]:
        """Yield results as episodes finish, keeping up to ``max_in_flight`` running."""
        if self._context is None:
            async for item in self._run(self._make_runner(None), tasks):
                yield item
            return
        async with self._context() as shared:
            async for item in self._run(self._make_runner(shared), tasks):
                yield item

    async def _run(self, runner: TaskRunner, tasks: Sequence[Task]) -> AsyncIterator[Finished]:
        pending: set[asyncio.Task[Finished]] = set()
        todo = iter(tasks)
        try:
            while True:
                while len(pending) < self._max:
                    task = next(todo, None)
                    if task is None:
                        break
                    pending.add(asyncio.ensure_future(runner.run(task)))
                if not pending:
                    return
                done, pending = await asyncio.wait(pending, return_when=asyncio.FIRST_COMPLETED)
                for fut in sorted(done, key=lambda f: f.result().key):
                    yield fut.result()
        finally:
            for fut in pending:
                fut.cancel()

    def close(self) -> None:
        """Nothing to release."""


@dataclass(frozen=True)
class _Failure:
    """A worker's unexpected exception, sent back instead of results."""

    text: str


PR_SET_PDEATHSIG = 1
"""prctl(2)'s option that asks the kernel for a signal when the parent dies (Linux)."""


def die_with_parent(parent: int) -> None:
    """Make this (forked) process die when ``parent`` does, and leave Ctrl-C to it.

    On Linux the kernel sends SIGKILL at the parent's death (``prctl(PR_SET_PDEATHSIG)``);
    elsewhere a daemon thread polls the parent id. A Ctrl-C reaches the whole process
    group: a worker ignores it, and the driver stops the workers itself.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    armed = False
    if sys.platform.startswith("linux"):
        import ctypes

        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            armed = libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
    if os.getppid() != parent:  # the parent died before the signal was armed
        os._exit(1)
    if not armed:
        threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        threading.Event().wait(0.5)
    os._exit(1)


def _worker(
    make_runner: RunnerFactory,
    inbox: Queue[list[Task] | None],
    outbox: Queue[list[Finished] | _Failure],
    parent: int,
) -> None:
    """A worker process: play chunks of tasks until the ``None`` sentinel."""
    die_with_parent(parent)
    try:
        runner = make_runner()

        async def play(chunk: list[Task]) -> list[Finished]:
            return [await runner.run(task) for task in chunk]

        while True:
            chunk = inbox.get()
            if chunk is None:
                return
            outbox.put(asyncio.run(play(chunk)))
    except Exception:  # a bug in a worker must reach the user, not hang the sweep
        outbox.put(_Failure(traceback.format_exc()))


class ProcessExecutor:
    """Spreads tasks over ``workers`` forked processes.

    The runner factory (and the dataset it closes over) is inherited by fork, not
    pickled; where fork does not exist (:meth:`available` is False) sweeps run inline.
    Tasks go out in chunks so that a worker's overhead per task stays small; results come
    back as each chunk finishes.
    """

    def __init__(self, make_runner: RunnerFactory, workers: int, chunk: int = 0) -> None:
        self._make_runner = make_runner
        self.workers = max(1, workers)
        self._chunk = chunk
        self._ctx: ForkContext = mp.get_context("fork")
        self._inbox: Queue[list[Task] | None] | None = None
        self._outbox: Queue[list[Finished] | _Failure] | None = None
        self._procs: list[ForkProcess] = []
        self._stopping = threading.Event()

    @staticmethod
    def available() -> bool:
        """Whether this platform can fork worker processes."""
        return "fork" in mp.get_all_start_methods()

    def start(self) -> None:
        """Fork the workers."""
        if self._procs:
            return
        self._inbox = self._ctx.Queue()
        self._outbox = self._ctx.Queue()
        self._stopping.clear()
        args = (self._make_runner, self._inbox, self._outbox, os.getpid())
        for _ in range(self.workers):
            proc = self._ctx.Process(target=_worker, args=args, daemon=True)
            proc.start()
            self._procs.append(proc)

    def _chunks(self, tasks: Sequence[Task]) -> list[list[Task]]:
        size = self._chunk or max(1, min(25, len(tasks) // (self.workers * 8) or 1))
        return [list(tasks[i : i + size]) for i in range(0, len(tasks), size)]

    async def results(self, tasks: Sequence[Task]) -> AsyncIterator[Finished]:
        """Yield results chunk by chunk as the workers finish them."""
        self.start()
        chunks = self._chunks(tasks)
        inbox = self._inbox
        assert inbox is not None
        for chunk in chunks:
            inbox.put(chunk)
        for _ in self._procs:
            inbox.put(None)
        remaining = len(chunks)
        self._stopping.clear()
        try:
            while remaining:
                item = await asyncio.to_thread(self._get)
                if item is None:
                    return  # closed while waiting
                if isinstance(item, _Failure):
                    raise RuntimeError(f"a worker process failed:\n{item.text}")
                remaining -= 1
                for finished in item:
                    yield finished
        finally:
            # Cancelled (Ctrl-C) or done: the waiting thread stops within half a second.
            self._stopping.set()

    def _get(self) -> list[Finished] | _Failure | None:
        outbox = self._outbox
        assert outbox is not None, "start() first"
        while not self._stopping.is_set():
            try:
                return outbox.get(timeout=0.5)
            except queue.Empty:
                if not any(p.is_alive() for p in self._procs):
                    raise InfrastructureError(
                        "the worker processes exited before finishing every task"
                    ) from None
        return None

    def close(self) -> None:
        """Stop the workers (a killed sweep leaves nothing behind).

        The thread waiting for results stops within half a second, and the queues'
        feeder threads do not wait for workers that will never read again.
        """
        self._stopping.set()
        for proc in self._procs:
            if proc.is_alive():
                proc.terminate()
        for proc in self._procs:
            proc.join(timeout=1)
            if proc.is_alive():
                proc.kill()
                proc.join(timeout=1)
        for q in (self._inbox, self._outbox):
            if q is not None:
                q.cancel_join_thread()
                q.close()
        self._inbox = self._outbox = None
        self._procs = []

    def kill(self) -> None:
        """Kill the workers at once (a second Ctrl-C)."""
        for proc in self._procs:
            with contextlib.suppress(Exception):
                proc.kill()
