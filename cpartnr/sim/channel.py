"""The message channel's rules: who receives a message, and what its sender is told.

Pure functions, no clock and no episode, so property tests can hammer them (semantics.md,
"The message channel"). The courier (:mod:`cpartnr.sim.delivery`) measures the two agents
(rooms, distance) at the send instant and asks the episode's channel model once per
recipient; the default model, ``partnr`` (:mod:`cpartnr.sim.channel_models`), draws the
loss number from the episode's seeded RNG and calls :func:`decide`. :func:`feedback_text`
then gives the sender's observation in the condition's feedback mode (docs/channels.md).
The wordings are data: ``prompts/feedback/<preset>.toml``; the default preset is
``original``, the texts the original code printed (HoBeom/Communicative-PARTNR,
``habitat_llm/tools/perception/send_message_tool.py``, "O" below).

The rules, as the original has them:

- Delivered if both rooms are known and equal, or the distance (rounded to 2 decimals) is
  within range (O :74-82, :115-133). ``"unknown"`` is never the same room as anything.
- A range of 0 means any distance (O :55-56; the shipped
  ``conf/tools/perception/send_message_tool.yaml`` sets 0.0). It prints as the original
  prints ``float("inf")``: ``within inf meters`` (O :150).
- The rooms compared are the robot's estimate (:func:`estimated_room`), unless the
  ``channel_true_rooms`` option asks for the true ones.
- Checks run in this order: empty text (O :175-181), Done partner that cannot be woken
  (the original's traceable text reports such a partner as Done whatever its distance,
  O :154-155), range, then our ``loss_probability``. A Done partner with ``wake_up`` on is
  subject to range like any other (O :201-211); if it receives the message, the Delivery
  says ``woken`` and the courier wakes it.

Ours: ``max_chars`` truncates the (stripped) text; ``same_room_only`` ignores the range
(:func:`in_range`); reason ``dropped`` is the quirk ``first_message_drop``: the send found
no recipient at all (O :184-188 iterate an empty history on the first loop iteration).
"""

from __future__ import annotations

import math
import string
import tomllib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Literal

from cpartnr.errors import InputFileError
from cpartnr.paths import prompts_dir
from cpartnr.protocol.channel import REASONS as REASONS  # re-exported
from cpartnr.protocol.channel import UNKNOWN_ROOM as UNKNOWN_ROOM
from cpartnr.protocol.channel import Delivery as Delivery
from cpartnr.protocol.channel import Reason as Reason
from cpartnr.protocol.conditions import FEEDBACK_MODES, FeedbackMode, is_feedback_mode
from cpartnr.protocol.tools import FeedbackKind, MessageFeedback
from cpartnr.scene.geometry import Point

Preset = Literal["paper", "original"]

MODES: tuple[FeedbackMode, ...] = FEEDBACK_MODES
"""The feedback modes (:data:`cpartnr.protocol.conditions.FEEDBACK_MODES`)."""
PLACEHOLDERS = frozenset({"range", "room", "distance", "agent"})
LINE_PLACEHOLDERS = frozenset({"sender", "text"})
TOP_LEVEL_KEYS = ("range", "range_infinite", "distance_format", "message_line")
DEFAULT_PRESET: Preset = "original"

ROOM_VOTERS = 5
"""How many entities nearest an agent vote for its room (O dynamic_world_graph.py:54)."""
EMPTY_TEXT = "Message send failed: empty message field"
"""The failure of an empty message, as the original prints it without causal (O :181)."""
WAKE_UP_TEXT = "Received a message. Waking up from Done state."
"""The first line of a woken agent's next observation."""


def rounded_distance(a: Point, b: Point) -> float:
    """The Euclidean distance between two points in metres, rounded to 2 decimals (O :74-82)."""
    return round(math.hypot(a[0] - b[0], a[1] - b[1]), 2)


def estimated_room(point: Point, entities: Sequence[tuple[Point, str | None]]) -> str:
    """An agent's room as the robot's world graph estimates it (O dynamic_world_graph.py:423-455).

    The :data:`ROOM_VOTERS` entities nearest ``point`` vote; each furniture votes for its
    room, an object votes for none (it hangs on a furniture, never on a room: O
    perception/perception_sim.py:414-423), so it only takes a place among the nearest.
    The most votes win; a tie goes to the room that reached it first among the nearest
    (``max`` over an insertion-ordered dict, O :454).

    Args:
        point: the agent's position.
        entities: (position, room or None) per entity of the graph, furniture first, in
            graph order (a distance tie keeps this order: O world_graph.py:560-620 sorts
            stably).

    Returns:
        The winning room, or :data:`UNKNOWN_ROOM` when no nearest entity votes.
    """
    x, y = point
    hypot = math.hypot
    # The distances once, then a stable sort of the indices by them (in C): the same
    # nearest as sorting the entities, ties in the given order.
    keys = [hypot(at[0] - x, at[1] - y) for at, _ in entities]
    nearest = sorted(range(len(keys)), key=keys.__getitem__)[:ROOM_VOTERS]
    votes: dict[str, int] = {}
    for i in nearest:
        room = entities[i][1]
        if room is not None:
            votes[room] = votes.get(room, 0) + 1
    if not votes:
        return UNKNOWN_ROOM
    return max(votes, key=lambda room: votes[room])


def effective_range(range_m: float, same_room_only: bool = False) -> float:
    """The range the rule applies: 0 is any distance (O :55-56); ``same_room_only`` makes it 0.

    ``same_room_only`` is our option: the range is ignored and only the same room counts,
    so its texts print a range of 0.0.
    """
    if same_room_only:
        return 0.0
    return math.inf if range_m == 0 else range_m


def in_range(
    same_room: bool, distance_m: float, range_m: float, same_room_only: bool = False
) -> bool:
    """The delivery rule (an OR): same room, or distance (rounded to 2 decimals) within range.

    Args:
        same_room: sender and recipient are in the same known room (O :125-130).
        distance_m: their distance in metres (Euclidean, or the path length for ``geodesic``).
        range_m: the configured range; ``math.inf`` or ``0`` for any distance (O :55-56).
        same_room_only: our option: only the same room counts, the range is ignored.
    """
    if same_room:
        return True
    if same_room_only:
        return False
    return round(distance_m, 2) <= effective_range(range_m)


def same_room(sender_room: str, recipient_room: str) -> bool:
    """Both rooms known and equal (O :125-129): ``unknown`` is never the same room."""
    return sender_room == recipient_room and sender_room != UNKNOWN_ROOM


def decide(
    text: str,
    *,
    recipient: str,
    sender_room: str,
    recipient_room: str,
    distance_m: float,
    range_m: float,
    recipient_done: bool,
    wake_up: bool,
    loss_draw: float | None,
    loss_probability: float,
    max_chars: int | None,
    same_room_only: bool = False,
    latency: int = 0,
) -> Delivery:
    """Decide whether one message reaches one recipient (O send_message_tool.py:175-211).

    Args:
        text: the bracket content of ``SendMessageTool[...]``.
        recipient: the recipient's agent id (the original preset's wording names it).
        sender_room: the sender's room at the send instant, as the channel sees it.
        recipient_room: the recipient's room at the send instant, as the channel sees it.
        distance_m: their distance in metres, as the range metric measures it.
        range_m: the configured range (``inf`` or ``0`` for any distance).
        recipient_done: the recipient is in the Done state.
        wake_up: a message may wake a Done recipient.
        loss_draw: a uniform number in [0, 1) from the engine's seeded RNG; the message is
            lost iff it is below ``loss_probability``. May be None when the probability is 0.
        loss_probability: the channel's drop probability.
        max_chars: the longest text delivered (longer ones are cut), None for no limit.
        same_room_only: only the same room counts (our option).
        latency: the steps a delivered message takes to arrive (its ``delay``).

    Returns:
        The Delivery; ``text`` is the text as delivered.

    Raises:
        ValueError: a positive ``loss_probability`` without a ``loss_draw``.
    """
    body = text.strip()
    if max_chars is not None:
        body = body[:max_chars]
    distance = round(distance_m, 2)

    def result(reason: Reason) -> Delivery:
        delivered = reason == "delivered"
        return Delivery(
            delivered, reason, recipient, recipient_room, distance, body,
            woken=delivered and recipient_done, delay=latency if delivered else 0,
        )  # fmt: skip

    if not body:
        return result("empty")
    if recipient_done and not wake_up:
        return result("partner_done")
    if not in_range(same_room(sender_room, recipient_room), distance_m, range_m, same_room_only):
        return result("out_of_range")
    if loss_probability > 0:
        if loss_draw is None:
            raise ValueError("loss_draw is required when loss_probability > 0")
        if loss_draw < loss_probability:
            return result("lost")
    return result("delivered")


def dropped(text: str, *, recipient: str, max_chars: int | None) -> Delivery:
    """A send that finds no recipient (the ``first_message_drop`` quirk), or an empty one.

    The original checks the empty text first (O :175-181), then loops over the agents in
    the action history, which is empty on the first loop iteration (O :184-188).
    """
    body = text.strip()
    if max_chars is not None:
        body = body[:max_chars]
    reason: Reason = "dropped" if body else "empty"
    return Delivery(False, reason, recipient, UNKNOWN_ROOM, 0.0, body)


@dataclass(frozen=True)
class FeedbackTexts:
    """One preset's wordings: a template per (mode, reason), numbers, the receiver's line."""

    templates: dict[tuple[FeedbackMode, Reason], str]
    range_format: str
    range_infinite: str
    distance_format: str
    message_line: str


def _fields(template: str) -> set[str]:
    return {name for _, name, _, _ in string.Formatter().parse(template) if name is not None}


def _require_str(table: dict[str, object], key: str, path: Path, field: str) -> str:
    value = table.get(key)
    if not isinstance(value, str):
        raise InputFileError(path, field, "field required (a string)")
    return value


def _reject_unknown(
    table: dict[str, object], known: Iterable[str], path: Path, prefix: str
) -> None:
    for key in table:
        if key not in known:
            raise InputFileError(path, f"{prefix}{key}", "unknown field")


def _parse_texts(data: dict[str, object], path: Path) -> FeedbackTexts:
    _reject_unknown(data, (*MODES, *TOP_LEVEL_KEYS), path, "")
    templates: dict[tuple[FeedbackMode, Reason], str] = {}
    for mode in MODES:
        table = data.get(mode)
        if not isinstance(table, dict):
            raise InputFileError(path, mode, "field required (a table)")
        _reject_unknown(table, REASONS, path, f"{mode}.")
        for reason in REASONS:
            template = _require_str(table, reason, path, f"{mode}.{reason}")
            unknown = _fields(template) - PLACEHOLDERS
            if unknown:
                raise InputFileError(
                    path, f"{mode}.{reason}", f"unknown placeholder {{{sorted(unknown)[0]}}}"
                )
            templates[mode, reason] = template
    range_format = _require_str(data, "range", path, "range")
    if _fields(range_format) - {"metres"}:
        raise InputFileError(path, "range", "only the placeholder {metres} is allowed")
    line = _require_str(data, "message_line", path, "message_line")
    if _fields(line) != LINE_PLACEHOLDERS:
        raise InputFileError(path, "message_line", "needs exactly the placeholders {sender} {text}")
    return FeedbackTexts(
        templates,
        range_format,
        _require_str(data, "range_infinite", path, "range_infinite"),
        _require_str(data, "distance_format", path, "distance_format"),
        line,
    )


def load_feedback_texts(path: Path) -> FeedbackTexts:
    """Read and check one feedback wording file.

    Raises:
        InputFileError: the file is missing or not TOML, a text is missing, or a
            placeholder is unknown.
    """
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputFileError(path, "", "no such file") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputFileError(path, "", f"not valid TOML ({exc})") from None
    return _parse_texts(data, path)


@lru_cache(maxsize=8)
def feedback_texts(preset: str = DEFAULT_PRESET) -> FeedbackTexts:
    """The wordings of a preset, read once from ``prompts/feedback/<preset>.toml``."""
    return load_feedback_texts(prompts_dir() / "feedback" / f"{preset}.toml")


def agent_label(agent_id: str) -> str:
    """An agent's number as the original prints it (``agent_1`` -> ``1``)."""
    return agent_id.removeprefix("agent_")


def feedback_text(
    mode: FeedbackMode,
    delivery: Delivery,
    *,
    range_m: float,
    preset: str = DEFAULT_PRESET,
) -> str:
    """The sender's observation after a send, in one feedback mode (O :135-161, 224-233).

    With two agents there is one Delivery per send. Opaque text never depends on the
    delivery, binary only on whether it was delivered, causal also on the reason, traceable
    also on the partner's room and distance (an empty text fails alike in every mode).

    Args:
        mode: the condition's feedback mode.
        delivery: what :func:`decide` returned.
        range_m: the range the rule applied (:func:`effective_range`), printed by causal
            and traceable texts; ``inf`` prints as the preset's ``range_infinite``.
        preset: the wording preset (``original`` or ``paper``).

    Raises:
        ValueError: ``mode`` is not a feedback mode.
    """
    if not is_feedback_mode(mode):  # a caller without types (a notebook) is told at once
        raise ValueError(f"not a feedback mode: {mode!r}")
    texts = feedback_texts(preset)
    if math.isinf(range_m):
        range_text = texts.range_infinite
    else:
        range_text = texts.range_format.format(metres=float(range_m))
    return texts.templates[mode, delivery.reason].format(
        range=range_text,
        room=delivery.partner_room,
        distance=format(delivery.distance, texts.distance_format),
        agent=agent_label(delivery.recipient),
    )


_KIND_OF_REASON: dict[Reason, FeedbackKind] = {
    "delivered": "message_delivered",
    "out_of_range": "out_of_range",
    "partner_done": "partner_done",
    "lost": "message_lost",
    "empty": "message_empty",
    "dropped": "message_failed",
}


def feedback_kind(
    mode: FeedbackMode, delivery: Delivery, *, preset: str = DEFAULT_PRESET
) -> MessageFeedback:
    """What :func:`feedback_text` of the same send reveals, and no more, as a kind.

    A reason whose template the mode shares with other reasons is not revealed: it reads
    ``message_unconfirmed`` if ``delivered`` is among them, else ``message_failed``. The
    partner's room is given only when the template prints it and it is a room (not
    ``unknown``).
    """
    templates = feedback_texts(preset).templates
    template = templates[mode, delivery.reason]
    alike = [r for r in REASONS if templates[mode, r] == template]
    kind: FeedbackKind = _KIND_OF_REASON[delivery.reason]
    if len(alike) > 1:
        kind = "message_unconfirmed" if "delivered" in alike else "message_failed"
    shown = "room" in _fields(template) and delivery.partner_room != UNKNOWN_ROOM
    return MessageFeedback(kind, delivery.partner_room if shown else None)


def message_line(sender_id: str, text: str, preset: str = DEFAULT_PRESET) -> str:
    """A delivered message as its recipient reads it, in the preset's ``message_line``.

    The original: ``Message from Agent 0: text`` (O planner/zero_shot_react_message.py:121-134);
    the paper: ``Message from Agent_0: "text"``.
    """
    return feedback_texts(preset).message_line.format(sender=agent_label(sender_id), text=text)
