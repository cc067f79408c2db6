"""The typed event log of one episode: plain records with a ``kind`` discriminator.

One pydantic model per event kind, joined in the annotated union :data:`Event` (the
inspect_ai way), so an episode's log is a JSONL file anyone can load back with
:meth:`EventLog.read_jsonl`. Every event carries the sim ``step`` it happened at.

The engine records many events per episode and sweeps run thousands of episodes, so
:class:`EventLog` offers one recording method per kind (``log.action_started(step=...,
agent=..., ...)``), made from the kind's model (declared once: the model), keyword-only
and named after its fields, that keeps the values and builds (and validates) the model
only when the log is read; :meth:`EventLog.append` takes a ready model and
:meth:`EventLog.later` a function that builds one when the log is read (a walk's
keyframes cost work only a kept log pays for). All keep the order of recording.
:class:`NullEventLog` keeps nothing (every recorder is one no-op): an episode that logs
nothing gets one, chosen once.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from functools import cache
from pathlib import Path
from typing import Annotated, ClassVar, Concatenate, Literal, ParamSpec, TypeAlias, cast

from pydantic import BaseModel, ConfigDict, Field, JsonValue, TypeAdapter, ValidationError

from cpartnr.errors import InputFileError
from cpartnr.sim.channel import Reason

DoneReason = Literal["done", "script_end", "max_cycles"]
WalkEnd = Literal["arrived", "cut", "interrupted"]
Prompt: TypeAlias = str | Sequence[Mapping[str, JsonValue]]
"""A prompt: one text, or chat messages (JSON objects: role, content, ...)."""

EVENTS_VERSION = 2
"""The event log's format version; each version only adds event kinds.

1: the kinds up to commit 0ea69e5. 2: adds the motion events :class:`Walk` and
:class:`SkillPhase` (what the viewer draws). A log of version 1 reads as before.
"""
ADDED_KINDS: dict[int, tuple[str, ...]] = {2: ("walk", "skill_phase")}
"""Per version, the event kinds it adds (dropping them gives the previous version's bytes)."""


def events_schema_note() -> dict[str, object]:
    """What ``cpartnr schema events`` adds to the schema: the version and what it added."""
    added = "; ".join(
        f"version {v} adds {', '.join(kinds)}" for v, kinds in sorted(ADDED_KINDS.items())
    )
    return {
        "description": f"One line of an event log, version {EVENTS_VERSION} ({added}).",
        "x-events-version": EVENTS_VERSION,
    }


class _EventBase(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ActionStarted(_EventBase):
    """An agent starts an action that will take ``duration`` steps."""

    kind: Literal["action_started"] = "action_started"
    step: int
    agent: str
    action: str
    duration: int


class ActionEnded(_EventBase):
    """An agent's action ends with its result text."""

    kind: Literal["action_ended"] = "action_ended"
    step: int
    agent: str
    action: str
    result: str
    success: bool


class ObservationEvent(_EventBase):
    """The observation an agent decides on (result text, then any messages)."""

    kind: Literal["observation"] = "observation"
    step: int
    agent: str
    text: str


class MessageSent(_EventBase):
    """A ``SendMessageTool`` call: the feedback its sender got and who received it."""

    kind: Literal["message_sent"] = "message_sent"
    step: int
    sender: str
    text: str
    feedback: str
    delivered_to: list[str]
    reason: Reason


class MessageDelivered(_EventBase):
    """A message reaches a recipient's inbox."""

    kind: Literal["message_delivered"] = "message_delivered"
    step: int
    recipient: str
    sender: str
    text: str


class MessageLost(_EventBase):
    """A message does not reach a recipient, and why."""

    kind: Literal["message_lost"] = "message_lost"
    step: int
    sender: str
    recipient: str
    reason: Reason


class AgentDone(_EventBase):
    """An agent stops: it called ``Done[]``, its script ended, or it hit the cycle limit."""

    kind: Literal["agent_done"] = "agent_done"
    step: int
    agent: str
    reason: DoneReason


class AgentWoken(_EventBase):
    """A Done agent is woken by a message."""

    kind: Literal["agent_woken"] = "agent_woken"
    step: int
    agent: str


class PropositionSatisfied(_EventBase):
    """A proposition of the evaluation holds for the first time; ``actor`` caused it."""

    kind: Literal["proposition_satisfied"] = "proposition_satisfied"
    step: int
    index: int
    actor: str | None


class LLMCall(_EventBase):
    """One LLM call of an agent: prompt, output, tokens and the generation's wall time.

    Whether the cache answered is not logged (a replay from the cache must give the same
    bytes); the run's results count cache hits instead.
    """

    kind: Literal["llm_call"] = "llm_call"
    step: int
    agent: str
    prompt: Prompt
    output: str
    prompt_tokens: int
    completion_tokens: int
    latency_s: float
    history_cut: bool = False
    """Whether this call's prompt shortened the history to fit the context (logs written
    before the field existed load with False)."""


class Decision(_EventBase):
    """A person's decision (a ``browser`` agent): the wall seconds they thought.

    Sim time stands still while a person thinks; ``think_s`` is the wall time from the
    observation put on their page to their answer (a decision replayed from its journal
    keeps its own).
    """

    kind: Literal["decision"] = "decision"
    step: int
    agent: str
    think_s: float


class Walk(_EventBase):
    """An agent's walk, logged where it ends (event log version 2).

    The agent is at ``points[i]`` (in room ``rooms[i]``) at step ``times[i]`` and moves
    in a straight line at constant speed between two of them: the first two are where
    it stood (at the walk's start ``times[0]``, then at the end of its turning), then
    each corner of the path it reached, then the point where it stopped at ``step``.
    ``end`` says how the walk ended: at its goal, cut by the skill's step limit, or
    interrupted by a message.
    """

    kind: Literal["walk"] = "walk"
    step: int
    agent: str
    times: list[float]
    points: list[tuple[float, float]]
    rooms: list[str]
    end: WalkEnd


class SkillPhase(_EventBase):
    """An in-place skill (Pick, Place, Open, ...), alone or as a part of Rearrange (version 2).

    Logged where it starts: ``success`` says whether its checks passed; if so its effect
    took place at ``step`` (a Pick holds ``args[0]``, a Place puts it on ``args[2]``). It
    ends at step ``end``. With the :class:`Walk` events between an action's start and end,
    these are the timeline of a timed skill (Explore: its walks; Rearrange: walk, Pick,
    walk, Place).
    """

    kind: Literal["skill_phase"] = "skill_phase"
    step: int
    agent: str
    skill: str
    args: tuple[str, ...]
    end: int
    success: bool


class EpisodeEnded(_EventBase):
    """The episode's end and its outcome."""

    kind: Literal["episode_ended"] = "episode_ended"
    step: int
    success: bool
    percent_complete: float
    sim_steps: int
    truncated: bool


Event = Annotated[
    ActionStarted
    | ActionEnded
    | ObservationEvent
    | MessageSent
    | MessageDelivered
    | MessageLost
    | AgentDone
    | AgentWoken
    | PropositionSatisfied
    | LLMCall
    | Decision
    | Walk
    | SkillPhase
    | EpisodeEnded,
    Field(discriminator="kind"),
]
"""Any event; the ``kind`` field says which."""

_Pending = tuple[type[_EventBase], tuple[object, ...]]
_Later = Callable[[], _EventBase]
"""An event built when the log is read (:meth:`EventLog.later`)."""
P = ParamSpec("P")


@cache
def event_adapter() -> TypeAdapter[Event]:
    """The validator of one event of any kind (built once)."""
    return TypeAdapter(Event)


@cache
def _field_names(cls: type[_EventBase]) -> tuple[str, ...]:
    return tuple(name for name in cls.model_fields if name != "kind")


def _build(item: _EventBase | _Pending | _Later) -> Event:
    if isinstance(item, tuple):
        cls, values = item
        item = cls.model_validate(dict(zip(_field_names(cls), values, strict=True)))
    elif not isinstance(item, _EventBase):
        item = item()
    return cast(Event, item)


def _first_error(exc: ValidationError) -> tuple[str, str]:
    err = exc.errors(include_url=False)[0]
    field = ".".join(str(part) for part in err["loc"])
    reason = "field required" if err["type"] == "missing" else err["msg"]
    return field, reason


RECORDERS: dict[str, type[_EventBase]] = {}
"""Every recorder of :class:`EventLog` by name, and the event it records (in field order)."""


def _function(name: str, cls: type[_EventBase], keep: bool) -> Callable[..., None]:
    """A recorder made from its model's fields, as :mod:`dataclasses` makes ``__init__``.

    The parameters are the fields (``kind`` aside), keyword-only, in field order, with
    the model's defaults; the body keeps them as one tuple (or nothing, if not ``keep``).
    Named parameters keep a call as cheap as a hand-written method's.
    """
    fields = [(f, info) for f, info in cls.model_fields.items() if f != "kind"]
    params = ", ".join(f if info.is_required() else f"{f}=_default_{f}" for f, info in fields)
    values = "".join(f"{f}, " for f, _ in fields)
    body = f"self._items.append((_cls, ({values})))" if keep else "pass"
    source = f"def {name}(self, /, *, {params}):\n    {body}\n"
    namespace: dict[str, object] = {"_cls": cls}
    namespace.update(
        {f"_default_{f}": info.default for f, info in fields if not info.is_required()}
    )
    exec(source, namespace)  # our own field names, as dataclasses does
    function = cast("Callable[..., None]", namespace[name])
    function.__qualname__ = f"{'EventLog' if keep else 'NullEventLog'}.{name}"
    function.__doc__ = f"Record :class:`{cls.__name__}`." if keep else "Keep nothing."
    function.__annotations__ = {f: info.annotation for f, info in fields} | {"return": None}
    return function


def _recorder(
    name: str, model: Callable[P, _EventBase]
) -> Callable[Concatenate[EventLog, P], None]:
    """The recorder of one event kind: its model's fields by keyword, kept as given.

    Its signature is the model's (``kind`` aside): a call is checked by mypy (through
    pydantic's typed ``__init__``) and by :mod:`inspect` alike; the values are validated
    when the log is read.
    """
    cls = cast(type[_EventBase], model)
    RECORDERS[name] = cls
    return cast("Callable[Concatenate[EventLog, P], None]", _function(name, cls, keep=True))


class EventLog:
    """The events of one episode in the order they were recorded.

    There is one recorder per event kind, named after it (``log.agent_done(step=...,
    agent=..., reason=...)``), made from its model by :func:`_recorder`: it takes the
    model's fields by keyword only, so a call cannot swap two fields of the same type
    unnoticed, and keeps the values as given (recording stays cheap); the model is built
    (and validated) when the log is read. :data:`RECORDERS` lists them.
    """

    recording: ClassVar[bool] = True
    """Whether recording keeps anything: callers skip work whose only use is the log."""

    def __init__(self, events: Sequence[Event] = ()) -> None:
        self._items: list[_EventBase | _Pending | _Later] = list(events)

    def append(self, event: Event) -> None:
        """Record a ready event model."""
        self._items.append(event)

    def later(self, make: Callable[[], Event]) -> None:
        """Record an event that ``make`` builds when the log is read, in this place.

        For an event whose fields take work to compute (a walk's keyframes): ``make`` must
        hold everything it needs, frozen now (a :func:`functools.partial` of immutable values).
        """
        self._items.append(make)

    action_started = _recorder("action_started", ActionStarted)
    action_ended = _recorder("action_ended", ActionEnded)
    observation = _recorder("observation", ObservationEvent)
    message_sent = _recorder("message_sent", MessageSent)
    message_delivered = _recorder("message_delivered", MessageDelivered)
    message_lost = _recorder("message_lost", MessageLost)
    agent_done = _recorder("agent_done", AgentDone)
    agent_woken = _recorder("agent_woken", AgentWoken)
    proposition_satisfied = _recorder("proposition_satisfied", PropositionSatisfied)
    llm_call = _recorder("llm_call", LLMCall)
    decision = _recorder("decision", Decision)
    walk = _recorder("walk", Walk)
    skill_phase = _recorder("skill_phase", SkillPhase)
    episode_ended = _recorder("episode_ended", EpisodeEnded)

    def __iter__(self) -> Iterator[Event]:
        items = self._items
        for i, item in enumerate(items):
            event = _build(item)
            items[i] = event  # built once: later reads reuse the model
            yield event

    def __len__(self) -> int:
        return len(self._items)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, EventLog):
            return NotImplemented
        return list(self) == list(other)

    __hash__ = None  # type: ignore[assignment]

    def to_jsonl(self) -> str:
        """One compact JSON object a line, keys in field order (kind first); byte-deterministic."""
        return self._jsonl_bytes().decode("utf-8")

    def _jsonl_bytes(self) -> bytes:
        # The serializer straight to bytes: what model_dump_json does, without its str round trip.
        return b"".join(event.__pydantic_serializer__.to_json(event) + b"\n" for event in self)

    def write_jsonl(self, path: Path | str) -> None:
        """Write :meth:`to_jsonl` to a file (UTF-8, the same bytes on every platform)."""
        Path(path).write_bytes(self._jsonl_bytes())

    @classmethod
    def read_jsonl(cls, path: Path | str) -> EventLog:
        """Load a log written by :meth:`write_jsonl`, validating every line.

        Raises:
            InputFileError: the file is missing, or a line is not JSON or not a known event.
        """
        p = Path(path)
        try:
            # Only "\n" ends a line: str.splitlines() would also cut at U+2028 or U+0085,
            # which JSON leaves unescaped inside strings.
            lines = p.read_text(encoding="utf-8").split("\n")
        except FileNotFoundError:
            raise InputFileError(p, "", "no such file") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise InputFileError(p, "", f"cannot be read ({exc.__class__.__name__})") from None
        adapter = event_adapter()
        events: list[Event] = []
        for lineno, line in enumerate(lines, start=1):
            if not line.strip():
                continue
            try:
                events.append(adapter.validate_json(line))
            except ValidationError as exc:
                field, reason = _first_error(exc)
                where = ".".join(part for part in (f"line {lineno}", field) if part)
                raise InputFileError(p, where, reason) from None
        return cls(events)


def _keep_nothing(self: EventLog, event: Event) -> None:
    """Keep nothing."""


class NullEventLog(EventLog):
    """An event log that keeps nothing: every recorder returns at once (fast sweeps).

    It reads as an empty log; :data:`EventLog.recording` is False. Its recorders are made
    like :class:`EventLog`'s, for every name of :data:`RECORDERS`, with an empty body.
    """

    recording: ClassVar[bool] = False

    def __init__(self) -> None:
        super().__init__()


NullEventLog.append = _keep_nothing  # type: ignore[method-assign]
NullEventLog.later = _keep_nothing  # type: ignore[method-assign,assignment]
for _name, _cls in RECORDERS.items():
    setattr(NullEventLog, _name, _function(_name, _cls, keep=False))
