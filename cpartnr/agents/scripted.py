"""Scripted communicative agents: a structured-goal baseline for the robot and the human.

These agents read the episode's *structured evaluation* (its propositions and
constraints), not the instruction: they are a baseline that knows exactly what counts,
unlike the LLM agents, which read the instruction in words. Apart from that they play by
the same rules: they act only on their own world graph and observations (never the true
state), explore to find objects, open containers, fetch and place, respect the temporal
order, and leave the human-only skills to the human.

Communication is a policy with parameters (:class:`~cpartnr.agents.policy.comm.CommPolicy`):
claims before fetching, announcements of finished prerequisites, requests for skills the
robot lacks, "I am finished" before stopping; and a reaction to each feedback mode
(opaque: carry on; binary: wait and retry; causal: walk towards where the partner was
last heard of and retry; traceable: walk to the reported room and retry).

The policies are deterministic: they draw no random numbers, and every tie breaks by a
fixed order (list order, then name), so the same episode gives the same actions.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from cpartnr.agents.policy.comm import CommPolicy
from cpartnr.agents.policy.goals import GoalCache
from cpartnr.agents.policy.human import HumanPolicy
from cpartnr.agents.policy.plan import Planner
from cpartnr.agents.policy.robot import RobotPolicy
from cpartnr.errors import CpartnrError
from cpartnr.protocol.actions import Action
from cpartnr.protocol.agent import ROBOT, AgentUsage, EpisodeView, Observation

_COMM_FIELDS = frozenset(f.name for f in dataclasses.fields(CommPolicy))
HUMAN_SEARCH_ROOMS = 5
"""Rooms the human explores on its own initiative; the robot owns the task and searches all."""


class ScriptedAgent:
    """A scripted agent; its role (robot or human) comes from the episode view."""

    kind = "scripted"

    def __init__(
        self,
        agent_id: str,
        comm: CommPolicy,
        use_rearrange: bool = True,
        search_rooms: int | None = None,
        goal_cache: GoalCache | None = None,
    ) -> None:
        self.agent_id = agent_id
        self.goal_cache = goal_cache
        self.comm = comm
        self.use_rearrange = use_rearrange
        self.search_rooms = search_rooms
        self._policy: Planner | None = None

    def reset(self, view: EpisodeView) -> None:
        """Start a new episode: compile its subgoals, forget everything else."""
        role = RobotPolicy if view.is_robot else HumanPolicy
        # The robot sees what the human sees and does, so its beliefs stay fresh; the human's
        # go stale when the robot moves things, so it looks before it carries.
        look_first = not view.is_robot
        self._policy = role(
            view, self.comm, self.use_rearrange, self.search_rooms, look_first, self.goal_cache
        )

    async def act(self, observation: Observation) -> Action:
        """One planning cycle: a policy call, no waiting."""
        if self._policy is None:
            raise RuntimeError("ScriptedAgent.act called before reset")
        return self._policy.decide(observation)

    def usage(self) -> AgentUsage:
        """No LLM: all zeros."""
        return AgentUsage()


def make_scripted(agent_id: str, **options: Any) -> ScriptedAgent:
    """The registry's factory for kind ``scripted``.

    Args:
        agent_id: ``agent_0`` (robot) or ``agent_1`` (human).
        **options: ``comm`` (a :class:`CommPolicy`), or any of its fields by name
            (e.g. ``binary_retries=3``); ``use_rearrange`` (default True);
            ``search_rooms``: how many rooms the agent explores before it leaves unfound
            objects to its partner (robot: all, human: :data:`HUMAN_SEARCH_ROOMS`);
            ``goal_cache``: a :class:`GoalCache` shared by the agents of one process; ``seed`` is
            accepted for symmetry with other kinds and unused (the policy draws nothing).

    Raises:
        CpartnrError: for an option the scripted agents do not have.
    """
    comm = options.pop("comm", None)
    use_rearrange = bool(options.pop("use_rearrange", True))
    default_budget = None if agent_id == ROBOT else HUMAN_SEARCH_ROOMS
    search_rooms = options.pop("search_rooms", default_budget)
    goal_cache = options.pop("goal_cache", None)
    options.pop("seed", None)
    fields = {k: options.pop(k) for k in list(options) if k in _COMM_FIELDS}
    if options:
        raise CpartnrError(f"unknown scripted agent option(s): {', '.join(sorted(options))}")
    if comm is None:
        comm = CommPolicy(**fields)
    elif fields:
        comm = dataclasses.replace(comm, **fields)
    return ScriptedAgent(agent_id, comm, use_rearrange, search_rooms, goal_cache)
