"""Public Hypothesis strategies for houses, agents, sends, channel settings and episodes.

For property tests of channel models and feedback modes (:mod:`cpartnr.testing.channel_laws`
uses them) and of anything else that wants a small random house::

    from hypothesis import given
    from cpartnr.testing import strategies as cst

    @given(cst.sends())
    def test_my_channel_never_delivers_empty(send): ...

Houses are grids of adjacent rectangular rooms (a table in each), with a door on every
wall two rooms of a row share, one between the rows in the first column (so every room
can be reached) and, drawn, on the other walls between rows. Positions lie
strictly inside a room (a margin from its walls), so the room of a point is never in doubt.
"""

from __future__ import annotations

import math
import random
from collections.abc import Sequence
from dataclasses import replace
from functools import lru_cache
from typing import Literal, TypedDict, Unpack

from hypothesis import strategies as st

from cpartnr.protocol.agent import HUMAN, ROBOT
from cpartnr.protocol.channel import (
    REASONS,
    UNKNOWN_ROOM,
    ChannelSettings,
    Delivery,
    Endpoint,
    Send,
)
from cpartnr.scene.geometry import Geometry, Point
from cpartnr.scene.models import Scene
from cpartnr.tasks.models import Episode

MARGIN = 0.2
"""How far from a wall a drawn position stays, in metres."""
TEXTS = st.text(
    alphabet=st.characters(min_codepoint=32, max_codepoint=126) | st.sampled_from(" \t\n"),
    max_size=12,
)
"""Message texts, empty and blank ones included."""


@st.composite
def houses(draw: st.DrawFn, max_cols: int = 3, max_rows: int = 2, min_cols: int = 1) -> Scene:
    """A grid of ``cols x rows`` adjacent rooms with doors, as a validated Scene."""
    cols = draw(st.integers(min_cols, max(min_cols, max_cols)))
    rows = draw(st.integers(1, max_rows))
    widths = [draw(st.integers(2, 8)) * 1.0 for _ in range(cols)]
    depths = [draw(st.integers(2, 6)) * 1.0 for _ in range(rows)]
    xs = [sum(widths[:i]) for i in range(cols)]
    ys = [sum(depths[:j]) for j in range(rows)]
    rooms, doors, furniture = [], [], []
    for j in range(rows):
        for i in range(cols):
            rid = f"room_{j}_{i}"
            rooms.append(
                {"id": rid, "type": "room", "x": xs[i], "y": ys[j], "width": widths[i],
                 "depth": depths[j]}
            )  # fmt: skip
            furniture.append(
                {"id": f"table_{j}_{i}", "type": "table", "room": rid,
                 "x": xs[i] + widths[i] / 2, "y": ys[j] + depths[j] / 2}
            )  # fmt: skip
            if i:
                at = draw(st.floats(0.25, 0.75))
                doors.append(
                    {"rooms": [f"room_{j}_{i - 1}", rid], "x": xs[i], "y": ys[j] + at * depths[j]}
                )
            if j and (i == 0 or draw(st.booleans())):
                at = draw(st.floats(0.25, 0.75))
                doors.append(
                    {"rooms": [f"room_{j - 1}_{i}", rid], "x": xs[i] + at * widths[i], "y": ys[j]}
                )
    data = {"scene_id": f"house_{cols}x{rows}", "rooms": rooms, "doors": doors}
    return Scene.model_validate({**data, "furniture": furniture})


@lru_cache(maxsize=256)
def geometry_of(scene: Scene) -> Geometry:
    """The scene's Geometry, built once per scene."""
    return Geometry(scene)


@st.composite
def positions(draw: st.DrawFn, scene: Scene, room: str | None = None) -> Point:
    """A point strictly inside a room of ``scene`` (``room``, or any)."""
    rooms = [r for r in scene.rooms if room is None or r.id == room]
    r = draw(st.sampled_from(rooms))
    # A share of the room on a grid of 1/64: spread over the room, and shrinking to a corner.
    fx, fy = draw(st.integers(0, 64)) / 64, draw(st.integers(0, 64)) / 64
    x = r.x + MARGIN + fx * (r.width - 2 * MARGIN)
    y = r.y + MARGIN + fy * (r.depth - 2 * MARGIN)
    return (x, y)


@st.composite
def endpoints(
    draw: st.DrawFn, scene: Scene, agent_id: str, room: str | None = None, done: bool | None = None
) -> Endpoint:
    """An agent in ``scene``: its true room, or (1 in 8) unknown to the channel."""
    point = draw(positions(scene, room))
    seen = geometry_of(scene).room_of(point)
    if room is None and draw(st.integers(0, 7)) == 0:
        seen = UNKNOWN_ROOM
    is_done = draw(st.booleans()) if done is None else done
    return Endpoint(agent_id, seen, point, is_done)


class ChannelOptions(TypedDict, total=False):
    """:class:`~cpartnr.protocol.channel.ChannelSettings`'s fields, by keyword."""

    range: float
    range_metric: Literal["euclidean", "geodesic"]
    wake_up: bool
    loss_probability: float
    latency: int
    max_chars: int | None
    same_room_only: bool


_METRICS: list[Literal["euclidean", "geodesic"]] = ["euclidean", "geodesic"]


@st.composite
def channel_settings(draw: st.DrawFn, /, **fixed: Unpack[ChannelOptions]) -> ChannelSettings:
    """Channel options (any of them fixed by keyword, e.g. ``latency=0``)."""
    values: ChannelOptions = {
        "range": draw(st.sampled_from([0.0, 3.0, 7.0, 12.0, float("inf")])),
        "range_metric": draw(st.sampled_from(_METRICS)),
        "wake_up": draw(st.booleans()),
        "loss_probability": draw(st.sampled_from([0.0, 0.0, 0.3, 1.0])),
        "latency": draw(st.integers(0, 3)),
        "max_chars": draw(st.none() | st.integers(1, 8)),
        "same_room_only": draw(st.integers(0, 5)) == 0,
    }
    values.update(fixed)
    return ChannelSettings(**values)


def feedback_settings() -> st.SearchStrategy[tuple[str, str]]:
    """A built-in feedback mode and a wording preset, as ``(mode, preset)``."""
    modes = st.sampled_from(["opaque", "binary", "causal", "traceable"])
    return st.tuples(modes, st.sampled_from(["original", "paper"]))


def measure(scene: Scene, a: Point, b: Point, metric: str) -> float:
    """The distance a courier measures between two points by ``metric``."""
    geo = geometry_of(scene)
    if metric == "geodesic":
        return float(geo.path_length(a, b))
    return round(math.hypot(a[0] - b[0], a[1] - b[1]), 2)


@st.composite
def sends(
    draw: st.DrawFn,
    scene: Scene | None = None,
    *,
    text: st.SearchStrategy[str] = TEXTS,
    settings: st.SearchStrategy[ChannelSettings] | None = None,
    same_room: bool = False,
    apart: bool = False,
    recipient_done: bool | None = None,
    step: int | None = None,
) -> Send:
    """One send from the robot to the human in a house, with a seeded RNG.

    Args:
        draw: Hypothesis's draw (given by ``st.composite``).
        scene: the house (default: drawn by :func:`houses`).
        text: the texts.
        settings: the channel settings (default: :func:`channel_settings`).
        same_room: both agents in the same room, which the channel knows.
        apart: the agents in two different rooms (the house has two at least).
        recipient_done: the recipient's Done state (default: drawn).
        step: the send instant (default: drawn).
    """
    house = scene if scene is not None else draw(houses(min_cols=2 if apart else 1))
    sender = draw(endpoints(house, ROBOT))
    room = None
    if apart:
        sender_room = geometry_of(house).room_of(sender.position)
        others = [r.id for r in house.rooms if r.id != sender_room]
        room = others[draw(st.integers(0, len(others) - 1))]
    elif same_room:
        room = house.rooms[draw(st.integers(0, len(house.rooms) - 1))].id
        sender = draw(endpoints(house, ROBOT, room))
    recipient = draw(endpoints(house, HUMAN, room, recipient_done))
    if apart and draw(st.integers(0, 7)) == 0:
        recipient = Endpoint(HUMAN, UNKNOWN_ROOM, recipient.position, recipient.done)
    chosen = draw(settings if settings is not None else channel_settings())
    distance = measure(house, sender.position, recipient.position, chosen.range_metric)
    at = step if step is not None else draw(st.integers(0, 2000))
    rng = random.Random(draw(st.integers(0, 2**32 - 1)))
    return Send(sender, recipient, draw(text), distance, at, rng, chosen, geometry_of(house))


@st.composite
def deliveries(draw: st.DrawFn, rooms: Sequence[str] = ("kitchen_1", "hallway_1")) -> Delivery:
    """A channel model's verdict of any reason (what a feedback mode is given)."""
    reason = draw(st.sampled_from(REASONS))
    delivered = reason == "delivered"
    return Delivery(
        delivered,
        reason,
        draw(st.sampled_from([ROBOT, HUMAN])),
        draw(st.sampled_from([*rooms, UNKNOWN_ROOM])),
        draw(st.sampled_from([0.0, 1.5, 3.25, 7.0, 12.0])),
        draw(TEXTS.filter(str.strip)) if reason != "empty" else "",
        woken=delivered and draw(st.booleans()),
    )


@st.composite
def delivery_pairs(draw: st.DrawFn) -> tuple[Delivery, Delivery]:
    """Two verdicts that differ in one thing: the reason, the recipient, the room, ..."""
    first, other = draw(deliveries()), draw(deliveries())
    change = draw(st.sampled_from(["reason", "recipient", "reason", "partner_room", "distance"]))
    if change == "reason":  # another reason, the same for the rest
        reason = draw(st.sampled_from([r for r in REASONS if r != first.reason]))
        text = first.text or draw(TEXTS.filter(str.strip))
        second = replace(
            first, reason=reason, delivered=reason == "delivered",
            woken=reason == "delivered" and first.woken, text="" if reason == "empty" else text,
        )  # fmt: skip
    elif change == "text" and first.reason == "empty":
        second = first
    else:
        second = replace(first, **{change: getattr(other, change)})
    return first, second


@st.composite
def episodes(draw: st.DrawFn, apart: bool = False) -> tuple[Scene, Episode]:
    """A whole episode in a drawn house: bring the cup from one table to another.

    Args:
        draw: Hypothesis's draw (given by ``st.composite``).
        apart: the agents start in two different rooms.
    """
    house = draw(houses(min_cols=2 if apart else 1))
    tables = [f.id for f in house.furniture]
    start, goal = draw(st.permutations(tables))[:2] if len(tables) > 1 else (tables[0],) * 2
    robot = draw(positions(house))
    rooms = [r.id for r in house.rooms if not apart or not r.contains(*robot)]
    human = draw(positions(house, rooms[draw(st.integers(0, len(rooms) - 1))]))
    episode = Episode.model_validate(
        {
            "episode_id": f"{house.scene_id}_cup",
            "scene_id": house.scene_id,
            "instruction": "Bring the cup to the other table.",
            "objects": [{"id": "cup_0", "type": "cup", "on": start}],
            "agents": {ROBOT: {"x": robot[0], "y": robot[1]},
                       HUMAN: {"x": human[0], "y": human[1]}},
            "evaluation": {
                "propositions": [
                    {"function": "is_on_top",
                     "args": {"object_handles": ["cup_0"], "receptacle_handles": [goal]}}
                ]
            },
        }
    )  # fmt: skip
    return house, episode
