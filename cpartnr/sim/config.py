"""The options of one simulated episode (semantics.md), validated once per run.

The original's behaviour is the default; every option beyond it is off by default.
"""

from __future__ import annotations

from typing import Any, Literal, get_args

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationInfo,
    field_serializer,
    field_validator,
)

from cpartnr.plugins import parse_options as parse_options  # re-exported
from cpartnr.protocol.conditions import CONDITIONS as CONDITIONS  # re-exported
from cpartnr.protocol.conditions import FEEDBACK_MODES as FEEDBACK_MODES
from cpartnr.protocol.conditions import NO_MESSAGE as NO_MESSAGE
from cpartnr.protocol.conditions import Condition as Condition
from cpartnr.protocol.conditions import has_channel
from cpartnr.tasks.unroll import EvaluationRules

STEP_LIMIT = 20_000
MAX_PLANNING_CYCLES = 50
DEFAULT_RANGE = 7.0
DEFAULT_VIEW_RADIUS = 4.0

Quirk = Literal[
    "place_any_held",
    "wait_substring",
    "uncapped_after_wake",
    "samearg_char_sets",
    "unroll_index",
    "last_pair_result",
    "first_message_drop",
    "count_pairs",
]
"""The original's evident coding slips, each reproducible on demand (off by default).

- ``place_any_held``: Place puts down whatever the agent holds, whatever object it names
  (the original's oracle Place never reads the name, O place/oracle_place_skill.py:230-330).
- ``wait_substring``: any call whose text contains ``Wait`` is ``Wait[]``, so
  ``SendMessageTool[Wait for me]`` waits (O llm/instruct/utils.py:449-450).
- ``uncapped_after_wake``: an agent made Done by the planning-cycle cap and then woken by a
  message is never capped again (the original's strict ``==``, O planner/llm_planner.py:662).
- ``first_message_drop``: a message sent by an agent's first action finds no recipient (the
  original's recipient loop runs over the empty action history of its first loop iteration,
  O tools/perception/send_message_tool.py:184-188, evaluation/evaluation_runner.py:677-680).
- ``samearg_char_sets``, ``unroll_index``, ``last_pair_result``, ``count_pairs``: PARTNR's
  evaluation slips
  (:class:`cpartnr.tasks.EvaluationRules` says what each does).
"""
QUIRKS: tuple[Quirk, ...] = get_args(Quirk)


def parse_quirks(value: Any) -> frozenset[str]:
    """``"all"``, a comma-separated string or a list of quirk names, as a set of names."""
    if value is None:
        return frozenset()
    if isinstance(value, str):
        value = [part.strip() for part in value.split(",") if part.strip()]
    names = frozenset(str(v) for v in value)
    if "all" in names:
        return frozenset(QUIRKS) | (names - {"all"})
    return names


class SimConfig(BaseModel):
    """Everything that changes what happens in an episode, apart from the agents.

    Each field's docstring is its description, shown as the help of its flag.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, use_attribute_docstrings=True)

    condition: Condition = "opaque"
    """What the channel delivers: no_message, opaque, binary, causal or traceable."""
    range: float = Field(default=DEFAULT_RANGE, ge=0.0)
    """Delivery range in metres; ``inf`` or 0 for any distance (0 as in the original)."""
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
    quirks: frozenset[Quirk] = frozenset()
    """Quirks of the original code to reproduce: all, or a comma-separated list."""
    place_checks_open: bool = False
    """Placing within a closed furniture fails (the original's oracle Place does not check)."""
    look_at_start: bool = False
    """Agents look before their first decision (the original's first look follows a step)."""
    interrupt_on_message: bool = False
    """A message cuts Wait and Explore short."""
    loss_probability: float = Field(default=0.0, ge=0.0, le=1.0)
    """Chance a deliverable message is lost."""
    latency: int = Field(default=0, ge=0)
    """Steps between a send and its delivery (the rule is checked at the send instant)."""
    max_chars: int | None = Field(default=None, ge=1)
    """Longer messages are cut to this length (None: no limit)."""
    feedback_preset: Literal["paper", "original"] = "original"
    """Feedback wording and the receiver's message line: original (the code's) or paper."""
    step_limit: int = Field(default=STEP_LIMIT, ge=1)
    """Steps before an episode is cut."""
    max_planning_cycles: int = Field(default=MAX_PLANNING_CYCLES, ge=1)
    """Planning cycles before an agent is made Done; an agent that hits the cap reports N+1
    (the original counts the capped call, whose answer is discarded)."""
    list_states: bool = False
    """List object states (is_clean, is_filled, ...) in the LLM agents' world texts."""
    full_observability: bool = False
    """Every world graph starts with every object (the oracle's view); off in experiments."""
    channel_true_rooms: bool = False
    """Improvement: the channel compares the agents' true rooms (and traceable prints the
    partner's true room) instead of the robot's world-graph estimate."""
    same_room_only: bool = False
    """Improvement: only a partner in the same room hears a message; the range is ignored."""
    channel: str = "partnr"
    """The channel model: partnr (the paper's rules), walls, fading, an installed one, or
    module:attr of a factory (docs/channels.md)."""
    channel_option: tuple[str, ...] = ()
    """An option of the channel model's factory as key=value (the value is JSON if it
    parses, else a string); repeat for several."""
    feedback_mode: str | None = None
    """What a sender is told: the condition's own mode (default), opaque, binary, causal,
    traceable, an installed mode, or module:attr of a factory."""

    @field_validator("quirks", mode="before")
    @classmethod
    def _quirk_names(cls, value: Any) -> frozenset[str]:
        return parse_quirks(value)

    @field_validator("channel")
    @classmethod
    def _channel_name(cls, name: str) -> str:
        from cpartnr.sim.plugins import CHANNELS

        CHANNELS.check_name(name)
        return name

    @field_validator("feedback_mode")
    @classmethod
    def _feedback_name(cls, name: str | None) -> str | None:
        from cpartnr.sim.plugins import FEEDBACK

        if name is not None:
            FEEDBACK.check_name(name)
        return name

    @field_validator("channel_option", mode="before")
    @classmethod
    def _one_option(cls, value: Any) -> Any:
        return [value] if isinstance(value, str) else value  # a grid axis gives one k=v

    @field_serializer("channel_option")
    def _options_list(self, items: tuple[str, ...]) -> list[str]:
        return list(items)  # run.json shows a list, as for the agents' options

    @field_validator("channel_option")
    @classmethod
    def _channel_options(cls, items: tuple[str, ...], info: ValidationInfo) -> tuple[str, ...]:
        for item in items:
            key, sep, _ = item.partition("=")
            if not sep or not key.strip().isidentifier():
                raise ValueError(f"{item!r} is not key=value (the key a Python name)")
        name = info.data.get("channel")
        if items and name is not None and not (info.context or {}).get("axis"):
            from cpartnr.errors import CpartnrError
            from cpartnr.sim.plugins import CHANNELS

            try:
                CHANNELS.check_options(name, parse_options(items))
            except CpartnrError as exc:
                raise ValueError(str(exc)) from None
        return items

    @property
    def channel_options(self) -> dict[str, Any]:
        """``channel_option`` as a dict (values parsed as JSON where they parse)."""
        return parse_options(self.channel_option)

    @field_serializer("quirks")
    def _quirks_sorted(self, quirks: frozenset[str]) -> list[str]:
        # Sorted: a set's order changes with the hash seed, run.json must not.
        return sorted(quirks)

    def replace(self, **changes: object) -> SimConfig:
        """A copy with some fields changed, validated as the original was.

        Unlike ``model_copy(update=)``, which takes any value as it is.

        Raises:
            pydantic.ValidationError: a changed value is not valid, or names no field.
        """
        return type(self).model_validate({**self.model_dump(), **changes})

    def capped(self, calls: int) -> bool:
        """Whether an agent's call number ``calls`` is discarded and the agent made Done.

        The original tests its count before the call against the threshold, then counts
        the call (O planner/llm_planner.py:661-667): with 50, the 51st call is made, its
        output discarded, and 51 reported. By design every later call is capped too; the
        quirk ``uncapped_after_wake`` keeps the original's strict ``==``.
        """
        before, cap = calls - 1, self.max_planning_cycles
        return before == cap if self.quirk("uncapped_after_wake") else before >= cap

    def quirk(self, name: Quirk) -> bool:
        """Whether the original's quirk ``name`` is reproduced."""
        return name in self.quirks

    @property
    def evaluation_rules(self) -> EvaluationRules:
        """The evaluator's options: the evaluation quirks in force."""
        fields = EvaluationRules.model_fields
        return EvaluationRules(**{name: True for name in self.quirks if name in fields})

    @property
    def has_channel(self) -> bool:
        """Whether SendMessageTool exists in this condition."""
        return has_channel(self.condition)
