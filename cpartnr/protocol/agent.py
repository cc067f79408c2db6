"""The agent API: an agent is reset with a view of its episode, then asked to act.

Like Gymnasium's ``Env`` seen from the other side: the engine hands an observation and
awaits an action; nothing else passes between them. ``act`` is async so that an LLM
agent's call is awaited while many episodes are in flight; a scripted agent returns at once.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, fields
from typing import ClassVar, Protocol, runtime_checkable

from pydantic import ConfigDict

from cpartnr.protocol.actions import Action
from cpartnr.protocol.conditions import Condition, has_channel
from cpartnr.protocol.tools import FailureKind, MessageFeedback, ToolSpec
from cpartnr.scene.geometry import Geometry
from cpartnr.scene.models import Scene
from cpartnr.scene.worldgraph import WorldGraph
from cpartnr.tasks.models import Evaluation

ROBOT = "agent_0"
HUMAN = "agent_1"
AGENT_IDS = (ROBOT, HUMAN)


def partner_of(agent_id: str) -> str:
    """The other agent's id."""
    return HUMAN if agent_id == ROBOT else ROBOT


@dataclass(frozen=True)
class EpisodeView:
    """What an agent may know of its episode before it starts.

    It holds the house (every agent knows rooms and furniture from the start), the
    instruction and the structured evaluation (read only by the structured-goal scripted
    baseline), and the agent's own tools (their specs, for prompts). It never holds the
    objects' positions.
    """

    episode_id: str
    agent_id: str
    instruction: str
    evaluation: Evaluation
    tools: tuple[ToolSpec, ...]
    condition: Condition
    scene: Scene
    geometry: Geometry
    seed: int = 0

    @property
    def partner_id(self) -> str:
        """The other agent."""
        return partner_of(self.agent_id)

    @property
    def tool_names(self) -> tuple[str, ...]:
        """The names of the agent's tools, in the view's order."""
        return tuple(spec.name for spec in self.tools)

    @property
    def has_channel(self) -> bool:
        """Whether the condition has a message channel (not ``no_message``)."""
        return has_channel(self.condition)

    @property
    def is_robot(self) -> bool:
        """Whether this agent is the robot (agent_0)."""
        return self.agent_id == ROBOT


@dataclass(frozen=True)
class Observation:
    """What an agent gets when its previous action has ended.

    Attributes:
        agent_id: the agent deciding.
        step: the sim step of the decision.
        result: the previous action's result text ("" before the first action).
        messages: the delivered messages, one line each (``Message from Agent 0: text``).
        text: the full observation: result, then messages (one per line).
        world: the agent's own world graph (read only by contract).
        last_action: the action whose end this is (None at the start).
        last_success: whether it succeeded (None at the start).
        woken: whether the agent was Done and a message woke it.
        position_room: the room the agent stands in (it can see that).
        last_failure: why the previous action failed (None if it did not, and for a send
            whose feedback is in ``feedback``).
        feedback: what the feedback of a ``SendMessageTool`` call revealed (None otherwise).
    """

    agent_id: str
    step: int
    result: str
    messages: tuple[str, ...]
    text: str
    world: WorldGraph
    last_action: Action | None = None
    last_success: bool | None = None
    woken: bool = False
    position_room: str = ""
    last_failure: FailureKind | None = None
    feedback: MessageFeedback | None = None


@dataclass
class LLMCounts:
    """The LLM counters of one agent or of several (the ``llm`` field of a result line).

    ``history_cuts``: times a history was shortened to fit the context;
    ``truncated_answers``: answers cut by ``max_tokens`` (``finish_reason: length``);
    ``reused_prompt_tokens``: prompt tokens the previous call's prompt began with (what a
    prefix cache can reuse; over ``prompt_tokens``, the reused share).
    """

    __pydantic_config__: ClassVar[ConfigDict] = ConfigDict(extra="forbid")

    calls: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    cache_hits: int = 0
    parse_errors: int = 0
    history_cuts: int = 0
    truncated_answers: int = 0
    reused_prompt_tokens: int = 0

    @classmethod
    def total(cls, usage: Iterable[LLMCounts]) -> LLMCounts:
        """The sum of the counters, field for field (an :class:`AgentUsage` counts its own)."""
        usage = list(usage)
        return cls(**{f.name: sum(getattr(u, f.name) for u in usage) for f in fields(cls)})


@dataclass
class AgentUsage(LLMCounts):
    """LLM accounting of one agent over one episode (zeros for non-LLM agents).

    Its :class:`LLMCounts`, the wall time of its calls and any extra figures.
    """

    llm_wall_s: float = 0.0
    extra: dict[str, float] = field(default_factory=dict)


class CallRecord(Protocol):
    """One model call an agent made, as the engine logs it (see :class:`LogsCalls`)."""

    @property
    def prompt(self) -> str | list[dict[str, str]]:
        """The chat messages or the raw prompt."""

    @property
    def output(self) -> str:
        """The completion text."""

    @property
    def prompt_tokens(self) -> int:
        """Prompt tokens as the server counted them."""

    @property
    def completion_tokens(self) -> int:
        """Completion tokens as the server counted them."""

    @property
    def latency_s(self) -> float:
        """The generation's wall time (the stored one on a cache hit)."""


@runtime_checkable
class LogsCalls(Protocol):
    """An agent whose decisions call a model: the engine drains the calls after each act."""

    def drain_calls(self) -> Sequence[CallRecord]:
        """The calls made since the last drain, oldest first."""
        ...


@runtime_checkable
class Agent(Protocol):
    """An agent: reset per episode, then one ``act`` per planning cycle."""

    kind: str
    """How results name it: "scripted", "script", "oracle", "llm:<model>"."""

    def reset(self, view: EpisodeView) -> None:
        """Forget the previous episode and take this one's view."""

    async def act(self, observation: Observation) -> Action:
        """Return the next action for this observation (never raises for bad model output)."""
        ...

    def usage(self) -> AgentUsage:
        """LLM accounting for the current episode."""
        ...
