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
import multiprocessing as mp
import queue
import traceback
from collections.abc import AsyncIterator, Callable, Sequence
from contextlib import AbstractAsyncContextManager
from dataclasses import dataclass
from typing import Any, Protocol

from cpartnr.errors import InfrastructureError
from cpartnr.runner.episode import Finished, Task


class TaskRunner(Protocol):
    """Plays one task (an :class:`~cpartnr.runner.episode.EpisodeRunner`, the oracle's)."""

    async def run(self, task: Task) -> Finished:
        """Play one task and return its line."""
        ...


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
        make_runner: Callable[[Any], TaskRunner],
        max_in_flight: int,
        context: Callable[[], AbstractAsyncContextManager[Any]] | None = None,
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


def _worker(make_runner: RunnerFactory, inbox: Any, outbox: Any) -> None:
    """A worker process: play chunks of tasks until the ``None`` sentinel."""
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
        self._ctx: Any = mp.get_context("fork")
        self._inbox: Any = None
        self._outbox: Any = None
        self._procs: list[Any] = []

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
        for _ in range(self.workers):
            proc = self._ctx.Process(
                target=_worker, args=(self._make_runner, self._inbox, self._outbox), daemon=True
            )
            proc.start()
            self._procs.append(proc)

    def _chunks(self, tasks: Sequence[Task]) -> list[list[Task]]:
        size = self._chunk or max(1, min(25, len(tasks) // (self.workers * 8) or 1))
        return [list(tasks[i : i + size]) for i in range(0, len(tasks), size)]

    async def results(self, tasks: Sequence[Task]) -> AsyncIterator[Finished]:
        """Yield results chunk by chunk as the workers finish them."""
        self.start()
        chunks = self._chunks(tasks)
        for chunk in chunks:
            self._inbox.put(chunk)
        for _ in self._procs:
            self._inbox.put(None)
        remaining = len(chunks)
        while remaining:
            item = await asyncio.to_thread(self._get)
            if isinstance(item, _Failure):
                raise RuntimeError(f"a worker process failed:\n{item.text}")
            remaining -= 1
            for finished in item:
                yield finished

    def _get(self) -> Any:
        while True:
            try:
                return self._outbox.get(timeout=0.5)
            except queue.Empty:
                if not any(p.is_alive() for p in self._procs):
                    raise InfrastructureError(
                        "the worker processes exited before finishing every task"
                    ) from None

    def close(self) -> None:
        """Stop the workers (a killed sweep leaves nothing behind)."""
        for proc in self._procs:
            if proc.is_alive():
                proc.terminate()
        for proc in self._procs:
            proc.join(timeout=2)
        self._procs = []
