"""A PettingZoo ``ParallelEnv`` over one episode: each step answers every pending decision.

``parallel_env(split="val", episode_id="val_0003", condition="causal")`` makes it; the
options, observations, ``info``, spaces and rewards are those of the AEC environment
(:mod:`cpartnr.env.aec`). The engine's turns are not PettingZoo's: at an instant only the
agents whose action has ended decide. So a step takes an action for every live agent (as
PettingZoo asks) and hands the engine those of the agents that decide now
(``info["deciding"]``); the others' are ignored, and their observation stays the last one.
Both agents leave ``agents`` together, when the episode is over.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import gymnasium
from pettingzoo import ParallelEnv

from cpartnr.env.common import (
    EpisodeStarter,
    Info,
    check_render_mode,
    end_info,
    percent_complete,
    render,
)
from cpartnr.env.session import RENDER_FPS, RENDER_MODES, Session
from cpartnr.env.spaces import OBSERVATION_MAX_CHARS, TextObservation, ToolCalls, UnicodeText
from cpartnr.errors import CpartnrError
from cpartnr.protocol.actions import parse_call
from cpartnr.protocol.agent import AGENT_IDS, Agent, EpisodeView
from cpartnr.sim.tools import tool_specs

if TYPE_CHECKING:
    from cpartnr.sim.engine import Decision
    from cpartnr.sim.outcome import EpisodeOutcome
    from cpartnr.tasks.models import Episode

Step = tuple[
    dict[str, str],
    dict[str, float],
    dict[str, bool],
    dict[str, bool],
    dict[str, Info],
]


class CpartnrParallelEnv(ParallelEnv):  # type: ignore[misc]  # PettingZoo ships no types
    """The parallel environment (see the module docstring); :func:`parallel_env` makes one.

    Args:
        split: a split under ``tasks/`` or a dataset folder.
        episode_id: the episode (None: drawn at each reset).
        render_mode: ``ansi`` or ``human``.
        controlled: the agents decided through :meth:`step` (default: both).
        others: agents the environment asks itself, by id (an id in neither is idle).
        **options: :class:`~cpartnr.sim.config.SimConfig` fields.
    """

    metadata: dict[str, object] = {  # noqa: RUF012 (PettingZoo's attribute)
        "name": "cpartnr_parallel_v0",
        "render_modes": list(RENDER_MODES),
        "render_fps": RENDER_FPS,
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
        self.render_mode = check_render_mode(render_mode)
        others = dict(others or {})
        ids = controlled if controlled is not None else AGENT_IDS
        self.possible_agents = [a for a in AGENT_IDS if a in ids and a not in others]
        self.session = Session(split, episode_id, tuple(self.possible_agents), others, options)
        condition = self.session.config.condition
        self._observation_spaces = {
            a: UnicodeText(OBSERVATION_MAX_CHARS) for a in self.possible_agents
        }
        self._action_spaces = {a: ToolCalls(tool_specs(a, condition)) for a in self.possible_agents}
        self._starter = EpisodeStarter(self.session)
        self.agents: list[str] = []
        self.outcome: EpisodeOutcome | None = None
        self.episode: Episode | None = None
        self._texts: dict[str, str] = {}
        self._infos: dict[str, Info] = {}
        self._deciding: tuple[Decision, ...] = ()
        self._progress = 0.0

    def observation_space(self, agent: str) -> gymnasium.spaces.Space[str]:
        """The agent's observation space (the same object on every call)."""
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> gymnasium.spaces.Space[str]:
        """The agent's action space (the same object on every call)."""
        return self._action_spaces[agent]

    def reset(
        self, seed: int | None = None, options: dict[str, object] | None = None
    ) -> tuple[dict[str, str], dict[str, Info]]:
        """Start the episode again; ``seed`` is the episode's seed (a reset without one replays)."""
        self.episode = self._starter.start(seed, self._action_spaces.values())
        self.outcome = None
        self.agents = list(self.possible_agents)
        self._texts = dict.fromkeys(self.agents, "")
        self._infos = {a: {"deciding": False, "action_mask": ("Wait[]",)} for a in self.agents}
        self._progress = 0.0
        obs, _, _, _, infos = self._advance()
        return obs, infos

    def step(self, actions: Mapping[str, str]) -> Step:
        """Answer the deciding agents with their actions; run on to the next decisions."""
        if self.session.sim is None:
            raise RuntimeError("call reset() before step()")
        if not self.agents:
            raise RuntimeError("the episode is over: call reset()")
        missing = [d.agent_id for d in self._deciding if d.agent_id not in actions]
        if missing:
            raise CpartnrError(f"no action for {', '.join(missing)}, which must decide now")
        self.session.events = []
        for decision in self._deciding:
            action = actions[decision.agent_id]
            if not isinstance(action, str):
                raise TypeError(
                    f"an action is the text of a tool call, not {type(action).__name__}"
                )
            self.session.answer(decision.agent_id, parse_call(action))
        step = self._advance()
        if self.render_mode == "human":
            render(self.session, "human")
        return step

    def _advance(self) -> Step:
        before = self._progress
        live = list(self.agents)
        self._deciding = self.session.decisions()
        over = not self._deciding
        for agent in live:
            self._infos[agent] = {**self._infos[agent], "deciding": False}
        for decision in self._deciding:
            agent = decision.agent_id
            self._texts[agent] = self.session.text(decision)
            self._infos[agent] = {**self.session.info(decision), "deciding": True}
        if over:
            outcome = self.outcome = self.session.outcome()
            self._progress = float(outcome.metrics.percent_complete)
            self._infos = {a: {**end_info(outcome), "deciding": False} for a in live}
            self.agents = []
        else:
            self._progress = percent_complete(self._infos[self._deciding[0].agent_id])
        truncated = over and self.outcome is not None and self.outcome.metrics.truncated
        obs: dict[str, str] = {a: TextObservation(self._texts[a]) for a in live}
        rewards = dict.fromkeys(live, self._progress - before)
        terminations = dict.fromkeys(live, over and not truncated)
        truncations = dict.fromkeys(live, truncated)
        infos = {a: dict(self._infos[a]) for a in live}
        return obs, rewards, terminations, truncations, infos

    def episode_view(self, agent: str) -> EpisodeView:
        """The view of the episode the engine gave this agent (after :meth:`reset`)."""
        return self.session.view(agent)

    def render_text(self) -> str:
        """The events of the last step, one line each."""
        return "\n".join(self.session.events)

    def render(self) -> str | None:
        """The events of the last step (``ansi``), or print them (``human``)."""
        return render(self.session, self.render_mode)

    def close(self) -> None:
        """Drop the episode (safe to call twice)."""
        self.session.close()


def parallel_env(
    split: str = "val",
    episode_id: str | None = None,
    *,
    render_mode: str | None = None,
    controlled: tuple[str, ...] | None = None,
    others: Mapping[str, Agent] | None = None,
    **options: object,
) -> CpartnrParallelEnv:
    """The parallel environment over one episode of ``split``; options are SimConfig fields."""
    return CpartnrParallelEnv(
        split, episode_id, render_mode=render_mode, controlled=controlled, others=others,
        **options,
    )  # fmt: skip
