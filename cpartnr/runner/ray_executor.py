"""A Ray executor: the episodes of one sweep over the CPUs of a Ray cluster (or this machine).

:class:`RayExecutor` fits the :class:`~cpartnr.runner.executor.Executor` protocol. It
starts one actor per CPU; each actor builds its
:class:`~cpartnr.runner.episode.EpisodeRunner` once, from a picklable factory (a
:class:`RunnerSpec`: the split's name and the sweep's options, so every actor loads the
split itself instead of receiving it through the object store). Tasks go out in chunks,
two per actor so that none waits for its next chunk, and results come back to the one
writer (the caller) as each chunk finishes. ``ray`` is imported only when the executor
starts, so the rest of cpartnr never pays for it.

LLM agents: each actor owns one LLM client. The client's ``max_in_flight`` is a limit per
client, so ``--max-in-flight M`` is divided across the actors (each gets ``M // A``, the
first ``M % A`` one more, and there are never more actors than ``M``): the cluster as a
whole keeps at most ``M`` requests in flight, as one process would.

Stopping: a sweep that ends closes the actors' clients and shuts Ray down gracefully. On
Ctrl-C the actors are killed, the driver disconnects, and a local instance this executor
started is stopped at once: its processes and their children (raylet, GCS, workers,
agents) get SIGKILL instead of Ray's graceful stop (a SIGTERM and up to a second's wait
for each), so the sweep stops within a second. A cluster given by address is never
touched beyond the actors of this sweep: the driver only disconnects from it.
"""

from __future__ import annotations

import asyncio
import contextlib
import importlib
import os
import subprocess
from collections import deque
from collections.abc import AsyncIterator, Callable, Hashable, Sequence
from contextlib import AsyncExitStack
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, cast

from cpartnr.errors import InfrastructureError
from cpartnr.runner.episode import (
    AgentResources,
    AgentSpec,
    EpisodeRunner,
    Finished,
    Task,
    registry_factory,
)
from cpartnr.runner.executor import AsyncExecutor, GuardedRunner, RunnerFactory, TaskRunner
from cpartnr.runner.ray_local import detach_local_instance, kill_processes
from cpartnr.sim.config import SimConfig

if TYPE_CHECKING:
    from cpartnr.llm.client import LLMClient
    from cpartnr.llm.options import LLMOptions
    from cpartnr.tasks.models import Episode

PREFETCH = 2
"""Chunks queued per actor: one playing, one waiting, so an actor never idles on a round trip."""
QUIET_ENV = {"RAY_USAGE_STATS_ENABLED": "0", "RAY_DISABLE_USAGE_STATS": "1"}
"""Set before ``import ray``: no usage statistics leave the machine."""
WAIT_S = 0.1
"""The driver waits for chunks in waits this short, so a Ctrl-C never waits on one."""
REAP_S = 1.0
"""How long a Ctrl-C waits for the killed processes of a local instance to be gone."""


class _SweepLike(Protocol):
    """What a :class:`~cpartnr.runner.sweep.SweepRequest` tells its Ray runner."""

    @property
    def split(self) -> str: ...
    @property
    def sim(self) -> SimConfig: ...
    @property
    def robot(self) -> AgentSpec: ...
    @property
    def human(self) -> AgentSpec: ...
    @property
    def llm(self) -> LLMOptions | None: ...
    @property
    def label(self) -> str: ...
    @property
    def uses_llm(self) -> bool: ...


@dataclass(frozen=True)
class RunnerSpec:
    """A picklable recipe of a sweep's runner: what an actor needs to build it.

    Calling it (no arguments) builds the runner of a scripted sweep; :meth:`build` with
    a client builds an LLM sweep's. The split is loaded where the runner is built, so the
    split must be readable there (a packaged split, or a folder on a shared file system).
    """

    split: str
    episode_ids: tuple[str, ...]
    sim: SimConfig
    robot: AgentSpec
    human: AgentSpec
    run_id: str
    label: str
    events_dir: Path | None = None
    llm: LLMOptions | None = None
    """The LLMOptions when an agent is an LLM agent (its ``max_in_flight`` is per actor)."""

    @classmethod
    def for_sweep(
        cls,
        request: _SweepLike,
        episodes: Sequence[Episode],
        run_id: str,
        events_dir: Path | None,
    ) -> RunnerSpec:
        """The spec of a :class:`~cpartnr.runner.sweep.SweepRequest`'s runner."""
        return cls(
            split=str(request.split),
            episode_ids=tuple(e.episode_id for e in episodes),
            sim=request.sim,
            robot=request.robot,
            human=request.human,
            run_id=run_id,
            label=request.label,
            events_dir=events_dir,
            llm=request.llm if request.uses_llm else None,
        )

    def build(self, client: LLMClient | None = None) -> GuardedRunner:
        """Load the split and build the runner (as the sweep's fork workers do)."""
        from cpartnr.agents.policy.goals import GoalCache
        from cpartnr.tasks.dataset import load_dataset

        dataset = load_dataset(self.split)
        wanted = set(self.episode_ids)
        by_id = {e.episode_id: e for e in dataset.episodes if e.episode_id in wanted}
        shared = AgentResources(client, self.llm, goal_cache=GoalCache())
        make = registry_factory(self.robot, self.human, shared)
        return GuardedRunner(
            EpisodeRunner(
                dataset.scenes, by_id, self.sim, make, self.run_id, self.label, self.events_dir
            )
        )

    def __call__(self) -> GuardedRunner:
        """The runner of a scripted sweep."""
        return self.build()


def split_in_flight(total: int, actors: int) -> list[int]:
    """``total`` in-flight slots dealt over at most ``actors`` actors (every share >= 1)."""
    count = max(1, min(actors, total))
    base, extra = divmod(max(total, 1), count)
    return [base + (1 if i < extra else 0) for i in range(count)]


class _Worker:
    """The body of a Ray actor: one runner, chunks of tasks played in its event loop."""

    def __init__(self, factory: RunnerFactory | RunnerSpec, in_flight: int) -> None:
        self._factory = factory
        self._in_flight = max(1, in_flight)
        self._stack = AsyncExitStack()
        llm = isinstance(factory, RunnerSpec) and factory.llm is not None
        # Scripted runners are built now, while the driver still plans; an LLM client
        # needs the actor's event loop, so it is opened with the first chunk.
        self._runner: TaskRunner | None = None if llm else factory()

    async def _ensure(self) -> TaskRunner:
        if self._runner is None:
            from cpartnr.llm.client import open_llm

            spec = self._factory
            assert isinstance(spec, RunnerSpec) and spec.llm is not None
            client = await self._stack.enter_async_context(open_llm(spec.llm))
            self._runner = spec.build(client)
        return self._runner

    def ready(self) -> bool:
        """Answers once the actor is built (the runner of a scripted sweep loaded)."""
        return True

    async def play(self, chunk: list[Task]) -> list[Finished]:
        """Play one chunk, up to ``in_flight`` episodes at once."""
        runner = await self._ensure()
        if self._in_flight == 1:
            return [await runner.run(task) for task in chunk]
        inner = AsyncExecutor(lambda _: runner, self._in_flight)
        return [item async for item in inner.results(chunk)]

    async def close(self) -> None:
        """Close the LLM client, if one was opened."""
        await self._stack.aclose()


class _ObjectRef(Hashable, Protocol):
    """A Ray object reference: the future result of an actor's method."""


class _Method(Protocol):
    def remote(self, *args: object) -> _ObjectRef: ...


class _Actor(Protocol):
    """A handle of a :class:`_Worker` actor: its methods are called with ``.remote``."""

    @property
    def ready(self) -> _Method: ...
    @property
    def play(self) -> _Method: ...
    @property
    def close(self) -> _Method: ...


class _ActorClass(Protocol):
    def remote(self, factory: RunnerFactory | RunnerSpec, in_flight: int) -> _Actor: ...


class _Exceptions(Protocol):
    @property
    def RayActorError(self) -> type[Exception]: ...
    @property
    def RayTaskError(self) -> type[Exception]: ...


class _RayApi(Protocol):
    """The part of the ``ray`` module this executor uses (``ray`` is imported late)."""

    @property
    def exceptions(self) -> _Exceptions: ...
    def is_initialized(self) -> bool: ...
    def init(self, address: str | None = None, **options: object) -> object: ...
    def cluster_resources(self) -> dict[str, float]: ...
    def remote(
        self, *, num_cpus: int, max_concurrency: int
    ) -> Callable[[type[_Worker]], _ActorClass]: ...
    def get(self, refs: list[_ObjectRef], *, timeout: float | None = None) -> list[object]: ...
    def wait(
        self, refs: list[_ObjectRef], *, num_returns: int, timeout: float
    ) -> tuple[list[_ObjectRef], list[_ObjectRef]]: ...
    def kill(self, actor: _Actor) -> None: ...
    def shutdown(self) -> None: ...


def _import_ray() -> _RayApi:
    for name, value in QUIET_ENV.items():
        os.environ.setdefault(name, value)
    try:
        module = importlib.import_module("ray")
    except ImportError:
        from cpartnr.errors import CpartnrError

        raise CpartnrError("the Ray executor needs ray (pip install 'cpartnr[ray]')") from None
    return cast("_RayApi", module)


class RayExecutor:
    """Plays tasks on Ray actors, one per CPU of the cluster.

    Args:
        make_runner: a picklable runner factory: a :class:`RunnerSpec`, or any zero-argument
            callable Ray can pickle (one that closes over the whole dataset works, but ships
            it to every actor).
        address: a running cluster (``ray://host:10001`` or ``host:6379``); None starts a
            local instance with ``num_cpus`` CPUs and stops it on :meth:`close`.
        num_cpus: actors to start (default: every CPU of the cluster).
        chunk_size: tasks per chunk (0: as the fork executor chooses).
    """

    def __init__(
        self,
        make_runner: RunnerFactory | RunnerSpec,
        address: str | None = None,
        num_cpus: int | None = None,
        chunk_size: int = 0,
    ) -> None:
        self._make_runner = make_runner
        self._address = address
        self._num_cpus = num_cpus
        self._chunk = chunk_size
        self._ray: _RayApi | None = None
        self._started_ray = False
        self._local = False
        self._killed = False
        self._processes: list[subprocess.Popen[bytes]] = []
        """A local instance's processes, once taken from Ray (Ctrl-C)."""
        self._actors: list[_Actor] = []

    def _init_ray(self) -> _RayApi:
        ray = _import_ray()
        if ray.is_initialized():
            return ray
        quiet = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
        if self._address is None:
            # "local": a new instance, never a cluster found on the machine.
            ray.init(address="local", num_cpus=self._num_cpus or os.cpu_count() or 1, **quiet)
            self._local = True
        else:
            ray.init(address=self._address, log_to_driver=False, configure_logging=False)
        self._started_ray = True
        # What ray.shutdown imports, imported now, so that a Ctrl-C does not wait for it.
        with contextlib.suppress(ImportError):
            importlib.import_module("ray.dag.compiled_dag_node")
        return ray

    def _shares(self, cpus: int) -> list[int]:
        spec = self._make_runner
        if isinstance(spec, RunnerSpec) and spec.llm is not None:
            return split_in_flight(int(spec.llm.max_in_flight), cpus)
        return [1] * cpus

    def start(self) -> None:
        """Connect to (or start) Ray and build the actors; returns once they are ready."""
        if self._actors:
            return
        ray = self._ray = self._init_ray()
        cpus = self._num_cpus or max(1, int(ray.cluster_resources().get("CPU", 1)))
        actor = ray.remote(num_cpus=1, max_concurrency=1)(_Worker)
        spec = self._make_runner
        for share in self._shares(cpus):
            factory = spec
            if isinstance(spec, RunnerSpec) and spec.llm is not None:
                factory = replace(spec, llm=spec.llm.model_copy(update={"max_in_flight": share}))
            self._actors.append(actor.remote(factory, share))
        self._wait([a.ready.remote() for a in self._actors])

    @property
    def actors(self) -> int:
        """How many actors play (0 before :meth:`start`)."""
        return len(self._actors)

    def _wait(self, refs: list[_ObjectRef]) -> list[object]:
        ray = self._ray
        assert ray is not None
        try:
            return list(ray.get(refs))
        except ray.exceptions.RayActorError as exc:
            raise InfrastructureError(f"a Ray actor died ({exc.__class__.__name__})") from None
        except ray.exceptions.RayTaskError as exc:
            raise RuntimeError(f"a Ray worker failed:\n{exc}") from None

    def _chunks(self, tasks: Sequence[Task]) -> deque[list[Task]]:
        workers = max(1, len(self._actors))
        size = self._chunk or max(1, min(25, len(tasks) // (workers * 8) or 1))
        return deque(list(tasks[i : i + size]) for i in range(0, len(tasks), size))

    async def results(self, tasks: Sequence[Task]) -> AsyncIterator[Finished]:
        """Yield results chunk by chunk as the actors finish them."""
        self.start()
        ray, todo = self._ray, self._chunks(tasks)
        assert ray is not None
        running: dict[_ObjectRef, _Actor] = {}
        for _ in range(PREFETCH):
            for actor in self._actors:
                if todo:
                    running[actor.play.remote(todo.popleft())] = actor
        try:
            while running:
                done: list[_ObjectRef] = []
                while not done:  # in short waits: a Ctrl-C does not wait for a whole chunk
                    done, _ = await asyncio.to_thread(
                        ray.wait, list(running), num_returns=1, timeout=WAIT_S
                    )
                actor = running.pop(done[0])
                if todo:
                    running[actor.play.remote(todo.popleft())] = actor
                for finished in cast("list[Finished]", self._wait(done)[0]):
                    yield finished
        except (asyncio.CancelledError, GeneratorExit):
            # Cancelled (Ctrl-C, in a sweep or the oracle's asyncio.run) or abandoned:
            # the chunks in flight are given up, and close() stops Ray at once.
            self.kill()
            raise

    def kill(self) -> None:
        """Kill the actors at once (Ctrl-C: their episodes in flight are given up).

        :meth:`close` then stops a local instance at once instead of gracefully.
        """
        ray = self._ray
        if ray is None:
            return
        self._killed = True
        for actor in self._actors:
            with contextlib.suppress(Exception):
                ray.kill(actor)
        self._actors = []  # nothing left to close gracefully

    def abort(self) -> None:
        """A second Ctrl-C: SIGKILL to a local instance's processes, no waiting for anything.

        The process exits right after; a cluster given by address keeps running (only the
        actors are killed, by Ray).
        """
        if self._ray is None:
            return
        if self._local and self._started_ray:
            self._processes += detach_local_instance()
            kill_processes(self._processes, wait_s=0.0)
        self.kill()

    def close(self) -> None:
        """Close the actors' clients, stop the actors, and stop Ray if this executor started it."""
        ray = self._ray
        if ray is None:
            return
        if self._actors:
            # A dead actor has nothing left to close.
            with contextlib.suppress(Exception):
                ray.get([a.close.remote() for a in self._actors], timeout=30)
            for actor in self._actors:
                ray.kill(actor)
        self._actors = []
        if self._started_ray:
            if self._killed and self._local:
                # Ctrl-C: the driver disconnects while the instance is up (quick), then the
                # instance is killed rather than stopped process by process.
                self._processes += detach_local_instance()
                ray.shutdown()
                kill_processes(self._processes, wait_s=REAP_S)
            else:
                ray.shutdown()
            self._started_ray = False
        self._ray = None


def ray_executor_for(
    request: _SweepLike,
    episodes: Sequence[Episode],
    run_id: str,
    events_dir: Path | None,
    *,
    address: str | None = None,
    num_cpus: int | None = None,
) -> RayExecutor:
    """The Ray executor of a sweep (what ``make_executor`` returns for ``--executor ray``).

    Raises:
        CpartnrError: LLM agents on the embedded server (``--llm local``).
    """
    spec = RunnerSpec.for_sweep(request, episodes, run_id, events_dir)
    if spec.llm is not None and spec.llm.local:
        from cpartnr.errors import CpartnrError

        raise CpartnrError(
            "--executor ray needs LLM servers given by URL (--llm http://...); "
            "--llm local would start one embedded server per actor"
        )
    return RayExecutor(spec, address=address, num_cpus=num_cpus)
