"""A PettingZoo AEC environment over one episode of the testbed.

``env(split="val", episode_id="val_0003", condition="causal", range=5.0)`` makes it; the
keyword options are the fields of :class:`~cpartnr.sim.config.SimConfig`, validated by
it (a bad value is the one-sentence :class:`~cpartnr.errors.CpartnrError` of the
command line). Without ``episode_id`` each reset draws an episode of the split with the
environment's seeded generator.

The engine runs unchanged on a private thread (:mod:`cpartnr.env.bridge`) and asks for
decisions in its own order: agents act at different sim instants, and at one instant in
agent-id order, so :meth:`agent_iter` yields whoever the engine asks next. An agent that
is Done waits (it is not selected) until a message wakes it or the episode ends.

- Observation: the text an LLM agent reads (:mod:`cpartnr.env.views`); ``info`` holds the
  structured view and ``valid_actions``.
- Action: one tool call in the original syntax (``Navigate[table_7]``), parsed by
  :func:`~cpartnr.protocol.actions.parse_call`: a bad text becomes a parse-error
  observation, as for an LLM.
- Reward: the change in percent complete since the agent's previous action (a team
  reward: both agents get every change).
- ``terminated`` when both agents are Done (or an agent's infrastructure failed: see
  ``info["error"]``), ``truncated`` at the step limit.
"""

from __future__ import annotations

import weakref
from collections.abc import Mapping
from typing import Any

import gymnasium
from gymnasium.utils import seeding
from pettingzoo import AECEnv

from cpartnr.agents.llm.prompt import PromptSet
from cpartnr.env.bridge import Decision, Ended, EngineThread, Message, Session
from cpartnr.env.spaces import (
    ACTION_MAX_CHARS,
    OBSERVATION_MAX_CHARS,
    TextObservation,
    UnicodeText,
)
from cpartnr.env.views import observation_info, observation_text
from cpartnr.protocol.actions import parse_call
from cpartnr.protocol.agent import AGENT_IDS, Agent, EpisodeView
from cpartnr.scene.geometry import Geometry
from cpartnr.sim.config import SimConfig
from cpartnr.sim.outcome import EpisodeOutcome
from cpartnr.tasks.dataset import Dataset
from cpartnr.tasks.models import Episode

RENDER_MODES = ("ansi", "human")


def sim_config(options: Mapping[str, Any]) -> SimConfig:
    """The options validated as ``cpartnr play`` validates its flags.

    Raises:
        CpartnrError: a bad value or an unknown option, in one sentence.
    """
    from cpartnr.runner.config import PLAY_SIM, validated

    config: SimConfig = validated(PLAY_SIM, dict(options))
    return config


def load_split(split: str) -> Dataset:
    """A split (``val``) or a dataset folder."""
    from cpartnr.tasks.dataset import load_dataset

    return load_dataset(split)


class CpartnrEnv(AECEnv):  # type: ignore[misc]  # PettingZoo ships no types
    """The AEC environment (see the module docstring); use :func:`env` to make one.

    Args:
        split: a split under ``tasks/`` or a dataset folder.
        episode_id: the episode (None: drawn at each reset).
        render_mode: ``ansi`` (``render()`` returns the step's events) or ``human``
            (each step prints them).
        controlled: the agents decided through :meth:`step` (default: both).
        others: agents the engine asks itself, by id (an id in neither is idle).
        **options: :class:`~cpartnr.sim.config.SimConfig` fields.
    """

    metadata: dict[str, Any] = {  # noqa: RUF012 (PettingZoo's attribute)
        "name": "cpartnr_v0",
        "render_modes": list(RENDER_MODES),
        "is_parallelizable": False,
    }

    def __init__(
        self,
        split: str = "val",
        episode_id: str | None = None,
        *,
        render_mode: str | None = None,
        controlled: tuple[str, ...] | None = None,
        others: Mapping[str, Agent] | None = None,
        **options: Any,
    ) -> None:
        from cpartnr.errors import CpartnrError

        super().__init__()
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise CpartnrError(f"render_mode {render_mode!r}: use one of {', '.join(RENDER_MODES)}")
        self.render_mode = render_mode
        self.config = sim_config(options)
        self.dataset = load_split(split)
        if episode_id is not None:
            self.dataset.episode(episode_id)
        self.episode_id = episode_id
        self._others = dict(others or {})
        ids = controlled if controlled is not None else AGENT_IDS
        self.possible_agents = [a for a in AGENT_IDS if a in ids and a not in self._others]
        self._observation_spaces = {
            a: UnicodeText(OBSERVATION_MAX_CHARS) for a in self.possible_agents
        }
        self._action_spaces = {a: UnicodeText(ACTION_MAX_CHARS) for a in self.possible_agents}
        self._prompts = PromptSet.load()
        self._geometry: dict[str, Geometry] = {}
        self._np_random, _ = seeding.np_random(None)
        self._seed = self.config.seed
        self._thread: EngineThread | None = None
        self._session: Session | None = None
        self.outcome: EpisodeOutcome | None = None
        self.episode: Episode | None = None
        self._clear()

    def _clear(self) -> None:
        self.agents: list[str] = []
        self.rewards: dict[str, float] = {}
        self._cumulative_rewards: dict[str, float] = {}
        self.terminations: dict[str, bool] = {}
        self.truncations: dict[str, bool] = {}
        self.infos: dict[str, dict[str, Any]] = {}
        self._texts: dict[str, str] = {}
        self._seen: set[str] = set()
        self._events: list[str] = []
        self._progress = 0.0
        self._views: dict[str, EpisodeView] = {}

    def observation_space(self, agent: str) -> gymnasium.spaces.Space[str]:
        """The agent's observation space (the same object on every call)."""
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> gymnasium.spaces.Space[str]:
        """The agent's action space (the same object on every call)."""
        return self._action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> None:
        """Start the episode again; ``seed`` is the episode's seed (message-loss draws).

        A reset without a seed keeps the last one, so it replays the same episode.
        """
        if seed is not None:
            self._np_random, _ = seeding.np_random(seed)
            self._seed = seed
        self._stop_session()
        self._clear()
        episode = self._pick_episode()
        self.episode, self.outcome = episode, None
        scene = self.dataset.scene_of(episode)
        config = self.config.model_copy(update={"seed": self._seed})
        self.agents = list(self.possible_agents)
        self.rewards = {a: 0.0 for a in self.agents}
        self._cumulative_rewards = {a: 0.0 for a in self.agents}
        self.terminations = {a: False for a in self.agents}
        self.truncations = {a: False for a in self.agents}
        self.infos = {a: {} for a in self.agents}
        self._texts = {a: "" for a in self.agents}
        self._session = Session(
            self._engine(), scene, episode, config, tuple(self.agents), self._others,
            self._scene_geometry(scene.scene_id, scene),
        )  # fmt: skip
        self._views = self._session.views
        self._progress = self._take(self._session.next())

    def _pick_episode(self) -> Episode:
        if self.episode_id is not None:
            return self.dataset.episode(self.episode_id)
        episodes = self.dataset.episodes
        return episodes[int(self._np_random.integers(len(episodes)))]

    def _scene_geometry(self, scene_id: str, scene: Any) -> Geometry:
        found = self._geometry.get(scene_id)
        if found is None:
            from cpartnr.sim.runtime import SceneGeometry

            found = self._geometry[scene_id] = SceneGeometry(scene)
        return found

    def _engine(self) -> EngineThread:
        if self._thread is None or self._thread.closed:
            self._thread = EngineThread()
            # Also when the environment is dropped mid-episode: the finalizer holds the
            # thread, never the environment.
            weakref.finalize(self, self._thread.close)
        return self._thread

    def _stop_session(self) -> None:
        if self._session is not None:
            self._session.cancel()
            self._session = None

    def step(self, action: str | None) -> None:
        """Act for :attr:`agent_selection`; ``None`` only for an agent that is done."""
        agent = self.agent_selection
        if self.terminations.get(agent) or self.truncations.get(agent):
            self._was_dead_step(action)
            return
        if self._session is None:
            raise RuntimeError("call reset() before step()")
        if not isinstance(action, str):
            raise TypeError(f"an action is the text of a tool call, not {type(action).__name__}")
        call = parse_call(str(action))
        self._cumulative_rewards[agent] = 0.0
        before = self._progress
        step = self.infos[agent].get("step", 0)
        self._events = [f"[{step}] {agent}: {call.text}"]
        self._progress = self._take(self._session.answer(call))
        self.rewards = {a: self._progress - before for a in self.agents}
        self._accumulate_rewards()
        if self.render_mode == "human":
            print(self._render_text())

    def _take(self, message: Message) -> float:
        """Take the engine's next message in; return the percent complete now."""
        session = self._session
        assert session is not None
        if isinstance(message, Decision):
            agent, obs = message.agent_id, message.observation
            view = session.views[agent]
            progress = session.percent_complete()
            first = agent not in self._seen
            self._seen.add(agent)
            self._texts[agent] = observation_text(
                self._prompts, view, obs, first, self.config.list_states
            )
            self.infos[agent] = observation_info(view, obs, progress)
            self.agent_selection = agent
            self._events.append(f"[{obs.step}] {agent} observes: {obs.text or '(nothing yet)'}")
            return progress
        self._stop_session()
        if not isinstance(message, Ended):
            raise message.error
        return self._end(message.outcome)

    def _end(self, outcome: EpisodeOutcome) -> float:
        m = outcome.metrics
        self.outcome = outcome
        for agent in self.agents:
            if m.truncated:
                self.truncations[agent] = True
            else:
                self.terminations[agent] = True
            self.infos[agent] = {
                "success": m.success,
                "percent_complete": m.percent_complete,
                "sim_steps": m.sim_steps,
                "planning_cycles": dict(m.planning_cycles),
                "error": outcome.error,
                "valid_actions": [],
            }
        self.agent_selection = self.agents[0]
        how = "truncated at the step limit" if m.truncated else "over"
        self._events.append(
            f"[{m.sim_steps}] episode {how}: success {m.success}, "
            f"percent_complete {m.percent_complete:.2f}"
        )
        return float(m.percent_complete)

    def observe(self, agent: str) -> str:
        """The text of the agent's latest observation ("" before its first)."""
        return TextObservation(self._texts.get(agent, ""))

    def episode_view(self, agent: str) -> EpisodeView:
        """The view of the episode the engine gave this agent (after :meth:`reset`)."""
        return self._views[agent]

    def _render_text(self) -> str:
        return "\n".join(self._events)

    def render(self) -> str | None:
        """The events of the last step (``ansi``), or print them (``human``)."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() without a render_mode: pass render_mode='ansi'")
            return None
        text = self._render_text()
        if self.render_mode == "human":
            print(text)
            return None
        return text

    def close(self) -> None:
        """Stop the episode and the engine's thread (safe to call twice)."""
        self._stop_session()
        if self._thread is not None:
            self._thread.close()
            self._thread = None


def env(
    split: str = "val",
    episode_id: str | None = None,
    *,
    render_mode: str | None = None,
    **options: Any,
) -> CpartnrEnv:
    """The AEC environment over one episode of ``split``; options are SimConfig fields."""
    return CpartnrEnv(split, episode_id, render_mode=render_mode, **options)
