"""A Gymnasium environment for one agent of an episode; the environment plays its partner.

``gymnasium.make("cpartnr/Robot-v0", episode_id="val_0003")`` (or ``cpartnr/Human-v0``)
after ``import cpartnr.env``, or ``single_agent_env(role="robot", partner="scripted",
episode_id="val_0003")``: the partner is any registered agent kind
(:mod:`cpartnr.agents.registry`, made with ``partner_options``), an
:class:`~cpartnr.protocol.agent.Agent` object, or None (nobody plays it: it is Done from
the start, and a message wakes it only to answer Done). Spaces, observations, ``info``
and reward are those of :class:`~cpartnr.env.aec.CpartnrEnv`; :func:`vector_env` runs
several episodes side by side (a Gymnasium ``SyncVectorEnv``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, SupportsFloat

import gymnasium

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
from cpartnr.protocol.agent import HUMAN, ROBOT, Agent, EpisodeView, partner_of
from cpartnr.sim.tools import tool_specs

if TYPE_CHECKING:
    from gymnasium.vector import SyncVectorEnv

    from cpartnr.sim.outcome import EpisodeOutcome
    from cpartnr.tasks.models import Episode

ROLES = {"robot": ROBOT, "human": HUMAN, ROBOT: ROBOT, HUMAN: HUMAN}
ENV_IDS = {"robot": "cpartnr/Robot-v0", "human": "cpartnr/Human-v0"}
"""The Gymnasium ids registered by ``import cpartnr.env``, by role."""


class SingleAgentEnv(gymnasium.Env[str, str]):
    """One agent's view of an episode (see the module docstring).

    Args:
        role: ``robot`` or ``human`` (or ``agent_0``/``agent_1``).
        partner: a registered kind, an agent, or None.
        split: a split under ``tasks/`` or a dataset folder.
        episode_id: the episode (None: drawn at each reset).
        partner_options: options of the partner kind's factory.
        render_mode: ``ansi`` or ``human``.
        **options: :class:`~cpartnr.sim.config.SimConfig` fields.
    """

    metadata: dict[str, object] = {"render_modes": list(RENDER_MODES), "render_fps": RENDER_FPS}  # noqa: RUF012

    def __init__(
        self,
        role: str = "robot",
        partner: str | Agent | None = "scripted",
        *,
        split: str = "val",
        episode_id: str | None = None,
        partner_options: Mapping[str, object] | None = None,
        render_mode: str | None = None,
        **options: object,
    ) -> None:
        if role not in ROLES:
            raise CpartnrError(f"role {role!r}: use robot or human")
        check_render_mode(render_mode)
        self.agent_id = ROLES[role]
        partner_id = partner_of(self.agent_id)
        others: dict[str, Agent] = {}
        if isinstance(partner, str):
            from cpartnr.agents import registry

            others[partner_id] = registry.make(partner, partner_id, **dict(partner_options or {}))
        elif partner is not None:
            others[partner_id] = partner
        self.partner = others.get(partner_id)
        self.session = Session(split, episode_id, (self.agent_id,), others, options)
        self.render_mode = render_mode
        self.observation_space = UnicodeText(OBSERVATION_MAX_CHARS)
        self.action_space: ToolCalls = ToolCalls(
            tool_specs(self.agent_id, self.session.config.condition)
        )
        self._starter = EpisodeStarter(self.session)
        self._progress = 0.0
        self._info: Info = {}
        self.outcome: EpisodeOutcome | None = None
        self.episode: Episode | None = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, object] | None = None
    ) -> tuple[str, Info]:
        """Start the episode; ``seed`` is the episode's seed (message-loss draws).

        A reset without a seed keeps the last one, so it replays the same episode.
        """
        super().reset(seed=seed)
        self.episode = self._starter.start(seed, (self.action_space,))
        self.outcome = None
        self._progress = 0.0
        obs, _, _, _, info = self._advance()
        return obs, info

    def step(self, action: str) -> tuple[str, SupportsFloat, bool, bool, Info]:
        """Act; the engine plays on (the partner included) until this agent's next decision."""
        if self.session.sim is None:
            raise RuntimeError("call reset() before step()")
        if self.outcome is not None:
            raise RuntimeError("the episode is over: call reset()")
        if not isinstance(action, str):
            raise TypeError(f"an action is the text of a tool call, not {type(action).__name__}")
        self.session.events = []
        self.session.answer(self.agent_id, parse_call(action))
        step = self._advance()
        if self.render_mode == "human":
            render(self.session, "human")
        return step

    def _advance(self) -> tuple[str, float, bool, bool, Info]:
        before = self._progress
        decisions = self.session.decisions()
        if not decisions:
            outcome = self.outcome = self.session.outcome()
            self._progress = float(outcome.metrics.percent_complete)
            truncated = outcome.metrics.truncated
            return "", self._progress - before, not truncated, truncated, end_info(outcome)
        (decision,) = decisions
        text = self.session.text(decision)
        self._info = self.session.info(decision)
        self._progress = percent_complete(self._info)
        return TextObservation(text), self._progress - before, False, False, self._info

    def episode_view(self) -> EpisodeView:
        """The view of the episode the engine gave this agent (after :meth:`reset`)."""
        return self.session.view(self.agent_id)

    def render(self) -> str | None:
        """The events of the last step (``ansi``), or print them (``human``)."""
        return render(self.session, self.render_mode)

    def close(self) -> None:
        """Drop the episode (safe to call twice)."""
        self.session.close()


def single_agent_env(
    role: str = "robot",
    partner: str | Agent | None = "scripted",
    *,
    split: str = "val",
    episode_id: str | None = None,
    partner_options: Mapping[str, object] | None = None,
    render_mode: str | None = None,
    **options: object,
) -> SingleAgentEnv:
    """The Gymnasium environment of one agent; see :class:`SingleAgentEnv`."""
    return SingleAgentEnv(
        role, partner, split=split, episode_id=episode_id, partner_options=partner_options,
        render_mode=render_mode, **options,
    )  # fmt: skip


def vector_env(
    episode_ids: Sequence[str],
    role: str = "robot",
    partner: str | None = "scripted",
    **kwargs: object,
) -> SyncVectorEnv:
    """Several episodes side by side, one :class:`SingleAgentEnv` each (a ``SyncVectorEnv``).

    Each sub-environment plays its own episode of ``episode_ids`` and starts it again
    when it ends (Gymnasium's autoreset); ``kwargs`` go to every one (split, options).
    """
    from gymnasium.vector import SyncVectorEnv

    if not episode_ids:
        raise CpartnrError("vector_env: give at least one episode id")

    make: Callable[..., gymnasium.Env[str, str]] = gymnasium.make  # options go to the env

    def maker(episode_id: str) -> Callable[[], gymnasium.Env[str, str]]:
        return lambda: make(
            ENV_IDS["human" if ROLES.get(role) == HUMAN else "robot"],
            partner=partner, episode_id=episode_id, **kwargs,
        )  # fmt: skip

    return SyncVectorEnv([maker(e) for e in episode_ids])
