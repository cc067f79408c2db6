"""One line of ``results.jsonl`` (schemas.md, "A run directory").

The report reads these and nothing else, so every field a table needs is here.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from typing import TYPE_CHECKING, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    SerializerFunctionWrapHandler,
    field_validator,
    model_serializer,
)

from cpartnr.io import SafeId
from cpartnr.protocol.agent import LLMCounts as LLMCounts  # the results' ``llm`` field

if TYPE_CHECKING:
    from cpartnr.protocol.agent import AgentUsage
    from cpartnr.sim.outcome import EpisodeMetrics


ResultKey = tuple[str, str, str] | tuple[str, str, str, int]
"""A line's identity: (episode, condition, agents), and its sample in a sweep of several."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class PlanningCycles(_Strict):
    """Planning cycles per agent."""

    agent_0: int = 0
    agent_1: int = 0


class MessageCounts(_Strict):
    """SendMessageTool calls of both agents, and what became of them."""

    attempted: int = 0
    delivered: int = 0
    failed: int = 0
    failed_by_reason: dict[str, int] = Field(default_factory=dict)
    """Failed sends by reason, sorted by reason (the same bytes whatever the order of failures)."""

    @field_validator("failed_by_reason")
    @classmethod
    def _sorted(cls, value: dict[str, int]) -> dict[str, int]:
        return dict(sorted(value.items()))


class OracleFigures(_Strict):
    """The oracle's own figures on its lines (docs/semantics.md, "The oracle").

    ``best_plan_steps``: the best plan's makespan, which its replay's ``sim_steps``
    equals (None: not replayed as planned); ``lower_bound_steps``: steps no pair of
    agents can beat, ``lower_bound`` its parts and proof; ``plan_status``: ``optimal``
    (proven) or ``best found``; ``objective``: what the search minimised; ``schedule``:
    ``parallel`` or ``sequential``.
    """

    best_plan_steps: int | None = None
    lower_bound_steps: int
    lower_bound: dict[str, object]
    plan_status: str | None = None
    objective: str
    schedule: str | None = None


class ResultRecord(_Strict):
    """The outcome of one episode under one condition with one pair of agents.

    ``status`` is ``ok`` or ``error``; an error is an infrastructure failure (``error``
    says which), never a task failure, and reports exclude it from rates.
    Oracle lines (``agents == "oracle"``) also carry ``makespan_steps``, ``plan_length``
    and ``oracle`` (:class:`OracleFigures`); other lines have no ``oracle`` field.
    ``sample`` is the sample index of a sweep with ``--samples`` above 1; a sweep of one
    sample writes no ``sample`` field (its lines and keys are as before).
    """

    run_id: SafeId
    episode_id: SafeId
    scene_id: SafeId
    condition: SafeId
    agents: str
    categories: list[str]
    sample: int | None = Field(default=None, ge=0)
    status: Literal["ok", "error"] = "ok"
    error: str | None = None
    success: bool = False
    percent_complete: float = 0.0
    sim_steps: int = 0
    truncated: bool = False
    planning_cycles: PlanningCycles = Field(default_factory=PlanningCycles)
    messages: MessageCounts = Field(default_factory=MessageCounts)
    dialogue_length: int = 0
    wake_ups: int = 0
    robot_share: float | None = None
    wall_s: float = 0.0
    llm: LLMCounts = Field(default_factory=LLMCounts)
    makespan_steps: int | None = None
    plan_length: int | None = None
    solve_s: float | None = None
    oracle: OracleFigures | None = None

    @classmethod
    def of_episode(
        cls,
        metrics: EpisodeMetrics,
        *,
        usage: Iterable[AgentUsage],
        wall_s: float,
        **identity: object,
    ) -> ResultRecord:
        """The line of an episode: its metrics as they are named, the agents' LLM usage.

        Args:
            metrics: the engine's metrics; every field becomes the record's field of the
                same name (a new metric without a field here fails loudly).
            usage: each agent's LLM accounting.
            wall_s: the episode's wall time in seconds.
            identity: the remaining fields (``run_id``, ``episode_id``, ``status`` ...).
        """
        fields = {**identity, **dataclasses.asdict(metrics), "wall_s": wall_s}
        return cls.model_validate({**fields, "llm": LLMCounts.total(usage)})

    @property
    def key(self) -> ResultKey:
        """What identifies a line for resume: episode, condition, agents (and its sample)."""
        if self.sample is None:
            return (self.episode_id, self.condition, self.agents)
        return (self.episode_id, self.condition, self.agents, self.sample)

    @model_serializer(mode="wrap")
    def _without_no_sample(self, handler: SerializerFunctionWrapHandler) -> dict[str, object]:
        # A line of a one-sample sweep has no ``sample`` field: the same bytes as before.
        data: dict[str, object] = handler(self)
        if data.get("sample", 0) is None:
            del data["sample"]
        if data.get("oracle", 0) is None:  # an agent's line: the same bytes as before
            del data["oracle"]
        return data
