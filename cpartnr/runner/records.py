"""One line of ``results.jsonl`` (schemas.md, "A run directory").

The report reads these and nothing else, so every field a table needs is here.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field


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


LLM_EXTRAS = ("history_cuts", "truncated_answers", "reused_prompt_tokens")
"""The counts of :class:`LLMCounts` summed from the agents' ``AgentUsage.extra``."""


class LLMCounts(_Strict):
    """LLM accounting of both agents.

    ``history_cuts``: times a history was shortened to fit the context;
    ``truncated_answers``: answers cut by ``max_tokens`` (``finish_reason: length``);
    ``reused_prompt_tokens``: prompt tokens the previous call's prompt began with (what a
    prefix cache can reuse; over ``prompt_tokens``, the reused share).
    """

    calls: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    cache_hits: int = 0
    parse_errors: int = 0
    history_cuts: int = 0
    truncated_answers: int = 0
    reused_prompt_tokens: int = 0


class ResultRecord(_Strict):
    """The outcome of one episode under one condition with one pair of agents.

    ``status`` is ``ok`` or ``error``; an error is an infrastructure failure (``error``
    says which), never a task failure, and reports exclude it from rates.
    Oracle lines (``agents == "oracle"``) also carry ``makespan_steps`` and ``plan_length``.
    """

    run_id: str
    episode_id: str
    scene_id: str
    condition: str
    agents: str
    categories: list[str]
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

    @property
    def key(self) -> tuple[str, str, str]:
        """What identifies a line for resume: episode, condition, agents."""
        return (self.episode_id, self.condition, self.agents)
