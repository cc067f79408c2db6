"""The engine plays on, its decisions answered from outside: a thread, a loop, a queue.

The engine (:func:`cpartnr.sim.engine.run_episode`) owns its loop and calls
``agent.act``; an environment is the other way round: the caller owns the loop and
calls ``step``. :class:`EngineThread` runs a private event loop on a daemon thread (so
an environment also works where the caller's thread already runs a loop: Jupyter), and
:class:`Session` plays one episode there with a :class:`ProxyAgent` for every agent the
caller controls. A proxy's ``act`` puts a :class:`Decision` on the session's queue and
awaits a future that :meth:`Session.answer` resolves from the caller's thread; the
caller then blocks on the queue until the next decision, or the episode's end
(:class:`Ended`), or its failure (:class:`Failed`).

Only one side runs at a time: while the caller reads a decision the engine awaits the
answer, so the engine's objects (the agent's world graph, the runtime the probe sees)
are never read and written at once.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import queue
import threading
from collections.abc import Coroutine, Mapping
from dataclasses import dataclass
from typing import Any

from cpartnr.protocol.actions import Action
from cpartnr.protocol.agent import Agent, AgentUsage, EpisodeView, Observation
from cpartnr.scene.geometry import Geometry
from cpartnr.scene.models import Scene
from cpartnr.sim.config import SimConfig
from cpartnr.sim.outcome import EpisodeOutcome
from cpartnr.sim.runtime import Runtime
from cpartnr.tasks.evaluation import Evaluator
from cpartnr.tasks.models import Episode

_STOP_TIMEOUT_S = 5.0


class EngineThread:
    """A private event loop running on its own daemon thread until :meth:`close`."""

    def __init__(self) -> None:
        self.loop = asyncio.new_event_loop()
        self.thread = threading.Thread(target=self._run, name="cpartnr-env", daemon=True)
        self.thread.start()

    def _run(self) -> None:
        asyncio.set_event_loop(self.loop)
        self.loop.run_forever()

    def submit(self, coro: Coroutine[Any, Any, None]) -> concurrent.futures.Future[None]:
        """Run a coroutine on the loop."""
        return asyncio.run_coroutine_threadsafe(coro, self.loop)

    @property
    def closed(self) -> bool:
        """Whether the loop is gone."""
        return self.loop.is_closed() or not self.thread.is_alive()

    def close(self) -> None:
        """Cancel what still runs, stop the loop and join the thread (safe to call twice).

        Called from the loop's own thread (a garbage collection may run there), it only
        cancels and stops: the thread then ends by itself.
        """
        if self.loop.is_closed():
            return
        if threading.current_thread() is self.thread:
            for task in asyncio.all_tasks(self.loop):
                task.cancel()
            self.loop.stop()
            return
        if self.thread.is_alive():
            # If the loop does not answer in time, what is left dies with the daemon thread.
            with contextlib.suppress(concurrent.futures.TimeoutError, RuntimeError):
                self.submit(_cancel_all()).result(timeout=_STOP_TIMEOUT_S)
            self.loop.call_soon_threadsafe(self.loop.stop)
            self.thread.join(timeout=_STOP_TIMEOUT_S)
        if not self.thread.is_alive():
            self.loop.close()


async def _cancel_all() -> None:
    current = asyncio.current_task()
    tasks = [t for t in asyncio.all_tasks() if t is not current]
    for task in tasks:
        task.cancel()
    await asyncio.gather(*tasks, return_exceptions=True)


@dataclass(frozen=True)
class Decision:
    """An agent the caller controls must act on this observation."""

    agent_id: str
    observation: Observation


@dataclass(frozen=True)
class Ended:
    """The episode is over."""

    outcome: EpisodeOutcome


@dataclass(frozen=True)
class Failed:
    """The episode raised (an agent's bug, an engine error); re-raised in the caller."""

    error: BaseException


Message = Decision | Ended | Failed


class ProxyAgent:
    """An agent whose decisions are made outside the engine, through its session."""

    kind = "env"

    def __init__(self, agent_id: str, session: Session) -> None:
        self.agent_id = agent_id
        self.session = session

    def reset(self, view: EpisodeView) -> None:
        """Keep the view: the caller may want it (:attr:`Session.views`)."""
        self.session.views[self.agent_id] = view

    async def act(self, observation: Observation) -> Action:
        """Hand the observation over and wait for the caller's action."""
        return await self.session.decide(self.agent_id, observation)

    def usage(self) -> AgentUsage:
        """No LLM of ours."""
        return AgentUsage()


class Session:
    """One episode played on an :class:`EngineThread`, its controlled agents answered from outside.

    Args:
        thread: where the engine runs.
        scene: the house.
        episode: the task.
        config: the episode's options.
        controlled: the agent ids whose decisions come from :meth:`answer`.
        others: agents the engine asks itself (an id in neither is idle: Done from the start).
        geometry: the scene's shared geometry.
    """

    def __init__(
        self,
        thread: EngineThread,
        scene: Scene,
        episode: Episode,
        config: SimConfig,
        controlled: tuple[str, ...],
        others: Mapping[str, Agent],
        geometry: Geometry | None = None,
    ) -> None:
        self.episode = episode
        self.views: dict[str, EpisodeView] = {}
        self.evaluator: Evaluator | None = None
        self._inbox: queue.SimpleQueue[Message] = queue.SimpleQueue()
        self._loop = thread.loop
        self._waiting: asyncio.Future[Action] | None = None
        self._turn = asyncio.Lock()  # the engine asks both agents of an instant at once
        agents: dict[str, Agent] = dict(others)
        agents.update({aid: ProxyAgent(aid, self) for aid in controlled})
        self._future = thread.submit(self._play(scene, episode, agents, config, geometry))

    async def _play(
        self,
        scene: Scene,
        episode: Episode,
        agents: Mapping[str, Agent],
        config: SimConfig,
        geometry: Geometry | None,
    ) -> None:
        from cpartnr.sim.engine import run_episode

        try:
            outcome = await run_episode(
                scene, episode, agents, config, geometry=geometry, probe=self._probe
            )
        except asyncio.CancelledError:
            raise
        except BaseException as exc:  # a bug anywhere must reach the caller, not hang it
            self._inbox.put(Failed(exc))
            return
        self._inbox.put(Ended(outcome))

    def _probe(self, kind: str, rt: Runtime, agent_id: str) -> None:
        # Our own evaluator follows the true state, for the reward between decisions.
        if self.evaluator is None:
            self.evaluator = Evaluator(
                self.episode, rt.state, rt.now, rules=rt.config.evaluation_rules
            )
        if kind == "change":
            self.evaluator.update(rt.state, rt.now, agent_id)

    def percent_complete(self) -> float:
        """The share of the task done so far (call while the engine waits)."""
        return 0.0 if self.evaluator is None else self.evaluator.result().percent_complete

    async def decide(self, agent_id: str, observation: Observation) -> Action:
        """(On the engine's loop) hand a decision to the caller and await its action."""
        async with self._turn:  # one decision at a time, in the order asked (agent id)
            waiting: asyncio.Future[Action] = asyncio.get_running_loop().create_future()
            self._waiting = waiting
            self._inbox.put(Decision(agent_id, observation))
            return await waiting

    def next(self) -> Message:
        """Block until the engine asks for a decision, or the episode ends or fails."""
        return self._inbox.get()

    def answer(self, action: Action) -> Message:
        """Give the pending decision its action; block until the next message."""
        waiting, self._waiting = self._waiting, None
        if waiting is None:
            raise RuntimeError("no decision is pending")
        self._loop.call_soon_threadsafe(_resolve, waiting, action)
        return self._inbox.get()

    def cancel(self) -> None:
        """Stop the episode where it stands (its task is cancelled on the loop)."""
        self._future.cancel()


def _resolve(future: asyncio.Future[Action], action: Action) -> None:
    if not future.done():
        future.set_result(action)
