"""The built-in channel models and feedback modes (docs/channels.md).

- ``partnr``: the paper's rules (:func:`cpartnr.sim.channel.decide`), the default.
- ``walls``: a message crosses at most ``max_walls`` walls on the straight line between the
  agents; a wall crossed within ``door_width / 2`` of a door point is an opening, not a
  wall. Closed form on the house: rooms are rectangles, so the line's crossings of their
  edges are a few Liang-Barsky clips (:func:`walls_crossed`). The range is not used.
- ``fading``: the partnr rule, then delivered with probability
  ``2 ** (-distance / half_distance) * (1 - loss_probability)`` from one draw of the
  episode's RNG (drawn at every non-empty send, whatever its outcome).
- The feedback modes ``opaque``, ``binary``, ``causal``, ``traceable``: the wording preset's
  texts (:func:`cpartnr.sim.channel.feedback_text`), each refining the one before.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from types import MappingProxyType
from typing import Final

from cpartnr.protocol.channel import Delivery, Reason, Send
from cpartnr.protocol.conditions import FeedbackMode
from cpartnr.protocol.tools import MessageFeedback
from cpartnr.scene.geometry import Point
from cpartnr.scene.models import Scene
from cpartnr.sim import channel

NO_WAIVERS: Final[Mapping[str, str]] = MappingProxyType({})
_EPS = 1e-9


class PartnrChannel:
    """The paper's rules: same known room, or within range; Done partners; loss draws."""

    name = "partnr"
    waives: Mapping[str, str] = NO_WAIVERS

    def deliver(self, send: Send) -> Delivery:
        """The fate of one message (:func:`cpartnr.sim.channel.decide`)."""
        s = send.settings
        return channel.decide(
            send.text,
            recipient=send.recipient.agent_id,
            sender_room=send.sender.room,
            recipient_room=send.recipient.room,
            distance_m=send.distance,
            range_m=s.range,
            recipient_done=send.recipient.done,
            wake_up=s.wake_up,
            loss_draw=send.rng.random() if s.loss_probability > 0 else None,
            loss_probability=s.loss_probability,
            max_chars=s.max_chars,
            same_room_only=s.same_room_only,
            latency=s.latency,
        )


def _body(send: Send) -> str:
    body = send.text.strip()
    limit = send.settings.max_chars
    return body if limit is None else body[:limit]


def _verdict(send: Send, body: str, reason: Reason) -> Delivery:
    delivered = reason == "delivered"
    return Delivery(
        delivered,
        reason,
        send.recipient.agent_id,
        send.recipient.room,
        round(send.distance, 2),
        body,
        woken=delivered and send.recipient.done,
        delay=send.settings.latency if delivered else 0,
    )


def _clip(room: tuple[float, float, float, float], a: Point, b: Point) -> tuple[float, float]:
    """The parameters (t0, t1) of the segment a->b inside a rectangle; t0 > t1 if it misses."""
    x0, y0, x1, y1 = room
    t0, t1 = 0.0, 1.0
    for p, lo, hi, start in ((b[0] - a[0], x0, x1, a[0]), (b[1] - a[1], y0, y1, a[1])):
        if abs(p) < _EPS:
            if start < lo - _EPS or start > hi + _EPS:
                return 1.0, 0.0
            continue
        ta, tb = (lo - start) / p, (hi - start) / p
        t0, t1 = max(t0, min(ta, tb)), min(t1, max(ta, tb))
    return t0, t1


def walls_crossed(scene: Scene, a: Point, b: Point, door_width: float = 1.0) -> int:
    """How many walls the straight line from ``a`` to ``b`` crosses (doors are openings).

    Each room's rectangle is clipped against the segment; where the segment enters or
    leaves a room (strictly between its ends) it crosses that room's wall. Crossings at
    the same point (the wall two adjacent rooms share) are one wall; a crossing within
    ``door_width / 2`` of a door point is an opening and is not counted.
    """
    length = math.hypot(b[0] - a[0], b[1] - a[1])
    if length < _EPS:
        return 0
    crossings: list[float] = []
    for r in scene.rooms:
        t0, t1 = _clip((r.x, r.y, r.x + r.width, r.y + r.depth), a, b)
        if t1 - t0 <= _EPS / length:
            continue  # missed, or only touched at a point
        crossings += [t for t in (t0, t1) if _EPS < t * length < length - _EPS]
    crossings.sort()
    distinct: list[float] = []
    for t in crossings:
        if not distinct or (t - distinct[-1]) * length > 1e-6:
            distinct.append(t)
    half = door_width / 2
    walls = 0
    for t in distinct:
        x, y = a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])
        if not any(math.hypot(d.x - x, d.y - y) <= half + _EPS for d in scene.doors):
            walls += 1
    return walls


class WallsChannel:
    """A message crosses at most ``max_walls`` walls; doors are openings; no range.

    Args:
        max_walls: the most walls a message goes through (0: only an open line of sight).
        door_width: a door's width in metres (the opening around its point).
    """

    name = "walls"
    waives: Mapping[str, str] = NO_WAIVERS

    def __init__(self, max_walls: int = 1, door_width: float = 1.0) -> None:
        if not isinstance(max_walls, int) or max_walls < 0:
            raise ValueError(f"max_walls must be a whole number >= 0, not {max_walls!r}")
        if not isinstance(door_width, int | float) or door_width < 0:
            raise ValueError(f"door_width must be a number >= 0, not {door_width!r}")
        self.max_walls = max_walls
        self.door_width = float(door_width)

    def deliver(self, send: Send) -> Delivery:
        """Empty, Done partner that cannot be woken, too many walls, loss; else delivered."""
        s = send.settings
        draw = send.rng.random() if s.loss_probability > 0 else 1.0
        body = _body(send)
        if not body:
            return _verdict(send, body, "empty")
        if send.recipient.done and not s.wake_up:
            return _verdict(send, body, "partner_done")
        if send.geometry is None:
            raise ValueError("the walls channel needs the house (Send.geometry)")
        a, b = send.sender.position, send.recipient.position
        if walls_crossed(send.geometry.scene, a, b, self.door_width) > self.max_walls:
            return _verdict(send, body, "out_of_range")
        if draw < s.loss_probability:
            return _verdict(send, body, "lost")
        return _verdict(send, body, "delivered")


class FadingChannel:
    """The partnr rule, then delivered with probability ``2 ** (-d / half_distance)``.

    ``d`` is the distance (rounded to 2 decimals) by the range metric; the configured
    ``loss_probability`` multiplies in as ``(1 - loss_probability)``. A message that fades
    is ``lost``.

    Args:
        half_distance: the distance in metres at which half the messages arrive.
    """

    name = "fading"
    waives: Mapping[str, str] = MappingProxyType(
        {"same_room_in_range": "the signal fades with distance inside a room too"}
    )

    def __init__(self, half_distance: float = 5.0) -> None:
        if not isinstance(half_distance, int | float) or not half_distance > 0:
            raise ValueError(f"half_distance must be a number > 0, not {half_distance!r}")
        self.half_distance = float(half_distance)

    def probability(self, distance_m: float) -> float:
        """The chance a message in range arrives across ``distance_m`` metres (loss aside)."""
        return float(2.0 ** (-round(distance_m, 2) / self.half_distance))

    def deliver(self, send: Send) -> Delivery:
        """Empty, Done partner that cannot be woken, out of range, faded; else delivered."""
        s = send.settings
        body = _body(send)
        if not body:
            return _verdict(send, body, "empty")
        draw = send.rng.random()
        if send.recipient.done and not s.wake_up:
            return _verdict(send, body, "partner_done")
        near = channel.same_room(send.sender.room, send.recipient.room)
        if not channel.in_range(near, send.distance, s.range, s.same_room_only):
            return _verdict(send, body, "out_of_range")
        if draw >= self.probability(send.distance) * (1.0 - s.loss_probability):
            return _verdict(send, body, "lost")
        return _verdict(send, body, "delivered")


_REFINES: dict[FeedbackMode, FeedbackMode | None] = {
    "opaque": None,
    "binary": "opaque",
    "causal": "binary",
    "traceable": "causal",
}


class PresetFeedback:
    """A built-in feedback mode in a wording preset (``prompts/feedback/<preset>.toml``)."""

    waives: Mapping[str, str] = NO_WAIVERS

    def __init__(self, mode: FeedbackMode, preset: str = channel.DEFAULT_PRESET) -> None:
        channel.feedback_texts(preset)  # an unknown preset fails here, not at the first send
        self.name: str = mode
        self.mode: FeedbackMode = mode
        self.preset = preset
        self.refines: FeedbackMode | None = _REFINES[mode]

    def observe(self, delivery: Delivery, *, range_m: float) -> tuple[str, MessageFeedback]:
        """The preset's text for the mode and reason, and the kind it reveals."""
        text = channel.feedback_text(self.mode, delivery, range_m=range_m, preset=self.preset)
        return text, channel.feedback_kind(self.mode, delivery, preset=self.preset)


def opaque(preset: str = channel.DEFAULT_PRESET) -> PresetFeedback:
    """The ``opaque`` mode: the same text whatever happened."""
    return PresetFeedback("opaque", preset)


def binary(preset: str = channel.DEFAULT_PRESET) -> PresetFeedback:
    """The ``binary`` mode: delivered or not."""
    return PresetFeedback("binary", preset)


def causal(preset: str = channel.DEFAULT_PRESET) -> PresetFeedback:
    """The ``causal`` mode: delivered, or why not."""
    return PresetFeedback("causal", preset)


def traceable(preset: str = channel.DEFAULT_PRESET) -> PresetFeedback:
    """The ``traceable`` mode: also the partner's room and distance."""
    return PresetFeedback("traceable", preset)
