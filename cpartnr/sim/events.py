"""The typed event log of one episode: plain records with a ``kind`` discriminator.

One pydantic model per event kind, joined in the annotated union :data:`Event` (the
inspect_ai way), so an episode's log is a JSONL file anyone can load back with
:meth:`EventLog.read_jsonl`. Every event carries the sim ``step`` it happened at.

The engine records many events per episode and sweeps run thousands of episodes, so
:class:`EventLog` offers one recording method per kind (``log.action_started(step=...,
agent=..., ...)``), keyword-only and named after the model's fields, that keeps the values
and builds (and validates) the model only when the log is read; :meth:`EventLog.append`
takes a ready model. Both keep the order of recording. :class:`NullEventLog` has the same
recorders and keeps nothing: an episode that logs nothing gets one, chosen once.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from functools import cache
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal, TypeAlias, cast

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError

from cpartnr.errors import InputFileError
from cpartnr.sim.channel import Reason

DoneReason = Literal["done", "script_end", "max_cycles"]
Prompt: TypeAlias = str | list[dict[str, Any]]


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
    | EpisodeEnded,
    Field(discriminator="kind"),
]
"""Any event; the ``kind`` field says which."""

_Pending = tuple[type[_EventBase], tuple[Any, ...]]


@cache
def event_adapter() -> TypeAdapter[Event]:
    """The validator of one event of any kind (built once)."""
    return TypeAdapter(Event)


@cache
def _field_names(cls: type[_EventBase]) -> tuple[str, ...]:
    return tuple(name for name in cls.model_fields if name != "kind")


def _build(item: _EventBase | _Pending) -> Event:
    if isinstance(item, tuple):
        cls, values = item
        item = cls.model_validate(dict(zip(_field_names(cls), values, strict=True)))
    return cast(Event, item)


def _first_error(exc: ValidationError) -> tuple[str, str]:
    err = exc.errors(include_url=False)[0]
    field = ".".join(str(part) for part in err["loc"])
    reason = "field required" if err["type"] == "missing" else err["msg"]
    return field, reason


class EventLog:
    """The events of one episode in the order they were recorded.

    Every recorder takes its fields by keyword only, named and ordered as in its model, so
    a call cannot swap two fields of the same type unnoticed. It keeps the bare values (in
    the model's field order, a tuple: recording stays cheap) and the model is built by
    field name (and validated) when the log is read; ``tests/sim/test_sim_events.py``
    checks every recorder against its model.
    """

    recording: ClassVar[bool] = True
    """Whether recording keeps anything: callers skip work whose only use is the log."""

    def __init__(self, events: Sequence[Event] = ()) -> None:
        self._items: list[_EventBase | _Pending] = list(events)

    def append(self, event: Event) -> None:
        """Record a ready event model."""
        self._items.append(event)

    def action_started(self, *, step: int, agent: str, action: str, duration: int) -> None:
        """Record :class:`ActionStarted`."""
        self._items.append((ActionStarted, (step, agent, action, duration)))

    def action_ended(
        self, *, step: int, agent: str, action: str, result: str, success: bool
    ) -> None:
        """Record :class:`ActionEnded`."""
        self._items.append((ActionEnded, (step, agent, action, result, success)))

    def observation(self, *, step: int, agent: str, text: str) -> None:
        """Record :class:`ObservationEvent`."""
        self._items.append((ObservationEvent, (step, agent, text)))

    def message_sent(
        self,
        *,
        step: int,
        sender: str,
        text: str,
        feedback: str,
        delivered_to: Sequence[str],
        reason: Reason,
    ) -> None:
        """Record :class:`MessageSent`."""
        self._items.append(
            (MessageSent, (step, sender, text, feedback, list(delivered_to), reason))
        )

    def message_delivered(self, *, step: int, recipient: str, sender: str, text: str) -> None:
        """Record :class:`MessageDelivered`."""
        self._items.append((MessageDelivered, (step, recipient, sender, text)))

    def message_lost(self, *, step: int, sender: str, recipient: str, reason: Reason) -> None:
        """Record :class:`MessageLost`."""
        self._items.append((MessageLost, (step, sender, recipient, reason)))

    def agent_done(self, *, step: int, agent: str, reason: DoneReason) -> None:
        """Record :class:`AgentDone`."""
        self._items.append((AgentDone, (step, agent, reason)))

    def agent_woken(self, *, step: int, agent: str) -> None:
        """Record :class:`AgentWoken`."""
        self._items.append((AgentWoken, (step, agent)))

    def proposition_satisfied(self, *, step: int, index: int, actor: str | None) -> None:
        """Record :class:`PropositionSatisfied`."""
        self._items.append((PropositionSatisfied, (step, index, actor)))

    def llm_call(
        self,
        *,
        step: int,
        agent: str,
        prompt: Prompt,
        output: str,
        prompt_tokens: int,
        completion_tokens: int,
        latency_s: float,
        history_cut: bool = False,
    ) -> None:
        """Record :class:`LLMCall`."""
        fields = (step, agent, prompt, output, prompt_tokens, completion_tokens, latency_s)
        self._items.append((LLMCall, (*fields, history_cut)))

    def decision(self, *, step: int, agent: str, think_s: float) -> None:
        """Record :class:`Decision`."""
        self._items.append((Decision, (step, agent, think_s)))

    def episode_ended(
        self,
        *,
        step: int,
        success: bool,
        percent_complete: float,
        sim_steps: int,
        truncated: bool,
    ) -> None:
        """Record :class:`EpisodeEnded`."""
        self._items.append((EpisodeEnded, (step, success, percent_complete, sim_steps, truncated)))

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


class NullEventLog(EventLog):
    """An event log that keeps nothing: every recorder returns at once (fast sweeps).

    It reads as an empty log; :data:`EventLog.recording` is False.
    """

    recording: ClassVar[bool] = False

    def __init__(self) -> None:
        super().__init__()

    def append(self, event: Event) -> None:
        """Keep nothing."""

    def action_started(self, *, step: int, agent: str, action: str, duration: int) -> None:
        """Keep nothing."""

    def action_ended(
        self, *, step: int, agent: str, action: str, result: str, success: bool
    ) -> None:
        """Keep nothing."""

    def observation(self, *, step: int, agent: str, text: str) -> None:
        """Keep nothing."""

    def message_sent(
        self,
        *,
        step: int,
        sender: str,
        text: str,
        feedback: str,
        delivered_to: Sequence[str],
        reason: Reason,
    ) -> None:
        """Keep nothing."""

    def message_delivered(self, *, step: int, recipient: str, sender: str, text: str) -> None:
        """Keep nothing."""

    def message_lost(self, *, step: int, sender: str, recipient: str, reason: Reason) -> None:
        """Keep nothing."""

    def agent_done(self, *, step: int, agent: str, reason: DoneReason) -> None:
        """Keep nothing."""

    def agent_woken(self, *, step: int, agent: str) -> None:
        """Keep nothing."""

    def proposition_satisfied(self, *, step: int, index: int, actor: str | None) -> None:
        """Keep nothing."""

    def llm_call(
        self,
        *,
        step: int,
        agent: str,
        prompt: Prompt,
        output: str,
        prompt_tokens: int,
        completion_tokens: int,
        latency_s: float,
        history_cut: bool = False,
    ) -> None:
        """Keep nothing."""

    def decision(self, *, step: int, agent: str, think_s: float) -> None:
        """Keep nothing."""

    def episode_ended(
        self,
        *,
        step: int,
        success: bool,
        percent_complete: float,
        sim_steps: int,
        truncated: bool,
    ) -> None:
        """Keep nothing."""
