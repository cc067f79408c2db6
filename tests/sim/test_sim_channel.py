"""The message channel's rules and feedback texts (semantics.md, "The message channel")."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from cpartnr.errors import InputFileError
from cpartnr.protocol.tools import MessageFeedback
from cpartnr.sim.channel import (
    DEFAULT_PRESET,
    EMPTY_TEXT,
    MODES,
    REASONS,
    UNKNOWN_ROOM,
    Delivery,
    decide,
    dropped,
    effective_range,
    estimated_room,
    feedback_kind,
    feedback_text,
    feedback_texts,
    in_range,
    load_feedback_texts,
    message_line,
    rounded_distance,
    same_room,
)

PRESETS = ("paper", "original")
ROOMS = ("kitchen_1", "hallway_1", "bedroom_1", "living_room_1")

rooms = st.sampled_from(ROOMS)
distances = st.floats(min_value=0.0, max_value=40.0, allow_nan=False)
ranges = st.one_of(
    st.sampled_from([0.0, 3.5, 7.0, 10.0, math.inf]),
    st.floats(min_value=0.0, max_value=40.0, allow_nan=False),
)


def send(text: str = "hello", **overrides: Any) -> Delivery:
    """decide() with the defaults of an ordinary in-range send between two rooms."""
    args: dict[str, Any] = {
        "recipient": "agent_1",
        "sender_room": "kitchen_1",
        "recipient_room": "hallway_1",
        "distance_m": 3.0,
        "range_m": 7.0,
        "recipient_done": False,
        "wake_up": True,
        "loss_draw": None,
        "loss_probability": 0.0,
        "max_chars": None,
    }
    args.update(overrides)
    return decide(text, **args)


@st.composite
def deliveries(draw: st.DrawFn) -> Delivery:
    """Any non-empty send, whatever its fate (a dropped one included)."""
    probability = draw(st.sampled_from([0.0, 0.3, 1.0]))
    if draw(st.integers(0, 9)) == 0:
        recipient = draw(st.sampled_from(["agent_0", "agent_1"]))
        return dropped("hello", recipient=recipient, max_chars=None)
    return send(
        draw(st.text(min_size=1).filter(str.strip)),
        recipient=draw(st.sampled_from(["agent_0", "agent_1"])),
        sender_room=draw(rooms),
        recipient_room=draw(rooms),
        distance_m=draw(distances),
        range_m=draw(ranges),
        recipient_done=draw(st.booleans()),
        wake_up=draw(st.booleans()),
        loss_draw=draw(st.floats(min_value=0.0, max_value=0.999)),
        loss_probability=probability,
    )


# --- the delivery rule ---------------------------------------------------------------------


def test_rounded_distance() -> None:
    assert rounded_distance((0.0, 0.0), (3.0, 4.0)) == 5.0
    assert rounded_distance((0.0, 0.0), (1.0, 1.0)) == 1.41
    assert rounded_distance((1.0, 1.0), (1.0, 1.0)) == 0.0


def test_rounding_to_two_decimals_decides_the_edge() -> None:
    assert in_range(False, 7.004, 7.0)
    assert not in_range(False, 7.006, 7.0)
    assert send(distance_m=7.004).delivered
    assert send(distance_m=7.006).reason == "out_of_range"


def test_range_zero_means_any_distance_as_in_the_original() -> None:
    # send_message_tool.py:55-56 turns a range of 0 into inf (the shipped yaml sets 0.0)
    assert in_range(False, 25.0, 0.0)
    assert send(distance_m=40.0, range_m=0.0).delivered
    assert effective_range(0.0) == math.inf
    assert effective_range(7.0) == 7.0


def test_same_room_only_ignores_the_range() -> None:
    assert in_range(True, 25.0, 7.0, same_room_only=True)
    assert not in_range(False, 0.0, math.inf, same_room_only=True)
    assert send(distance_m=0.0, same_room_only=True).reason == "out_of_range"
    assert send(distance_m=9.0, same_room_only=True, recipient_room="kitchen_1").delivered
    assert effective_range(7.0, same_room_only=True) == 0.0


def test_unknown_is_never_the_same_room() -> None:
    # send_message_tool.py:125-129: both rooms must be known
    assert not same_room(UNKNOWN_ROOM, UNKNOWN_ROOM)
    assert same_room("kitchen_1", "kitchen_1")
    far = {"distance_m": 9.0, "sender_room": UNKNOWN_ROOM, "recipient_room": UNKNOWN_ROOM}
    assert send(**far).reason == "out_of_range"
    assert send(**{**far, "sender_room": "kitchen_1", "recipient_room": "kitchen_1"}).delivered


# --- the robot's room estimate (dynamic_world_graph.py:423-455) --------------------------


def test_the_five_nearest_entities_vote_and_objects_do_not() -> None:
    kitchen = [((float(x), 0.0), "kitchen_1") for x in (1, 2, 3)]
    hall = [((float(x), 0.0), "hallway_1") for x in (4, 5, 6, 7)]
    assert estimated_room((0.0, 0.0), kitchen + hall) == "kitchen_1"  # 3 of the 5 nearest
    assert estimated_room((8.0, 0.0), kitchen + hall) == "hallway_1"
    # two objects next to the agent take two of the five places and vote for no room
    objects: list[tuple[tuple[float, float], str | None]] = [((0.1, 0.0), None)] * 2
    assert estimated_room((0.0, 0.0), objects + kitchen[:2] + hall) == "kitchen_1"
    assert estimated_room((3.5, 0.0), objects + hall + kitchen) == "hallway_1"


def test_a_tie_goes_to_the_room_seen_first_among_the_nearest() -> None:
    entities = [((1.0, 0.0), "hallway_1"), ((2.0, 0.0), "kitchen_1"), ((3.0, 0.0), "kitchen_1")]
    entities += [((4.0, 0.0), "hallway_1")]
    assert estimated_room((0.0, 0.0), entities) == "hallway_1"
    assert estimated_room((5.0, 0.0), entities) == "hallway_1"
    assert estimated_room((1.9, 0.0), entities) == "kitchen_1"


points = st.tuples(st.floats(-20.0, 20.0), st.floats(-20.0, 20.0))


@given(
    point=points,
    entities=st.lists(st.tuples(points, st.one_of(st.none(), rooms)), max_size=12),
)
def test_the_estimate_is_a_room_of_the_five_nearest_or_unknown(
    point: tuple[float, float], entities: list[tuple[tuple[float, float], str | None]]
) -> None:
    room = estimated_room(point, entities)
    near = sorted(entities, key=lambda e: math.hypot(e[0][0] - point[0], e[0][1] - point[1]))[:5]
    voters = [r for _, r in near if r is not None]
    assert room == (UNKNOWN_ROOM if not voters else room)
    if voters:
        assert room in voters
        assert voters.count(room) == max(voters.count(r) for r in voters)


grid = st.tuples(st.integers(-3, 3).map(float), st.integers(-3, 3).map(float))


@given(
    point=grid,
    entities=st.lists(st.tuples(grid, st.one_of(st.none(), rooms)), max_size=40),
)
def test_the_estimate_is_the_stable_sorts_vote_on_ties(
    point: tuple[float, float], entities: list[tuple[tuple[float, float], str | None]]
) -> None:
    # On a grid many entities lie at one distance: the five voters are the first five of
    # a stable sort by distance (graph order on ties), the winner the first to its maximum.
    near = sorted(entities, key=lambda e: math.hypot(e[0][0] - point[0], e[0][1] - point[1]))
    votes: dict[str, int] = {}
    for _, r in near[:5]:
        if r is not None:
            votes[r] = votes.get(r, 0) + 1
    expected = max(votes, key=lambda r: votes[r]) if votes else UNKNOWN_ROOM
    assert estimated_room(point, entities) == expected


def test_no_voting_entity_is_unknown() -> None:
    assert estimated_room((0.0, 0.0), []) == UNKNOWN_ROOM
    objects: list[tuple[tuple[float, float], str | None]] = [((0.5, 0.0), None)] * 5
    assert estimated_room((0.0, 0.0), [*objects, ((1.0, 0.0), "kitchen_1")]) == UNKNOWN_ROOM


@given(distance=distances, range_m=ranges)
def test_same_room_always_in_range(distance: float, range_m: float) -> None:
    assert in_range(True, distance, range_m)


@given(distance=distances, small=ranges, extra=st.floats(min_value=0.0, max_value=40.0))
def test_a_larger_range_never_delivers_to_fewer(
    distance: float, small: float, extra: float
) -> None:
    # 0 is the largest range there is (any distance)
    if in_range(False, distance, small):
        assert in_range(False, distance, effective_range(small) + extra)


@given(distance=distances, range_m=ranges)
def test_beyond_range_in_another_room_never_delivers(distance: float, range_m: float) -> None:
    if round(distance, 2) > effective_range(range_m):
        assert not in_range(False, distance, range_m)
        assert send(distance_m=distance, range_m=range_m).reason == "out_of_range"


@given(
    sender=rooms, recipient=rooms, distance=distances, range_m=ranges, done=st.booleans(),
    wake=st.booleans(), draw=st.floats(0.0, 0.999), probability=st.floats(0.0, 1.0),
)  # fmt: skip
def test_delivery_obeys_the_rule(
    sender: str, recipient: str, distance: float, range_m: float, done: bool, wake: bool,
    draw: float, probability: float,
) -> None:  # fmt: skip
    d = send(
        sender_room=sender, recipient_room=recipient, distance_m=distance, range_m=range_m,
        recipient_done=done, wake_up=wake, loss_draw=draw, loss_probability=probability,
    )  # fmt: skip
    hears = sender == recipient or round(distance, 2) <= (range_m or math.inf)
    expected = (not done or wake) and hears and not draw < probability
    assert d.delivered == expected
    assert d.delivered == (d.reason == "delivered")
    assert d.woken == (d.delivered and done)


@given(distance=distances, sender=rooms, recipient=rooms, done=st.booleans())
def test_same_room_or_inf_range_delivers_unless_done_lost_or_empty(
    distance: float, sender: str, recipient: str, done: bool
) -> None:
    wake = send(
        sender_room=sender, recipient_room=recipient, distance_m=distance, range_m=math.inf,
        recipient_done=done, wake_up=True,
    )  # fmt: skip
    assert wake.delivered
    assert wake.woken == done
    same = send(sender_room=sender, recipient_room=sender, distance_m=distance, same_room_only=True)
    assert same.delivered


def test_done_partner_without_wake_up_loses_the_message_even_in_the_same_room() -> None:
    d = send(recipient_done=True, wake_up=False, recipient_room="kitchen_1", distance_m=0.0)
    assert (d.delivered, d.reason, d.woken) == (False, "partner_done", False)


def test_done_without_wake_up_is_the_reason_even_out_of_range() -> None:
    # the original's traceable text reports "Done" for such a partner, not its distance
    d = send(recipient_done=True, wake_up=False, distance_m=30.0)
    assert d.reason == "partner_done"
    assert send("  ", recipient_done=True, wake_up=False).reason == "empty"


def test_done_partner_with_wake_up_is_delivered_and_woken() -> None:
    d = send(recipient_done=True, wake_up=True)
    assert (d.delivered, d.reason, d.woken) == (True, "delivered", True)
    far = send(recipient_done=True, wake_up=True, distance_m=9.0)
    assert (far.reason, far.woken) == ("out_of_range", False)


@pytest.mark.parametrize("text", ["", "   ", "\n\t"])
def test_empty_text_fails_in_every_mode(text: str) -> None:
    d = send(text, recipient_room="kitchen_1")
    assert (d.delivered, d.reason) == (False, "empty")
    # the original (send_message_tool.py:175-181): no prefix, the example with causal
    example = EMPTY_TEXT + " (ex. SendMessageTool[Message_content])"
    expected = {"opaque": EMPTY_TEXT, "binary": EMPTY_TEXT, "causal": example, "traceable": example}
    for mode in MODES:
        assert feedback_text(mode, d, range_m=7.0) == expected[mode]
        paper = feedback_text(mode, d, range_m=7.0, preset="paper")
        assert paper == "Unexpected failure! - " + EMPTY_TEXT


def test_loss_draw_below_probability_loses() -> None:
    assert send(loss_draw=0.29, loss_probability=0.3).reason == "lost"
    assert send(loss_draw=0.3, loss_probability=0.3).delivered
    assert send(loss_draw=0.999, loss_probability=1.0).reason == "lost"
    assert send(loss_draw=0.0, loss_probability=0.0).delivered
    # the range is checked first: an out-of-range message is not "lost"
    assert send(distance_m=9.0, loss_draw=0.0, loss_probability=1.0).reason == "out_of_range"


def test_positive_loss_probability_needs_a_draw() -> None:
    with pytest.raises(ValueError, match="loss_draw"):
        send(loss_probability=0.5)


def test_text_is_stripped_and_cut_to_max_chars() -> None:
    assert send("  hi there  ").text == "hi there"
    assert send("  hi there  ", max_chars=4).text == "hi t"
    assert send("hi", max_chars=4).text == "hi"


def test_delivery_records_partner_and_rounded_distance() -> None:
    d = send(distance_m=8.3149, range_m=math.inf, recipient="agent_0")
    assert (d.recipient, d.partner_room, d.distance) == ("agent_0", "hallway_1", 8.31)


# --- feedback texts ------------------------------------------------------------------------


def test_paper_texts_word_for_word() -> None:
    ok = send()
    far = send(distance_m=8.31)
    done = send(recipient_done=True, wake_up=False)
    expected = {
        "opaque": ["Message sent. Delivery status unknown."] * 3,
        "binary": ["Message delivered.", "Message failed.", "Message failed."],
        "causal": [
            "Message delivered.",
            "Message failed (partner not in the same room or beyond 7.0m range).",
            "Message failed (partner is done).",
        ],
        "traceable": [
            "Message delivered.",
            "Message failed (partner not in the same room or beyond 7.0m range)."
            " Partner is in 'hallway_1', approximately 8.3m away.",
            "Message failed (partner is done). Partner is done.",
        ],
    }
    for mode, texts in expected.items():
        got = [feedback_text(mode, d, range_m=7.0, preset="paper") for d in (ok, far, done)]
        assert got == texts


def test_original_texts_word_for_word() -> None:
    far = send(distance_m=8.31)
    done = send(recipient_done=True, wake_up=False)
    assert DEFAULT_PRESET == "original"
    texts = {mode: feedback_text(mode, far, range_m=7.0) for mode in MODES}
    assert texts == {
        "opaque": "Message sent done, but it's unclear if the other agent received it.",
        "binary": "Message send failed",
        "causal": "Message send failed (not in the same room or within 7.0 meters)",
        "traceable": "Message send failed (not in the same room or within 7.0 meters)"
        " [Agent 1 in hallway_1 Distance: 8.31m]",
    }
    assert feedback_text("traceable", done, range_m=7.0, preset="original") == (
        "Message send failed (not in the same room or within 7.0 meters) [Agent 1: Done]"
    )
    # causal: one reason for every failure, a Done partner included (:149-150)
    assert feedback_text("causal", done, range_m=7.0) == texts["causal"]
    assert feedback_text("binary", send(), range_m=7.0, preset="original") == (
        "Successfully sent message: Agent 1"
    )
    unknown = send(distance_m=8.31, recipient_room=UNKNOWN_ROOM)
    assert feedback_text("traceable", unknown, range_m=7.0).endswith(
        "[Agent 1 in unknown Distance: 8.31m]"
    )


def test_original_dropped_texts_have_no_detail() -> None:
    # first_message_drop: the recipient loop ran over no agent (send_message_tool.py:184-188)
    d = dropped("hi", recipient="agent_1", max_chars=None)
    assert (d.delivered, d.reason) == (False, "dropped")
    assert dropped(" ", recipient="agent_1", max_chars=None).reason == "empty"
    texts = {mode: feedback_text(mode, d, range_m=7.0) for mode in MODES}
    causal = "Message send failed (not in the same room or within 7.0 meters)"
    assert texts == {
        "opaque": "Message sent done, but it's unclear if the other agent received it.",
        "binary": "Message send failed",
        "causal": causal,
        "traceable": causal + " ",  # " " + " ".join([]) (:160)
    }
    assert feedback_kind("traceable", d) == MessageFeedback("message_failed")
    assert feedback_kind("opaque", d) == MessageFeedback("message_unconfirmed")


def test_the_original_prints_an_infinite_range_as_inf() -> None:
    # a range of 0 is inf there (:55-56), printed by str() (:150); with inf only a Done
    # partner fails, and its causal text still names the range
    done = send(recipient_done=True, wake_up=False, range_m=0.0)
    assert feedback_text("causal", done, range_m=effective_range(0.0)) == (
        "Message send failed (not in the same room or within inf meters)"
    )
    assert feedback_text("traceable", done, range_m=math.inf) == (
        "Message send failed (not in the same room or within inf meters) [Agent 1: Done]"
    )


def test_the_paper_never_prints_inf() -> None:
    far = send(distance_m=12.0, range_m=10.5)
    assert "10.5" in feedback_text("causal", far, range_m=10.5, preset="paper")
    for reason_delivery in (far, send(recipient_done=True, wake_up=False)):
        for mode in MODES:
            text = feedback_text(mode, reason_delivery, range_m=math.inf, preset="paper")
            assert "inf" not in text


@pytest.mark.parametrize("preset", PRESETS)
def test_a_configured_range_is_printed_as_configured(preset: str) -> None:
    far = send(distance_m=12.0, range_m=10.5)
    assert "10.5" in feedback_text("causal", far, range_m=10.5, preset=preset)


def test_feedback_kinds_of_the_original_preset() -> None:
    done = send(recipient_done=True, wake_up=False)
    far = send(distance_m=9.0)
    assert feedback_kind("causal", done) == MessageFeedback("message_failed")
    assert feedback_kind("traceable", done) == MessageFeedback("partner_done")
    assert feedback_kind("traceable", far) == MessageFeedback("message_failed", "hallway_1")
    assert feedback_kind("binary", send()) == MessageFeedback("message_delivered")
    # "unknown" is printed, but it is not a room an agent could walk to
    unknown = send(distance_m=9.0, recipient_room=UNKNOWN_ROOM)
    assert feedback_kind("traceable", unknown) == MessageFeedback("message_failed")


@pytest.mark.parametrize("preset", PRESETS)
@given(a=deliveries(), b=deliveries())
def test_opaque_feedback_is_independent_of_delivery(preset: str, a: Delivery, b: Delivery) -> None:
    assert feedback_text("opaque", a, range_m=7.0, preset=preset) == feedback_text(
        "opaque", b, range_m=7.0, preset=preset
    )


@pytest.mark.parametrize("preset", PRESETS)
@given(a=deliveries(), b=deliveries())
def test_binary_reveals_delivery_only(preset: str, a: Delivery, b: Delivery) -> None:
    same_recipient = a.recipient == b.recipient  # the original names who received it
    ta = feedback_text("binary", a, range_m=7.0, preset=preset)
    tb = feedback_text("binary", b, range_m=7.0, preset=preset)
    if a.delivered == b.delivered and (same_recipient or not a.delivered):
        assert ta == tb
    if a.delivered != b.delivered:
        assert ta != tb


@pytest.mark.parametrize("preset", PRESETS)
@given(a=deliveries(), b=deliveries(), range_m=ranges)
def test_causal_adds_the_reason_only(preset: str, a: Delivery, b: Delivery, range_m: float) -> None:
    ta = feedback_text("causal", a, range_m=range_m, preset=preset)
    tb = feedback_text("causal", b, range_m=range_m, preset=preset)
    if a.reason == b.reason and (a.recipient == b.recipient or not a.delivered):
        assert ta == tb
    if preset == "paper" and a.reason != b.reason:
        assert ta != tb


@pytest.mark.parametrize("preset", PRESETS)
@given(a=deliveries(), b=deliveries())
def test_traceable_adds_room_and_distance_only(preset: str, a: Delivery, b: Delivery) -> None:
    ta = feedback_text("traceable", a, range_m=7.0, preset=preset)
    causal = feedback_text("causal", a, range_m=7.0, preset=preset)
    assert ta.startswith(causal)
    same_place = (a.partner_room, a.distance, a.recipient) == (
        b.partner_room,
        b.distance,
        b.recipient,
    )
    told_apart = same_place or a.reason in ("partner_done", "delivered")
    named_alike = a.recipient == b.recipient or preset == "paper"
    if a.reason == b.reason and told_apart and named_alike:
        assert ta == feedback_text("traceable", b, range_m=7.0, preset=preset)


def test_traceable_prints_distance_with_one_decimal() -> None:
    d = send(distance_m=8.26, range_m=7.0)
    assert "approximately 8.3m away" in feedback_text("traceable", d, range_m=7.0, preset="paper")


def test_unknown_mode_is_rejected() -> None:
    with pytest.raises(ValueError, match="no_message"):
        feedback_text("no_message", send(), range_m=7.0)


def test_message_line() -> None:
    # the original (zero_shot_react_message.py:71, 123): integer uid, no quotes
    assert message_line("agent_0", "hi there") == "Message from Agent 0: hi there"
    assert message_line("agent_1", 'say "x"') == 'Message from Agent 1: say "x"'
    assert message_line("agent_0", "hi there", "paper") == 'Message from Agent_0: "hi there"'
    assert message_line("agent_1", "x", "paper") == 'Message from Agent_1: "x"'


# --- the wording files ---------------------------------------------------------------------


def test_presets_hold_a_text_for_every_mode_and_reason() -> None:
    for preset in PRESETS:
        texts = feedback_texts(preset)
        assert set(texts.templates) == {(m, r) for m in MODES for r in REASONS}
    assert feedback_texts("paper") is feedback_texts("paper")


def _write(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "texts.toml"
    path.write_text(body, encoding="utf-8")
    return path


def test_unknown_preset_is_a_one_line_error() -> None:
    with pytest.raises(InputFileError, match="no such file"):
        feedback_texts("nonexistent")


def test_bad_wording_files_are_one_line_errors(tmp_path: Path) -> None:
    paper = (Path(__file__).parents[2] / "prompts" / "feedback" / "paper.toml").read_text()
    cases = {
        "not valid TOML": "range = ",
        "causal.lost: field required": paper.replace('lost = "Message failed (message lost', "#"),
        "unknown placeholder {where}": paper.replace("'{room}'", "{where}", 1),
        "range: only the placeholder": paper.replace('range = "{metres}m"', 'range = "{m}"'),
        "opaquee: unknown field": paper.replace("[opaque]", "[opaquee]"),
        "opaque: field required": paper[: paper.index("[opaque]")]
        + paper[paper.index("[binary]") :],
        "binary.wrong: unknown field": paper.replace("[binary]", "[binary]\nwrong = 'x'"),
        "colour: unknown field": "colour = 'red'\n" + paper,
        "message_line: field required": paper.replace("message_line = ", "# "),
        "message_line: needs exactly": paper.replace('"{text}"', '"{txt}"'),
        "causal.dropped: field required": paper.replace('dropped = "Message failed (no r', "#"),
    }
    for message, body in cases.items():
        with pytest.raises(InputFileError, match=message.replace("{", r"\{").replace("(", r"\(")):
            load_feedback_texts(_write(tmp_path, body))
        try:
            load_feedback_texts(_write(tmp_path, body))
        except InputFileError as exc:
            assert "\n" not in str(exc)
