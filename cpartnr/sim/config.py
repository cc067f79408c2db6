"""The options of one simulated episode (semantics.md), validated once per run.

The original's behaviour is the default; every option beyond it is off by default.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

Condition = Literal["no_message", "opaque", "binary", "causal", "traceable"]
CONDITIONS: tuple[Condition, ...] = ("no_message", "opaque", "binary", "causal", "traceable")
FEEDBACK_MODES: tuple[Condition, ...] = ("opaque", "binary", "causal", "traceable")

STEP_LIMIT = 20_000
MAX_PLANNING_CYCLES = 50
DEFAULT_RANGE = 7.0
DEFAULT_VIEW_RADIUS = 4.0


class SimConfig(BaseModel):
    """Everything that changes what happens in an episode, apart from the agents.

    Each field's docstring is its description, shown as the help of its flag.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, use_attribute_docstrings=True)

    condition: Condition = "opaque"
    """What the channel delivers: no_message, opaque, binary, causal or traceable."""
    range: float = Field(default=DEFAULT_RANGE, ge=0.0)
    """Delivery range in metres; ``inf`` for any distance, 0 for same room only."""
    range_metric: Literal["euclidean", "geodesic"] = "euclidean"
    """How the range is measured: euclidean (walls do not block) or geodesic."""
    wake_up: bool = True
    """A message wakes a Done agent."""
    view_radius: float = Field(default=DEFAULT_VIEW_RADIUS, gt=0.0)
    """How far an agent sees, in metres."""
    seed: int = 0
    """The episode's seed (message loss draws)."""
    robot_sees_human: bool = True
    """The robot's graph gets what the human sees and does."""
    place_checks_open: bool = True
    """Placing within a closed furniture fails."""
    interrupt_on_message: bool = False
    """A message cuts Wait and Explore short."""
    loss_probability: float = Field(default=0.0, ge=0.0, le=1.0)
    """Chance a deliverable message is lost."""
    latency: int = Field(default=0, ge=0)
    """Steps between a send and its delivery (the rule is checked at the send instant)."""
    max_chars: int | None = Field(default=None, ge=1)
    """Longer messages are cut to this length (None: no limit)."""
    feedback_preset: Literal["paper", "original"] = "paper"
    """Feedback wording: paper or original."""
    step_limit: int = Field(default=STEP_LIMIT, ge=1)
    """Steps before an episode is cut."""
    max_planning_cycles: int = Field(default=MAX_PLANNING_CYCLES, ge=1)
    """Planning cycles before an agent is made Done."""
    list_states: bool = False
    """List object states (is_clean, is_filled, ...) in the LLM agents' world texts."""
    full_observability: bool = False
    """Every world graph starts with every object (the oracle's view); off in experiments."""

    @property
    def has_channel(self) -> bool:
        """Whether SendMessageTool exists in this condition."""
        return self.condition != "no_message"
