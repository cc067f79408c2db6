"""The options of one simulated episode (semantics.md), validated once per run.

The original's behaviour is the default; every option beyond it is off by default.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING, ClassVar, Literal, Self, get_args

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    SerializerFunctionWrapHandler,
    ValidationInfo,
    field_serializer,
    field_validator,
    model_serializer,
    model_validator,
)
from pydantic.fields import FieldInfo

from cpartnr.plugins import parse_options as parse_options  # re-exported
from cpartnr.protocol.conditions import CONDITIONS as CONDITIONS  # re-exported
from cpartnr.protocol.conditions import FEEDBACK_MODES as FEEDBACK_MODES
from cpartnr.protocol.conditions import NO_MESSAGE as NO_MESSAGE
from cpartnr.protocol.conditions import Condition as Condition
from cpartnr.protocol.conditions import has_channel
from cpartnr.tasks.unroll import EvaluationRules

if TYPE_CHECKING:
    from cpartnr.protocol.channel import ChannelSettings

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


def parse_quirks(value: object) -> frozenset[str]:
    """``"all"``, a comma-separated string or a list of quirk names, as a set of names."""
    if value is None:
        return frozenset()
    if isinstance(value, str):
        value = [part.strip() for part in value.split(",") if part.strip()]
    if not isinstance(value, list | tuple | set | frozenset):
        raise ValueError("give quirk names: all, or a comma-separated list")
    names = frozenset(str(v) for v in value)
    if "all" in names:
        return frozenset(QUIRKS) | (names - {"all"})
    return names


class _Part(BaseModel):
    """A group of simulator options: frozen, validated, each field documented once.

    :attr:`FLAT` renames a field whose flat name (the flag, the Python API keyword, the
    ``[sim]`` key and run.json's) is not its own.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, use_attribute_docstrings=True)

    FLAT: ClassVar[Mapping[str, str]] = {}


class ChannelOptions(_Part):
    """What the channel does with a message (sim/delivery.py reads these)."""

    FLAT: ClassVar[Mapping[str, str]] = {"model": "channel", "options": "channel_option"}

    range: float = Field(default=DEFAULT_RANGE, ge=0.0)
    """Delivery range in metres; ``inf`` or 0 for any distance (0 as in the original)."""
    range_metric: Literal["euclidean", "geodesic"] = "euclidean"
    """How the range is measured: euclidean (walls do not block) or geodesic."""
    wake_up: bool = True
    """A message wakes a Done agent."""
    loss_probability: float = Field(default=0.0, ge=0.0, le=1.0)
    """Chance a deliverable message is lost."""
    latency: int = Field(default=0, ge=0)
    """Steps between a send and its delivery (the rule is checked at the send instant)."""
    max_chars: int | None = Field(default=None, ge=1)
    """Longer messages are cut to this length (None: no limit)."""
    feedback_preset: Literal["paper", "original"] = "original"
    """Feedback wording and the receiver's message line: original (the code's) or paper."""
    channel_true_rooms: bool = False
    """Improvement: the channel compares the agents' true rooms (and traceable prints the
    partner's true room) instead of the robot's world-graph estimate."""
    same_room_only: bool = False
    """Improvement: only a partner in the same room hears a message; the range is ignored."""
    model: str = "partnr"
    """The channel model: partnr (the paper's rules), walls, fading, an installed one, or
    module:attr of a factory (docs/channels.md)."""
    options: tuple[str, ...] = ()
    """An option of the channel model's factory as key=value (the value is JSON if it
    parses, else a string); repeat for several."""
    feedback_mode: str | None = None
    """What a sender is told: the condition's own mode (default), opaque, binary, causal,
    traceable, an installed mode, or module:attr of a factory."""

    @field_validator("model")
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

    @field_validator("options", mode="before")
    @classmethod
    def _one_option(cls, value: object) -> object:
        return [value] if isinstance(value, str) else value  # a grid axis gives one k=v

    @field_serializer("options")
    def _options_list(self, items: tuple[str, ...]) -> list[str]:
        return list(items)  # run.json shows a list, as for the agents' options

    @field_validator("options")
    @classmethod
    def _channel_options(cls, items: tuple[str, ...], info: ValidationInfo) -> tuple[str, ...]:
        for item in items:
            key, sep, _ = item.partition("=")
            if not sep or not key.strip().isidentifier():
                raise ValueError(f"{item!r} is not key=value (the key a Python name)")
        name = info.data.get("model")
        if items and name is not None and not (info.context or {}).get("axis"):
            from cpartnr.errors import CpartnrError
            from cpartnr.sim.plugins import CHANNELS

            try:
                CHANNELS.check_options(name, parse_options(items))
            except CpartnrError as exc:
                raise ValueError(str(exc)) from None
        return items

    @property
    def model_options(self) -> dict[str, object]:
        """``options`` as a dict (values parsed as JSON where they parse)."""
        return {**parse_options(self.options)}

    @property
    def settings(self) -> ChannelSettings:
        """What a channel model reads of these options (made once per process)."""
        from cpartnr.sim.plugins import channel_settings

        return channel_settings(
            self.range, self.range_metric, self.wake_up, self.loss_probability, self.latency,
            self.max_chars, self.same_room_only,
        )  # fmt: skip


class PerceptionOptions(_Part):
    """What an agent sees, and when (sim/perception.py reads these)."""

    view_radius: float = Field(default=DEFAULT_VIEW_RADIUS, gt=0.0)
    """How far an agent sees, in metres."""
    robot_sees_human: bool = True
    """The robot's graph gets what the human sees and does."""
    look_at_start: bool = False
    """Agents look before their first decision (the original's first look follows a step)."""
    full_observability: bool = False
    """Every world graph starts with every object (the oracle's view); off in experiments."""


class Limits(_Part):
    """When an episode or an agent is cut."""

    step_limit: int = Field(default=STEP_LIMIT, ge=1)
    """Steps before an episode is cut."""
    max_planning_cycles: int = Field(default=MAX_PLANNING_CYCLES, ge=1)
    """Planning cycles before an agent is made Done; an agent that hits the cap reports N+1
    (the original counts the capped call, whose answer is discarded)."""


class QuirkOptions(_Part):
    """The original's coding slips to reproduce (:data:`Quirk`)."""

    FLAT: ClassVar[Mapping[str, str]] = {"names": "quirks"}

    names: frozenset[Quirk] = frozenset()
    """Quirks of the original code to reproduce: all, or a comma-separated list."""

    @field_validator("names", mode="before")
    @classmethod
    def _quirk_names(cls, value: object) -> frozenset[str]:
        return parse_quirks(value)

    @field_serializer("names")
    def _quirks_sorted(self, quirks: frozenset[str]) -> list[str]:
        # Sorted: a set's order changes with the hash seed, run.json must not.
        return sorted(quirks)


class SkillOptions(_Part):
    """How the skills behave, beyond the original."""

    place_checks_open: bool = False
    """Placing within a closed furniture fails (the original's oracle Place does not check)."""
    interrupt_on_message: bool = False
    """A message cuts Wait and Explore short."""


PARTS: dict[str, type[_Part]] = {
    "channel": ChannelOptions,
    "perception": PerceptionOptions,
    "limits": Limits,
    "quirks": QuirkOptions,
    "options": SkillOptions,
}
"""SimConfig's groups of options, by field name (also the ``[sim.NAME]`` tables)."""


@dataclass(frozen=True)
class FlatField:
    """One option as the command line, the Python API and run.json name it.

    Attributes:
        name: the flat name (``range``, ``channel``, ``quirks``).
        part: the group holding it (``channel``), or None for a field of SimConfig itself.
        field: its name in that group (``range``, ``model``, ``names``).
        info: its pydantic field (type, default, description).
    """

    name: str
    part: str | None
    field: str
    info: FieldInfo


class SimConfig(BaseModel):
    """Everything that changes what happens in an episode, apart from the agents.

    The options come in groups (:data:`PARTS`): ``channel``, ``perception``, ``limits``,
    ``quirks`` and ``options``; the condition and the seed are the episode's own. Each
    option is declared once, in its group, and also has a flat name (:meth:`flat_fields`)
    under which it is a flag (``--range``), a Python API keyword (``range=``), a key of the
    ``[sim]`` table and a key of run.json's ``sim``: ``SimConfig(range=3)`` and
    ``SimConfig(channel={"range": 3})`` are the same configuration, and :meth:`model_dump`
    gives the flat form.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, use_attribute_docstrings=True)

    condition: Condition = "opaque"
    """What the channel delivers: no_message, opaque, binary, causal or traceable."""
    seed: int = 0
    """The episode's seed (message loss draws)."""
    channel: ChannelOptions = Field(default_factory=ChannelOptions)
    """What the channel does with a message."""
    perception: PerceptionOptions = Field(default_factory=PerceptionOptions)
    """What an agent sees, and when."""
    limits: Limits = Field(default_factory=Limits)
    """When an episode or an agent is cut."""
    quirks: QuirkOptions = Field(default_factory=QuirkOptions)
    """The original's coding slips to reproduce."""
    options: SkillOptions = Field(default_factory=SkillOptions)
    """How the skills behave, beyond the original."""

    @classmethod
    def flat_fields(cls) -> Mapping[str, FlatField]:
        """Every option by its flat name, in declaration order (group by group)."""
        return _flat_fields()

    @classmethod
    def flat_name(cls, loc: tuple[int | str, ...]) -> str:
        """The flat name of a validation error's location (``("channel", "model")``: channel)."""
        if len(loc) >= 2 and isinstance(loc[0], str) and loc[0] in PARTS:
            part = PARTS[loc[0]]
            return part.FLAT.get(str(loc[1]), str(loc[1]))
        return str(loc[0]) if loc else ""

    @model_validator(mode="before")
    @classmethod
    def _nest(cls, data: object) -> object:
        return nested(data) if isinstance(data, Mapping) else data

    @model_serializer(mode="wrap")
    def _flat(self, handler: SerializerFunctionWrapHandler) -> dict[str, object]:
        out: dict[str, object] = {}
        for name, value in handler(self).items():
            part = PARTS.get(name)
            if part is not None and isinstance(value, dict):
                out.update((part.FLAT.get(k, k), v) for k, v in value.items())
            else:
                out[name] = value
        return out

    def value(self, name: str) -> object:
        """The value of the option with flat name ``name`` (``range``, ``channel``)."""
        flat = _flat_fields()[name]
        holder: BaseModel = self if flat.part is None else getattr(self, flat.part)
        return getattr(holder, flat.field)

    def replace(self, **changes: object) -> Self:
        """A copy with some options changed (flat names, or whole groups), validated.

        Unlike ``model_copy(update=)``, which takes any value as it is.

        Raises:
            pydantic.ValidationError: a changed value is not valid, or names no option.
        """
        data: dict[str, object] = {}
        for name in type(self).model_fields:
            value = getattr(self, name)
            data[name] = dict(value) if isinstance(value, _Part) else value
        fields = _flat_fields()
        for key, value in changes.items():
            flat, part = fields.get(key), PARTS.get(key)
            whole = part is not None and isinstance(value, Mapping | part)
            if whole:
                data[key] = dict(value)  # type: ignore[call-overload]
            elif flat is None or flat.part is None:
                data[key] = value
            else:
                group = data[flat.part]
                assert isinstance(group, dict)
                group[flat.field] = value
        return type(self).model_validate(data)

    def model_copy(self, *, update: Mapping[str, object] | None = None, deep: bool = False) -> Self:
        """A copy; with ``update``, the same as :meth:`replace` (flat names or groups, validated).

        Pydantic's own ``model_copy(update=)`` sets the attributes as given, unvalidated: on
        the nested configuration a flat name (``step_limit``) would be set beside the groups
        and change nothing the simulator reads.

        Raises:
            pydantic.ValidationError: a changed value is not valid, or names no option.
        """
        return self.replace(**update) if update else super().model_copy(deep=deep)

    def capped(self, calls: int) -> bool:
        """Whether an agent's call number ``calls`` is discarded and the agent made Done.

        The original tests its count before the call against the threshold, then counts
        the call (O planner/llm_planner.py:661-667): with 50, the 51st call is made, its
        output discarded, and 51 reported. By design every later call is capped too; the
        quirk ``uncapped_after_wake`` keeps the original's strict ``==``.
        """
        before, cap = calls - 1, self.limits.max_planning_cycles
        return before == cap if self.quirk("uncapped_after_wake") else before >= cap

    def quirk(self, name: Quirk) -> bool:
        """Whether the original's quirk ``name`` is reproduced."""
        return name in self.quirks.names

    @property
    def evaluation_rules(self) -> EvaluationRules:
        """The evaluator's options: the evaluation quirks in force."""
        fields = EvaluationRules.model_fields
        return EvaluationRules(**{name: True for name in self.quirks.names if name in fields})

    @property
    def has_channel(self) -> bool:
        """Whether SendMessageTool exists in this condition."""
        return has_channel(self.condition)


@cache
def _flat_fields() -> dict[str, FlatField]:
    out: dict[str, FlatField] = {}
    for name, info in SimConfig.model_fields.items():
        part = PARTS.get(name)
        if part is None:
            out[name] = FlatField(name, None, name, info)
            continue
        for field, sub in part.model_fields.items():
            flat = part.FLAT.get(field, field)
            out[flat] = FlatField(flat, name, field, sub)
    return out


def nested(data: Mapping[str, object]) -> dict[str, object]:
    """Options given by flat name (``range=3``) or by group (``channel={...}``), grouped.

    Raises:
        ValueError: an option is given twice (by its flat name and in its group).
    """
    fields = _flat_fields()
    out: dict[str, object] = {}
    groups: dict[str, dict[str, object]] = {}
    for key, value in data.items():
        part = PARTS.get(key)
        if part is not None and isinstance(value, Mapping | part):
            given = dict(value) if isinstance(value, _Part) else value
            assert isinstance(given, Mapping)
            for name, item in given.items():
                _put(groups.setdefault(key, {}), str(name), item, f"{key}.{name}")
            continue
        flat = fields.get(key)
        if flat is None or flat.part is None:
            out[key] = value
        else:
            _put(groups.setdefault(flat.part, {}), flat.field, value, key)
    out.update(groups)
    return out


def _put(group: dict[str, object], name: str, value: object, shown: str) -> None:
    if name in group:
        raise ValueError(f"{shown} is given twice (by its flat name and in its group)")
    group[name] = value
