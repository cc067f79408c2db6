"""One episode's event log as a timeline: action bars per agent, messages between lanes.

The log is read as plain dicts with a ``kind`` (``action_started``, ``action_ended``,
``message_sent``, ``message_delivered``, ``message_lost``, ``episode_ended`` ...); kinds
this module does not draw are ignored, and a field that is missing falls back to what
can be inferred, so a log from a newer engine still gives a timeline.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TypeAlias

ROBOT, HUMAN = "agent_0", "agent_1"
Raw: TypeAlias = Mapping[str, object]
"""One event as read from a log: a JSON object with a ``kind`` (any engine version)."""


@dataclass
class ActionBar:
    """One action of one agent, from its start step to its end step."""

    agent: str
    action: str
    start: int
    end: int
    success: bool | None = None
    result: str = ""

    @property
    def tool(self) -> str:
        """The tool name of the action (``Navigate`` of ``Navigate[table_5]``)."""
        return self.action.split("[", 1)[0].strip()


@dataclass
class Arrow:
    """One message to one recipient: delivered at ``end``, or lost (``end`` is the send step)."""

    recipient: str
    delivered: bool
    end: int
    reason: str = ""


@dataclass
class MessageMark:
    """A SendMessageTool call and what became of it for each recipient."""

    sender: str
    step: int
    text: str
    feedback: str
    arrows: list[Arrow] = field(default_factory=list)


@dataclass
class Mark:
    """A point event on an agent's lane: it went Done, or a message woke it."""

    agent: str
    step: int
    kind: str


@dataclass
class Timeline:
    """Everything the timeline figure and the message table need for one episode."""

    episode_id: str
    condition: str
    agents: list[str]
    bars: list[ActionBar]
    messages: list[MessageMark]
    end_step: int
    marks: list[Mark] = field(default_factory=list)


def _int(value: object, default: int = 0) -> int:
    if isinstance(value, int):
        return int(value)
    if isinstance(value, float | str):
        try:
            return int(value)
        except (ValueError, OverflowError):
            return default
    return default


def _strings(value: object) -> list[str]:
    return [str(v) for v in value] if isinstance(value, list) else []


def _agent(event: Raw) -> str:
    return str(event.get("agent") or event.get("agent_id") or event.get("sender") or "")


def _step(event: Raw) -> int:
    return _int(event.get("step", event.get("time", event.get("sim_steps", 0))))


def _bars(events: Sequence[Raw]) -> list[ActionBar]:
    open_bars: dict[str, ActionBar] = {}
    bars: list[ActionBar] = []
    for ev in events:
        kind, agent = ev.get("kind"), _agent(ev)
        if kind == "action_started":
            start = _step(ev)
            end = start + max(0, _int(ev.get("duration")))
            bar = ActionBar(agent, str(ev.get("action", "")), start, end)
            open_bars[agent] = bar
            bars.append(bar)
        elif kind == "action_ended" and agent in open_bars:
            bar = open_bars.pop(agent)
            bar.end = max(bar.start, _step(ev))
            success = ev.get("success")
            bar.success = success if isinstance(success, bool) else None
            bar.result = str(ev.get("result", "") or "")
    return bars


def _recipients(ev: Raw, agents: list[str]) -> list[str]:
    listed = _strings(ev.get("recipients"))
    if listed:
        return listed
    sender = _agent(ev)
    return [a for a in agents if a != sender]


def _messages(events: Sequence[Raw], agents: list[str]) -> list[MessageMark]:
    marks: list[MessageMark] = []
    waiting: dict[tuple[str, str], list[Arrow]] = {}
    for ev in events:
        if ev.get("kind") != "message_sent":
            continue
        delivered_to = set(_strings(ev.get("delivered_to")))
        step, reason, sender = _step(ev), str(ev.get("reason") or ""), _agent(ev)
        arrows = [
            Arrow(r, r in delivered_to, step, "" if r in delivered_to else reason)
            for r in _recipients(ev, agents)
        ]
        for arrow in arrows:
            if arrow.delivered:
                waiting.setdefault((sender, arrow.recipient), []).append(arrow)
        text, feedback = str(ev.get("text", "")), str(ev.get("feedback", "") or "")
        marks.append(MessageMark(sender, step, text, feedback, arrows))
    # The k-th delivery from a sender to a recipient is its k-th delivered message (the
    # channel keeps order); the engine may log a delivery before or after the send.
    for ev in events:
        if ev.get("kind") != "message_delivered":
            continue
        recipient = str(ev.get("recipient") or ev.get("to") or "")
        queue = waiting.get((str(ev.get("sender") or ""), recipient))
        if queue:
            arrow = queue.pop(0)
            arrow.end = max(arrow.end, _step(ev))
    return marks


def _agents_of(events: Sequence[Raw]) -> list[str]:
    seen = {_agent(ev) for ev in events if _agent(ev)}
    for ev in events:
        seen.update(_strings(ev.get("delivered_to")))
    base = [ROBOT, HUMAN]
    return base + sorted(seen - set(base))


def _marks(events: Sequence[Raw]) -> list[Mark]:
    kinds = {"agent_done": "done", "agent_woken": "woken"}
    return [
        Mark(_agent(ev), _step(ev), kinds[str(ev["kind"])])
        for ev in events
        if ev.get("kind") in kinds
    ]


def build_timeline(events: Sequence[Raw], episode_id: str, condition: str) -> Timeline:
    """The timeline of one episode under one condition, from its events in log order."""
    agents = _agents_of(events)
    bars = _bars(events)
    messages = _messages(events, agents)
    ends = [b.end for b in bars] + [m.step for m in messages]
    ends += [_step(ev) for ev in events if ev.get("kind") == "episode_ended"]
    end = max(ends, default=0)
    return Timeline(episode_id, condition, agents, bars, messages, end, _marks(events))
