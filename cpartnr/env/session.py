"""One episode as the environments see it: the stepping engine, its partners, its texts.

:class:`Session` holds what an environment keeps across episodes (the options, the
split, the prompts, one geometry per scene) and plays each episode on a
:class:`~cpartnr.sim.engine.Simulation`, stepped from the caller's own thread: no thread,
no queue, no second evaluator (the reward reads the engine's own). The agents it asks
itself (a scripted partner, an agent object) answer their decisions in
:meth:`Session.decisions` before the caller's are returned; the caller answers its own
with :meth:`Session.answer`.

An agent's ``act`` is a coroutine. Where the caller's thread runs no event loop it runs on
a private loop (made once, closed by :meth:`Session.close`). Where one runs (Jupyter) it
must end without awaiting, as the scripted, script and oracle agents' do: the running
loop is blocked in the caller's ``step``, and asyncio allows one loop per thread. An LLM
partner there is stepped from async code instead, on :class:`~cpartnr.sim.engine.Simulation`.
"""

from __future__ import annotations

import asyncio
import weakref
from collections.abc import Coroutine, Mapping
from typing import TYPE_CHECKING

from cpartnr.agents.llm.prompt import PromptSet
from cpartnr.env.views import Info, observation_info, observation_text
from cpartnr.errors import CpartnrError, InfrastructureError
from cpartnr.protocol.actions import Action
from cpartnr.protocol.agent import Agent, EpisodeView, LogsCalls
from cpartnr.sim.config import SimConfig
from cpartnr.sim.engine import Decision, Simulation

if TYPE_CHECKING:
    from cpartnr.scene.geometry import Geometry
    from cpartnr.scene.models import Scene
    from cpartnr.sim.outcome import EpisodeOutcome
    from cpartnr.tasks.dataset import Dataset
    from cpartnr.tasks.models import Episode

RENDER_MODES = ("ansi", "human")
RENDER_FPS = 4
"""Steps a second of ``human`` rendering, as Gymnasium asks every environment to declare
(the text of each step is printed at once; nothing waits)."""


def sim_config(options: Mapping[str, object]) -> SimConfig:
    """The options validated as ``cpartnr play`` validates its flags.

    Raises:
        CpartnrError: a bad value or an unknown option, in one sentence.
    """
    from cpartnr.runner.config import PLAY_SIM, validated_as

    return validated_as(SimConfig, PLAY_SIM, dict(options))


def load_split(split: str) -> Dataset:
    """A split (``val``) or a dataset folder."""
    from cpartnr.tasks.dataset import load_dataset

    return load_dataset(split)


def _finish(coro: Coroutine[object, None, Action]) -> Action | None:
    """The coroutine's result if it ends without awaiting; None (and still open) if it awaits."""
    try:
        coro.send(None)
    except StopIteration as stop:
        action: Action = stop.value
        return action
    return None


class Session:
    """The environments' episode driver (see the module docstring).

    Args:
        split: a split under ``tasks/`` or a dataset folder.
        episode_id: the episode (None: drawn by the caller at each start).
        controlled: the agent ids the caller answers.
        others: agents answered here, by id (an id in neither is idle: Done from the start).
        options: :class:`~cpartnr.sim.config.SimConfig` fields, and ``list_states``.
    """

    def __init__(
        self,
        split: str,
        episode_id: str | None,
        controlled: tuple[str, ...],
        others: Mapping[str, Agent],
        options: Mapping[str, object],
    ) -> None:
        given = dict(options)
        listed = given.pop("list_states", False)
        if not isinstance(listed, bool):
            raise CpartnrError(f"list_states: give true or false, not {listed!r}")
        self.list_states = listed
        """List object states in the observation texts (as an LLM agent's option does)."""
        self.config = sim_config(given)
        self.dataset = load_split(split)
        if episode_id is not None:
            self.dataset.episode(episode_id)
        self.episode_id = episode_id
        self.controlled = controlled
        self.others = dict(others)
        self.prompts = PromptSet.load()
        self.sim: Simulation | None = None
        self.episode: Episode | None = None
        self.events: list[str] = []
        """What happened since the last answer, one line each (``render``)."""
        self._geometry: dict[str, Geometry] = {}
        self._seen: set[str] = set()
        self._loop: asyncio.AbstractEventLoop | None = None

    # --- an episode -------------------------------------------------------------------

    def start(self, episode: Episode, seed: int) -> None:
        """Start ``episode`` with this seed (its message-loss draws)."""
        scene = self.dataset.scene_of(episode)
        config = self.config.replace(seed=seed)
        players = (*self.controlled, *self.others)
        sim = Simulation(
            scene, episode, config, players=players, geometry=self._scene_geometry(scene)
        )
        for agent_id, agent in self.others.items():
            if agent_id in sim.views:
                agent.reset(sim.views[agent_id])
        self.sim, self.episode = sim, episode
        self._seen = set()
        self.events = []

    def _scene_geometry(self, scene: Scene) -> Geometry:
        found = self._geometry.get(scene.scene_id)
        if found is None:
            from cpartnr.sim.runtime import SceneGeometry

            found = self._geometry[scene.scene_id] = SceneGeometry(scene)
        return found

    @property
    def running(self) -> Simulation:
        """The episode being played.

        Raises:
            RuntimeError: no episode was started (call ``reset()`` first).
        """
        if self.sim is None:
            raise RuntimeError("call reset() before step()")
        return self.sim

    def decisions(self) -> tuple[Decision, ...]:
        """The caller's pending decisions (agent-id order); empty once the episode is over.

        The decisions of the agents answered here are answered first, whenever they come.
        """
        sim = self.running
        while batch := sim.pending:
            mine = tuple(d for d in batch if d.agent_id not in self.others)
            for decision in batch:
                if decision.agent_id in self.others:
                    self._answer_other(sim, decision)
            if mine:
                return mine
        return ()

    def _answer_other(self, sim: Simulation, decision: Decision) -> None:
        agent = self.others[decision.agent_id]
        try:
            action = self.run(agent.act(decision.observation))
        except InfrastructureError as exc:
            sim.fail(decision.agent_id, str(exc))
            return
        calls = agent.drain_calls() if isinstance(agent, LogsCalls) else ()
        sim.answer(decision.agent_id, action, calls)

    def answer(self, agent_id: str, action: Action) -> None:
        """Answer the caller's pending decision of ``agent_id``."""
        sim = self.running
        self.events.append(f"[{sim.now}] {agent_id}: {action.text}")
        sim.answer(agent_id, action)

    def view(self, agent_id: str) -> EpisodeView:
        """The view of the episode the engine gave this agent."""
        return self.running.views[agent_id]

    def text(self, decision: Decision) -> str:
        """The text an LLM agent would read for this decision (the task text the first time).

        Asking for it presents the decision: its observation joins :attr:`events`.
        """
        obs = decision.observation
        self.events.append(
            f"[{obs.step}] {decision.agent_id} observes: {obs.text or '(nothing yet)'}"
        )
        first = decision.agent_id not in self._seen
        self._seen.add(decision.agent_id)
        return observation_text(
            self.prompts,
            self.view(decision.agent_id),
            decision.observation,
            first,
            self.list_states,
        )

    def info(self, decision: Decision) -> Info:
        """The structured view of this decision, with ``valid_actions`` and ``action_mask``."""
        view, observation = self.view(decision.agent_id), decision.observation
        return observation_info(view, observation, self.running.percent_complete())

    def outcome(self) -> EpisodeOutcome:
        """The engine's outcome, once the episode is over."""
        outcome = self.running.outcome()
        m = outcome.metrics
        how = "truncated at the step limit" if m.truncated else "over"
        self.events.append(
            f"[{m.sim_steps}] episode {how}: success {m.success}, "
            f"percent_complete {m.percent_complete:.2f}"
        )
        return outcome

    # --- coroutines from sync code ----------------------------------------------------

    def run(self, coro: Coroutine[object, None, Action]) -> Action:
        """Run an agent's ``act`` to its end (see the module docstring)."""
        try:
            asyncio.get_running_loop()
        except RuntimeError:
            if self._loop is None or self._loop.is_closed():
                self._loop = asyncio.new_event_loop()
                weakref.finalize(self, self._loop.close)  # also if never closed
            return self._loop.run_until_complete(coro)
        # A loop runs on this thread: an act that never awaits ends in place; one that
        # awaits would need that loop, which is blocked in this very call.
        done = _finish(coro)
        if done is None:
            coro.close()
            raise CpartnrError(
                "a partner that awaits (an LLM agent) cannot answer inside a running event "
                "loop; step the engine from async code instead (cpartnr.sim.engine.Simulation)"
            )
        return done

    def close(self) -> None:
        """Drop the episode and the private loop (safe to call twice)."""
        self.sim = None
        if self._loop is not None and not self._loop.is_closed():
            self._loop.close()
        self._loop = None
