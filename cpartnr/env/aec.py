"""A PettingZoo AEC environment over one episode of the testbed.

``env(split="val", episode_id="val_0003", condition="causal", range=5.0)`` makes it; the
keyword options are the fields of :class:`~cpartnr.sim.config.SimConfig`, validated by
it (a bad value is the one-sentence :class:`~cpartnr.errors.CpartnrError` of the
command line). Without ``episode_id`` each reset draws an episode of the split with the
environment's seeded generator.

It steps the engine itself (:class:`~cpartnr.sim.engine.Simulation`, through
:class:`~cpartnr.env.session.Session`), in the engine's own order: agents act at
different sim instants, and at one instant in agent-id order, so :meth:`agent_iter`
yields whoever decides next. An agent that is Done waits (it is not selected) until a
message wakes it or the episode ends.

- Observation: the text an LLM agent reads (:mod:`cpartnr.env.views`); ``info`` holds the
  structured view, ``valid_actions`` and ``action_mask`` (the same calls, for
  ``action_space(agent).sample(mask=...)``).
- Action: one tool call in the original syntax (``Navigate[table_7]``), parsed by
  :func:`~cpartnr.protocol.actions.parse_call`: a bad text becomes a parse-error
  observation, as for an LLM. The space is :class:`~cpartnr.env.spaces.ToolCalls`.
- Reward: the change in percent complete since the agent's previous action (a team
  reward: both agents get every change).
- ``terminated`` when both agents are Done (or an agent's infrastructure failed: see
  ``info["error"]``), ``truncated`` at the step limit.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import gymnasium
from pettingzoo import AECEnv

from cpartnr.env.common import (
    EpisodeStarter,
    Info,
    check_render_mode,
    end_info,
    percent_complete,
    render,
)
from cpartnr.env.common import episode_names as episode_names  # re-exported
from cpartnr.env.session import RENDER_FPS, RENDER_MODES, Session
from cpartnr.env.spaces import OBSERVATION_MAX_CHARS, TextObservation, ToolCalls, UnicodeText
from cpartnr.protocol.actions import parse_call
from cpartnr.protocol.agent import AGENT_IDS, Agent, EpisodeView
from cpartnr.sim.tools import tool_specs

if TYPE_CHECKING:
    from cpartnr.sim.engine import Decision
    from cpartnr.sim.outcome import EpisodeOutcome
    from cpartnr.tasks.models import Episode


class CpartnrEnv(AECEnv):  # type: ignore[misc]  # PettingZoo ships no types
    """The AEC environment (see the module docstring); use :func:`env` to make one.

    Args:
        split: a split under ``tasks/`` or a dataset folder.
        episode_id: the episode (None: drawn at each reset).
        render_mode: ``ansi`` (``render()`` returns the step's events) or ``human``
            (each step prints them).
        controlled: the agents decided through :meth:`step` (default: both).
        others: agents the environment asks itself, by id (an id in neither is idle).
        **options: :class:`~cpartnr.sim.config.SimConfig` fields.
    """

    metadata: dict[str, object] = {  # noqa: RUF012 (PettingZoo's attribute)
        "name": "cpartnr_v0",
        "render_modes": list(RENDER_MODES),
        "render_fps": RENDER_FPS,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        split: str = "val",
        episode_id: str | None = None,
        *,
        render_mode: str | None = None,
        controlled: tuple[str, ...] | None = None,
        others: Mapping[str, Agent] | None = None,
        **options: object,
    ) -> None:
        super().__init__()
        self.render_mode = check_render_mode(render_mode)
        others = dict(others or {})
        ids = controlled if controlled is not None else AGENT_IDS
        self.possible_agents = [a for a in AGENT_IDS if a in ids and a not in others]
        self.session = Session(split, episode_id, tuple(self.possible_agents), others, options)
        self.config = self.session.config
        condition = self.config.condition
        self._observation_spaces = {
            a: UnicodeText(OBSERVATION_MAX_CHARS) for a in self.possible_agents
        }
        self._action_spaces = {a: ToolCalls(tool_specs(a, condition)) for a in self.possible_agents}
        self._starter = EpisodeStarter(self.session)
        self.outcome: EpisodeOutcome | None = None
        self.episode: Episode | None = None
        self._clear()

    def _clear(self) -> None:
        self.agents: list[str] = []
        self.rewards: dict[str, float] = {}
        self._cumulative_rewards: dict[str, float] = {}
        self.terminations: dict[str, bool] = {}
        self.truncations: dict[str, bool] = {}
        self.infos: dict[str, Info] = {}
        self._texts: dict[str, str] = {}
        self._queue: list[Decision] = []
        self._progress = 0.0

    def observation_space(self, agent: str) -> gymnasium.spaces.Space[str]:
        """The agent's observation space (the same object on every call)."""
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> gymnasium.spaces.Space[str]:
        """The agent's action space (the same object on every call)."""
        return self._action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict[str, object] | None = None) -> None:
        """Start the episode again; ``seed`` is the episode's seed (message-loss draws).

        A reset without a seed keeps the last one, so it replays the same episode.
        """
        self._clear()
        self.episode = self._starter.start(seed, self._action_spaces.values())
        self.outcome = None
        self.agents = list(self.possible_agents)
        self.rewards = {a: 0.0 for a in self.agents}
        self._cumulative_rewards = {a: 0.0 for a in self.agents}
        self.terminations = {a: False for a in self.agents}
        self.truncations = {a: False for a in self.agents}
        self.infos = {a: {} for a in self.agents}
        self._texts = {a: "" for a in self.agents}
        self._progress = self._next()

    def _next(self) -> float:
        """Select the next agent to decide; return the percent complete now."""
        if not self._queue:
            self._queue = list(self.session.decisions())
        if not self._queue:
            return self._end(self.session.outcome())
        decision = self._queue.pop(0)
        agent = decision.agent_id
        self._texts[agent] = self.session.text(decision)
        self.infos[agent] = self.session.info(decision)
        self.agent_selection = agent
        return percent_complete(self.infos[agent])

    def step(self, action: str | None) -> None:
        """Act for :attr:`agent_selection`; ``None`` only for an agent that is done."""
        agent = self.agent_selection
        if self.terminations.get(agent) or self.truncations.get(agent):
            self._was_dead_step(action)
            return
        if self.session.sim is None:
            raise RuntimeError("call reset() before step()")
        if not isinstance(action, str):
            raise TypeError(f"an action is the text of a tool call, not {type(action).__name__}")
        self._cumulative_rewards[agent] = 0.0
        before = self._progress
        self.session.events = []
        self.session.answer(agent, parse_call(action))
        self._progress = self._next()
        self.rewards = {a: self._progress - before for a in self.agents}
        self._accumulate_rewards()
        if self.render_mode == "human":
            render(self.session, "human")

    def _end(self, outcome: EpisodeOutcome) -> float:
        self.outcome = outcome
        for agent in self.agents:
            if outcome.metrics.truncated:
                self.truncations[agent] = True
            else:
                self.terminations[agent] = True
            self.infos[agent] = end_info(outcome)
        self.agent_selection = self.agents[0]
        return float(outcome.metrics.percent_complete)

    def observe(self, agent: str) -> str:
        """The text of the agent's latest observation ("" before its first)."""
        return TextObservation(self._texts.get(agent, ""))

    def episode_view(self, agent: str) -> EpisodeView:
        """The view of the episode the engine gave this agent (after :meth:`reset`)."""
        return self.session.view(agent)

    def render(self) -> str | None:
        """The events of the last step (``ansi``), or print them (``human``)."""
        return render(self.session, self.render_mode)

    def close(self) -> None:
        """Drop the episode (safe to call twice)."""
        self.session.close()


def env(
    split: str = "val",
    episode_id: str | None = None,
    *,
    render_mode: str | None = None,
    controlled: tuple[str, ...] | None = None,
    others: Mapping[str, Agent] | None = None,
    **options: object,
) -> CpartnrEnv:
    """The AEC environment over one episode of ``split``; options are SimConfig fields."""
    return CpartnrEnv(
        split, episode_id, render_mode=render_mode, controlled=controlled, others=others,
        **options,
    )  # fmt: skip
