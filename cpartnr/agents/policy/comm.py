"""The scripted agents' communication policy: when to send what, and how to read feedback.

Messages are short English sentences that a person (or an LLM partner) can read and
that the scripted partner parses back:

- ``I am taking cup_0.``                       a claim, so both do not fetch one object
- ``I put cup_0 on table_5 next to plate_1.``  a placement done (a prerequisite announced)
- ``I cleaned cup_0.``                         a state change done
- ``Please clean cup_0, it is on counter_0.``  asking the partner for a skill it lacks
- ``I am finished.``                           telling it is finished
- ``I cannot find pan_3.``                     stopping with objects it did not find
- ``I am in kitchen_1.``                       where the sender stands (added to each message)

The channel's feedback is read from its structured kind (``Observation.feedback``), never
from its wording, so every preset reads alike; :meth:`CommPolicy.reaction` says what to do
about a failed send in each mode: opaque carries on, binary waits and retries, causal
walks towards where the partner was last heard of and retries, traceable walks to the
reported room and retries.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

from cpartnr.protocol.tools import MessageFeedback

SKILL_VERB = {"Clean": "clean", "Fill": "fill", "PowerOn": "power on", "PowerOff": "power off"}
SKILL_PAST = {
    "Clean": "cleaned",
    "Fill": "filled",
    "PowerOn": "powered on",
    "PowerOff": "powered off",
}
_VERB_SKILL = {v: k for k, v in SKILL_VERB.items()}
_PAST_SKILL = {v: k for k, v in SKILL_PAST.items()}

_NAME = r"([A-Za-z0-9_\-]+)"
_CLAIM = re.compile(rf"\bI am taking {_NAME}")
_PLACED = re.compile(rf"\bI put {_NAME} (on|in) {_NAME}(?: next to {_NAME})?")
_STATE = re.compile(rf"\bI (cleaned|filled|powered on|powered off) {_NAME}")
_REQUEST = re.compile(
    rf"\bPlease (clean|fill|power on|power off) {_NAME}(?:, it is (on|in) {_NAME})?"
)
_FINISHED = re.compile(r"\bI am finished\b")
_MISSING = re.compile(rf"\bI cannot find {_NAME}")
_LOCATION = re.compile(rf"\bI am in {_NAME}")
_MESSAGE_LINE = re.compile(r'^Message from Agent_(\d+): "(.*)"$', re.S)

Reaction = Literal["none", "wait", "walk_last_seen", "walk_room"]
NoteKind = Literal["claim", "placed", "state", "request", "finished", "missing", "location"]


@dataclass(frozen=True)
class Note:
    """One thing a partner's message said."""

    kind: NoteKind
    obj: str = ""
    furniture: str = ""
    relation: str = ""
    ref: str = ""
    skill: str = ""
    room: str = ""


@dataclass(frozen=True)
class Feedback:
    """What the sender learns from the channel after ``SendMessageTool``.

    ``delivered`` is None when the mode does not say (opaque); ``partner_room`` is set
    only by traceable feedback.
    """

    delivered: bool | None
    partner_done: bool = False
    partner_room: str | None = None


@dataclass(frozen=True)
class CommPolicy:
    """When the scripted agents talk and how they react to feedback (all parameters).

    Attributes:
        ask_for_skills: the robot asks the human for a state skill it lacks.
        announce_prerequisites: announce a finished subgoal that another one waits for.
        claim_objects: announce an object before fetching it.
        announce_finished: tell the partner before stopping.
        share_location: add ``I am in <room>.`` to every message.
        binary_retries: under binary, Wait then resend a failed message this many times.
        causal_retries: under causal, walk to the room the partner was last heard of, then resend.
        traceable_retries: under traceable, walk to the reported room, then resend.
        retry_claims: also retry a message that only claims objects (by the time it is
            delivered the fetch is over, so by default it is not worth a detour).
        announcement_waits: how many Waits an agent spends for a partner's announcement
            before it checks the goal objects itself.
        max_idle_waits: Waits with nothing to do before an agent gives up and stops.
    """

    ask_for_skills: bool = True
    announce_prerequisites: bool = True
    claim_objects: bool = True
    announce_finished: bool = True
    share_location: bool = True
    binary_retries: int = 2
    causal_retries: int = 2
    traceable_retries: int = 2
    retry_claims: bool = False
    announcement_waits: int = 2
    max_idle_waits: int = 6

    def reaction(self, condition: str, feedback: Feedback, tries: int) -> Reaction:
        """What to do after a send, given the mode and how often it was retried already."""
        if feedback.delivered is not False or feedback.partner_done:
            return "none"
        if condition == "binary" and tries < self.binary_retries:
            return "wait"
        if condition == "causal" and tries < self.causal_retries:
            return "walk_last_seen"
        if condition == "traceable" and tries < self.traceable_retries:
            return "walk_room" if feedback.partner_room else "walk_last_seen"
        return "none"


def read_feedback(told: MessageFeedback | None) -> Feedback:
    """What a send's feedback kind tells (None, as for a tool not found, tells nothing)."""
    if told is None or told.kind == "message_unconfirmed":
        return Feedback(delivered=None)
    if told.kind == "message_delivered":
        return Feedback(delivered=True)
    return Feedback(
        delivered=False, partner_done=told.kind == "partner_done", partner_room=told.partner_room
    )


def split_message_line(line: str) -> tuple[str, str] | None:
    """``Message from Agent_0: "text"`` -> (``agent_0``, text); None for other lines."""
    match = _MESSAGE_LINE.match(line.strip())
    if match is None:
        return None
    return f"agent_{match.group(1)}", match.group(2)


def parse_notes(text: str) -> list[Note]:
    """Every claim, announcement, request and location a message text holds, in order."""
    notes: list[tuple[int, Note]] = []
    for m in _CLAIM.finditer(text):
        notes.append((m.start(), Note("claim", obj=m.group(1))))
    for m in _PLACED.finditer(text):
        rel = "on" if m.group(2) == "on" else "within"
        note = Note(
            "placed", obj=m.group(1), relation=rel, furniture=m.group(3), ref=m.group(4) or ""
        )
        notes.append((m.start(), note))
    for m in _STATE.finditer(text):
        notes.append((m.start(), Note("state", obj=m.group(2), skill=_PAST_SKILL[m.group(1)])))
    for m in _REQUEST.finditer(text):
        rel = "within" if m.group(3) == "in" else "on"
        skill = _VERB_SKILL[m.group(1)]
        note = Note(
            "request", obj=m.group(2), skill=skill, furniture=m.group(4) or "", relation=rel
        )
        notes.append((m.start(), note))
    for m in _FINISHED.finditer(text):
        notes.append((m.start(), Note("finished")))
    for m in _MISSING.finditer(text):
        notes.append((m.start(), Note("missing", obj=m.group(1))))
    for m in _LOCATION.finditer(text):
        notes.append((m.start(), Note("location", room=m.group(1))))
    return [note for _, note in sorted(notes, key=lambda item: item[0])]


def claim_text(obj: str) -> str:
    """The sentence that claims an object."""
    return f"I am taking {obj}."


def placed_text(obj: str, relation: str, furniture: str, ref: str | None) -> str:
    """The sentence that announces a placement."""
    rel = "on" if relation == "on" else "in"
    tail = f" next to {ref}" if ref else ""
    return f"I put {obj} {rel} {furniture}{tail}."


def state_text(skill: str, obj: str) -> str:
    """The sentence that announces a state change."""
    return f"I {SKILL_PAST[skill]} {obj}."


def request_text(skill: str, obj: str, furniture: str | None, relation: str = "on") -> str:
    """The sentence that asks the partner for a skill."""
    where = f", it is {'in' if relation == 'within' else 'on'} {furniture}" if furniture else ""
    return f"Please {SKILL_VERB[skill]} {obj}{where}."


FINISHED_TEXT = "I am finished."


def missing_text(obj: str) -> str:
    """The sentence that says an object was not found."""
    return f"I cannot find {obj}."


def location_text(room: str) -> str:
    """The sentence that tells where the sender stands."""
    return f"I am in {room}."
