"""The built-in channel models: partnr is decide(), walls and fading on a handmade house."""

from __future__ import annotations

import random
from typing import Any

import pytest
from hypothesis import given, settings

from cpartnr.protocol.channel import ChannelSettings, Endpoint, Send
from cpartnr.scene.geometry import Geometry, Point
from cpartnr.scene.models import Scene
from cpartnr.sim.channel import decide
from cpartnr.sim.channel_models import FadingChannel, PartnrChannel, WallsChannel, walls_crossed
from cpartnr.testing import strategies as cst

# A [0,4]x[0,4], B [4,8]x[0,4], C [8,12]x[0,4] in a row; D [0,4]x[4,8] above A.
# Doors: A-B at (4, 2), B-C at (8, 1), A-D at (1, 4).
HOUSE = Scene.model_validate(
    {
        "scene_id": "handmade",
        "rooms": [
            {"id": "a", "type": "room", "x": 0.0, "y": 0.0, "width": 4.0, "depth": 4.0},
            {"id": "b", "type": "room", "x": 4.0, "y": 0.0, "width": 4.0, "depth": 4.0},
            {"id": "c", "type": "room", "x": 8.0, "y": 0.0, "width": 4.0, "depth": 4.0},
            {"id": "d", "type": "room", "x": 0.0, "y": 4.0, "width": 4.0, "depth": 4.0},
        ],
        "doors": [
            {"rooms": ["a", "b"], "x": 4.0, "y": 2.0},
            {"rooms": ["b", "c"], "x": 8.0, "y": 1.0},
            {"rooms": ["a", "d"], "x": 1.0, "y": 4.0},
        ],
    }
)
GEO = Geometry(HOUSE)


@pytest.mark.parametrize(
    ("a", "b", "walls"),
    [
        ((2.0, 2.0), (3.0, 3.0), 0),  # inside one room
        ((2.0, 2.0), (6.0, 2.0), 0),  # through the A-B door
        ((2.0, 1.0), (6.0, 1.0), 1),  # the A-B wall, 1 m from its door
        ((2.0, 2.0), (10.0, 2.0), 1),  # A-B door, then the B-C wall 1 m from its door
        ((2.0, 1.0), (10.0, 1.0), 1),  # the A-B wall, then the B-C door
        ((2.0, 3.0), (10.0, 3.0), 2),  # two walls
        ((2.0, 6.0), (2.0, 2.0), 1),  # D to A, 1 m beside their door
        ((1.0, 6.0), (1.0, 2.0), 0),  # D to A through the door
        ((3.0, 6.0), (6.0, 2.0), 2),  # out of D's side wall, into B's top wall
        ((4.0, 2.0), (6.0, 3.0), 0),  # standing in a door
    ],
)
def test_walls_crossed_on_the_handmade_house(a: Point, b: Point, walls: int) -> None:
    assert walls_crossed(HOUSE, a, b) == walls
    assert walls_crossed(HOUSE, b, a) == walls  # the same line either way


def test_a_wider_door_is_an_opening() -> None:
    assert walls_crossed(HOUSE, (2.0, 6.0), (2.0, 2.0), door_width=2.2) == 0
    assert walls_crossed(HOUSE, (2.0, 2.0), (6.0, 2.0), door_width=0.0) == 0  # on the point
    assert walls_crossed(HOUSE, (2.0, 2.2), (6.0, 2.2), door_width=0.0) == 1


def send(a: Point, b: Point, text: str = "hi", rng: random.Random | None = None, **kw: Any) -> Send:
    """A send on the handmade house from a to b (true rooms, Euclidean distance)."""
    distance = round(((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2) ** 0.5, 2)
    done = kw.pop("done", False)
    return Send(
        Endpoint("agent_0", GEO.room_of(a), a),
        Endpoint("agent_1", GEO.room_of(b), b, done),
        text,
        distance,
        0,
        rng or random.Random(0),
        ChannelSettings(**kw),
        GEO,
    )


def test_walls_delivers_through_at_most_max_walls() -> None:
    one, none = WallsChannel(max_walls=1), WallsChannel(max_walls=0)
    assert one.deliver(send((2.0, 1.0), (6.0, 1.0))).delivered
    assert one.deliver(send((2.0, 3.0), (10.0, 3.0))).reason == "out_of_range"
    assert none.deliver(send((2.0, 1.0), (6.0, 1.0))).reason == "out_of_range"
    assert none.deliver(send((2.0, 2.0), (6.0, 2.0))).delivered
    # the range is not the walls model's business: 8 m through one wall arrive at range 3
    assert one.deliver(send((2.0, 2.0), (10.0, 2.0), range=3.0)).delivered
    assert one.deliver(send((2.0, 2.0), (6.0, 2.0), done=True, wake_up=False)).reason == (
        "partner_done"
    )
    assert one.deliver(send((2.0, 2.0), (6.0, 2.0), "   ")).reason == "empty"


def test_walls_rejects_bad_options() -> None:
    with pytest.raises(ValueError, match="max_walls"):
        WallsChannel(max_walls=-1)
    with pytest.raises(ValueError, match="door_width"):
        WallsChannel(door_width=-0.5)


class Drawn(random.Random):
    """An RNG whose next draw is known (a known-answer test of a probability)."""

    def __init__(self, value: float) -> None:
        super().__init__(0)
        self.value = value

    def random(self) -> float:
        return self.value


def test_fading_halves_every_half_distance() -> None:
    fading = FadingChannel(half_distance=5.0)
    assert [fading.probability(d) for d in (0.0, 5.0, 10.0)] == [1.0, 0.5, 0.25]
    far = ((1.0, 2.0), (11.0, 2.0))  # 10 m apart, range inf
    inf = float("inf")
    assert fading.deliver(send(*far, rng=Drawn(0.24), range=inf)).delivered
    assert fading.deliver(send(*far, rng=Drawn(0.26), range=inf)).reason == "lost"
    # loss_probability multiplies in: 0.25 * (1 - 0.5) = 0.125
    assert fading.deliver(send(*far, rng=Drawn(0.12), range=inf, loss_probability=0.5)).delivered
    assert not fading.deliver(
        send(*far, rng=Drawn(0.13), range=inf, loss_probability=0.5)
    ).delivered
    # beyond the range nothing arrives, whatever the draw
    assert fading.deliver(send(*far, rng=Drawn(0.0), range=7.0)).reason == "out_of_range"


def test_fading_delivers_the_documented_share_with_a_seeded_rng() -> None:
    fading = FadingChannel(half_distance=5.0)
    arrived = sum(
        fading.deliver(send((1.0, 2.0), (6.0, 2.0), rng=random.Random(seed))).delivered
        for seed in range(2000)
    )
    assert abs(arrived / 2000 - 0.5) < 0.04
    again = [fading.deliver(send((1.0, 2.0), (6.0, 2.0), rng=random.Random(s))) for s in (3, 3)]
    assert again[0] == again[1]


def test_fading_rejects_a_bad_half_distance() -> None:
    with pytest.raises(ValueError, match="half_distance"):
        FadingChannel(half_distance=0)


@settings(max_examples=80)
@given(cst.sends())
def test_partnr_is_the_papers_decide(s: Send) -> None:
    state = s.rng.getstate()
    got = PartnrChannel().deliver(s)
    rng = random.Random()
    rng.setstate(state)
    cfg = s.settings
    expected = decide(
        s.text,
        recipient=s.recipient.agent_id,
        sender_room=s.sender.room,
        recipient_room=s.recipient.room,
        distance_m=s.distance,
        range_m=cfg.range,
        recipient_done=s.recipient.done,
        wake_up=cfg.wake_up,
        loss_draw=rng.random() if cfg.loss_probability > 0 else None,
        loss_probability=cfg.loss_probability,
        max_chars=cfg.max_chars,
        same_room_only=cfg.same_room_only,
    )
    assert got.delay == (cfg.latency if got.delivered else 0)
    assert (got.delivered, got.reason, got.text, got.woken, got.distance) == (
        expected.delivered, expected.reason, expected.text, expected.woken, expected.distance,
    )  # fmt: skip


@settings(max_examples=20)
@given(cst.episodes(apart=True))
def test_walls_in_the_engine_delivers_exactly_through_open_lines(
    drawn: tuple[Scene, Any],
) -> None:
    """A whole drawn episode: the first send (no one has moved) meets the closed form."""
    from cpartnr.agents.script import ScriptAgent
    from cpartnr.sim.config import SimConfig
    from cpartnr.sim.engine import play_episode

    scene, episode = drawn
    agents = {
        "agent_0": ScriptAgent("agent_0", ["SendMessageTool[hello]"]),
        "agent_1": ScriptAgent("agent_1", ["Wait[]"]),
    }
    config = SimConfig(condition="causal", channel="walls", channel_option=["max_walls=0"])
    out = play_episode(scene, episode, agents, config, record_events=False)
    a, b = (episode.agents[i] for i in ("agent_0", "agent_1"))
    open_line = walls_crossed(scene, (a.x, a.y), (b.x, b.y)) == 0
    assert out.messages[0].reason == ("delivered" if open_line else "out_of_range")
