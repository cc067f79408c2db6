"""A Gymnasium environment for one agent of an episode; the engine plays its partner.

``single_agent_env(role="robot", partner="scripted", episode_id="val_0003")``: the
partner is any registered agent kind (:mod:`cpartnr.agents.registry`, made with
``partner_options``), an :class:`~cpartnr.protocol.agent.Agent` object, or None (nobody
plays it: it is Done from the start, and a message wakes it only to answer Done). Spaces,
observations, ``info`` and reward are those of :class:`~cpartnr.env.aec.CpartnrEnv`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, SupportsFloat

import gymnasium

from cpartnr.env.aec import RENDER_MODES, CpartnrEnv
from cpartnr.env.spaces import TextObservation
from cpartnr.errors import CpartnrError
from cpartnr.protocol.agent import HUMAN, ROBOT, Agent, partner_of

ROLES = {"robot": ROBOT, "human": HUMAN, ROBOT: ROBOT, HUMAN: HUMAN}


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

    metadata: dict[str, Any] = {"render_modes": list(RENDER_MODES)}  # noqa: RUF012

    def __init__(
        self,
        role: str = "robot",
        partner: str | Agent | None = "scripted",
        *,
        split: str = "val",
        episode_id: str | None = None,
        partner_options: Mapping[str, Any] | None = None,
        render_mode: str | None = None,
        **options: Any,
    ) -> None:
        if role not in ROLES:
            raise CpartnrError(f"role {role!r}: use robot or human")
        self.agent_id = ROLES[role]
        partner_id = partner_of(self.agent_id)
        others: dict[str, Agent] = {}
        if isinstance(partner, str):
            from cpartnr.agents import registry

            others[partner_id] = registry.make(partner, partner_id, **dict(partner_options or {}))
        elif partner is not None:
            others[partner_id] = partner
        self.partner = others.get(partner_id)
        self.aec = CpartnrEnv(
            split, episode_id, render_mode=render_mode, controlled=(self.agent_id,),
            others=others, **options,
        )  # fmt: skip
        self.render_mode = render_mode
        self.observation_space = self.aec.observation_space(self.agent_id)
        self.action_space = self.aec.action_space(self.agent_id)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[str, dict[str, Any]]:
        """Start the episode; ``seed`` is the episode's seed (message-loss draws)."""
        super().reset(seed=seed)
        self.aec.reset(seed=seed, options=options)
        obs, _, _, _, info = self.aec.last()
        return TextObservation(obs or ""), info

    def step(self, action: str) -> tuple[str, SupportsFloat, bool, bool, dict[str, Any]]:
        """Act; the engine plays on (the partner included) until this agent's next decision."""
        self.aec.step(action)
        obs, reward, terminated, truncated, info = self.aec.last()
        return TextObservation(obs or ""), float(reward), terminated, truncated, info

    def render(self) -> str | None:
        """The events of the last step (``ansi``), or print them (``human``)."""
        return self.aec.render()

    def close(self) -> None:
        """Stop the episode and the engine's thread (safe to call twice)."""
        self.aec.close()

    @property
    def outcome(self) -> Any:
        """The :class:`~cpartnr.sim.outcome.EpisodeOutcome` once the episode is over."""
        return self.aec.outcome


def single_agent_env(
    role: str = "robot",
    partner: str | Agent | None = "scripted",
    **kwargs: Any,
) -> SingleAgentEnv:
    """The Gymnasium environment of one agent; see :class:`SingleAgentEnv`."""
    return SingleAgentEnv(role, partner, **kwargs)
