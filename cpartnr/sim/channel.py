"""The message channel's rules: who receives a message, and what its sender is told.

Pure functions, no clock and no episode, so property tests can hammer them (semantics.md,
"The message channel"). The courier (:mod:`cpartnr.sim.delivery`) measures the two agents
(rooms, distance) at the send instant, draws the loss number from the episode's seeded RNG,
and calls :func:`decide` once per recipient; :func:`feedback_text` then gives the sender's
observation in the condition's feedback mode. The wordings are data:
``prompts/feedback/<preset>.toml``.

Decisions this module makes where semantics.md leaves room:

- ``range == 0`` means *same room only*: the distance is ignored (a partner standing on the
  sender's spot in the next room does not hear it).
- Checks run in this order: empty text, Done partner without ``wake_up``, range, loss. A Done
  partner with ``wake_up`` on is subject to range and loss like any other; if it receives the
  message, the Delivery says ``woken`` and the courier wakes it.
- ``max_chars`` truncates the (stripped) text; the truncated text is what is delivered.
- An infinite range is printed with the preset's ``range_infinite`` word, never ``inf``.
"""

from __future__ import annotations

import math
import string
import tomllib
from collections.abc import Iterable
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Literal, get_args

from cpartnr.errors import InputFileError
from cpartnr.paths import prompts_dir
from cpartnr.protocol.tools import FeedbackKind, MessageFeedback
from cpartnr.scene.geometry import Point

FeedbackMode = Literal["opaque", "binary", "causal", "traceable"]
Reason = Literal["delivered", "out_of_range", "partner_done", "lost", "empty"]
Preset = Literal["paper", "original"]

MODES: tuple[FeedbackMode, ...] = get_args(FeedbackMode)
REASONS: tuple[Reason, ...] = get_args(Reason)
PLACEHOLDERS = frozenset({"range", "room", "distance", "agent"})
TOP_LEVEL_KEYS = ("range", "range_infinite", "distance_format")

EMPTY_TEXT = "Message send failed: empty message field"
"""The failure of an empty message in the paper preset (every mode)."""
WAKE_UP_TEXT = "Received a message. Waking up from Done state."
"""The first line of a woken agent's next observation."""


@dataclass(frozen=True)
class Delivery:
    """The fate of one message to one recipient.

    Attributes:
        delivered: whether the recipient receives it.
        reason: ``delivered``, or why not: ``out_of_range``, ``partner_done`` (Done and
            ``wake_up`` off), ``lost`` (dropped by ``loss_probability``), ``empty``.
        recipient: the recipient's agent id.
        partner_room: the recipient's true room at the send instant.
        distance: the distance between sender and recipient, rounded to 2 decimals.
        text: the text the recipient receives (stripped, cut to ``max_chars``).
        woken: the recipient was Done and this message wakes it.
    """

    delivered: bool
    reason: Reason
    recipient: str
    partner_room: str
    distance: float
    text: str
    woken: bool = False


def rounded_distance(a: Point, b: Point) -> float:
    """The Euclidean distance between two points in metres, rounded to 2 decimals."""
    return round(math.hypot(a[0] - b[0], a[1] - b[1]), 2)


def in_range(same_room: bool, distance_m: float, range_m: float) -> bool:
    """The delivery rule (an OR): same room, or distance (rounded to 2 decimals) within range.

    Args:
        same_room: sender and recipient are in the same true room.
        distance_m: their distance in metres (Euclidean, or the path length for ``geodesic``).
        range_m: the configured range; ``math.inf`` for any distance, ``0`` for same room only.
    """
    if same_room:
        return True
    if range_m == 0:
        return False
    return round(distance_m, 2) <= range_m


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
) -> Delivery:
    """Decide whether one message reaches one recipient.

    Args:
        text: the bracket content of ``SendMessageTool[...]``.
        recipient: the recipient's agent id (the original preset's wording names it).
        sender_room: the sender's true room at the send instant.
        recipient_room: the recipient's true room at the send instant.
        distance_m: their distance in metres, as the range metric measures it.
        range_m: the configured range (``inf`` allowed, ``0`` = same room only).
        recipient_done: the recipient is in the Done state.
        wake_up: a message may wake a Done recipient.
        loss_draw: a uniform number in [0, 1) from the engine's seeded RNG; the message is
            lost iff it is below ``loss_probability``. May be None when the probability is 0.
        loss_probability: the channel's drop probability.
        max_chars: the longest text delivered (longer ones are cut), None for no limit.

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
            woken=delivered and recipient_done,
        )  # fmt: skip

    if not body:
        return result("empty")
    if recipient_done and not wake_up:
        return result("partner_done")
    if not in_range(sender_room == recipient_room, distance_m, range_m):
        return result("out_of_range")
    if loss_probability > 0:
        if loss_draw is None:
            raise ValueError("loss_draw is required when loss_probability > 0")
        if loss_draw < loss_probability:
            return result("lost")
    return result("delivered")


@dataclass(frozen=True)
class FeedbackTexts:
    """One preset's wordings: a template per (mode, reason), and how numbers are printed."""

    templates: dict[tuple[FeedbackMode, Reason], str]
    range_format: str
    range_infinite: str
    distance_format: str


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
    return FeedbackTexts(
        templates,
        range_format,
        _require_str(data, "range_infinite", path, "range_infinite"),
        _require_str(data, "distance_format", path, "distance_format"),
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
def feedback_texts(preset: str = "paper") -> FeedbackTexts:
    """The wordings of a preset, read once from ``prompts/feedback/<preset>.toml``."""
    return load_feedback_texts(prompts_dir() / "feedback" / f"{preset}.toml")


def agent_label(agent_id: str) -> str:
    """The partner's number as the original prints it (``agent_1`` -> ``1``)."""
    return agent_id.removeprefix("agent_")


def feedback_text(
    mode: FeedbackMode | str, delivery: Delivery, *, range_m: float, preset: str = "paper"
) -> str:
    """The sender's observation after a send, in one feedback mode.

    With two agents there is one Delivery per send. Opaque text never depends on the
    delivery, binary only on whether it was delivered, causal also on the reason, traceable
    also on the partner's room and distance (an empty text fails alike in every mode).

    Args:
        mode: the condition's feedback mode.
        delivery: what :func:`decide` returned.
        range_m: the configured range, printed by causal and traceable texts.
        preset: the wording preset (``paper`` or ``original``).

    Raises:
        ValueError: ``mode`` is not a feedback mode.
    """
    if mode not in MODES:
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
}


def feedback_kind(
    mode: FeedbackMode | str, delivery: Delivery, *, preset: str = "paper"
) -> MessageFeedback:
    """What :func:`feedback_text` of the same send reveals, and no more, as a kind.

    A reason whose template the mode shares with other reasons is not revealed: it reads
    ``message_unconfirmed`` if ``delivered`` is among them, else ``message_failed``. The
    partner's room is given only when the template prints it.
    """
    templates = feedback_texts(preset).templates
    template = templates[mode, delivery.reason]  # type: ignore[index]
    alike = [r for r in REASONS if templates[mode, r] == template]  # type: ignore[index]
    kind: FeedbackKind = _KIND_OF_REASON[delivery.reason]
    if len(alike) > 1:
        kind = "message_unconfirmed" if "delivered" in alike else "message_failed"
    room = delivery.partner_room if "room" in _fields(template) else None
    return MessageFeedback(kind, room)


def message_line(sender_id: str, text: str) -> str:
    """A delivered message as its recipient reads it: ``Message from Agent_0: "text"``."""
    return f'Message from {sender_id[:1].upper()}{sender_id[1:]}: "{text}"'
