"""Every failure text of semantics.md, reached by a handmade episode in the tiny house.

Tiny house: kitchen_1 (0..6 x 0..5) with counter_0 (1, 1), sink_1 (3, 0.5, faucet),
cabinet_2 (5, 1, articulated), fridge_3 (5.5, 4, articulated); hallway_1 with shelf_4;
living_room_1 with table_5 (12, 2.5) and sofa_6 (14, 4); bedroom_1 with bed_7 and
chest_of_drawers_8 (articulated). The robot starts at (2, 2.5) in the kitchen, the human
at (12, 3) in the living room. cup_0 is on counter_0, plate_1 inside the closed cabinet_2.
"""

from __future__ import annotations

import pytest

from cpartnr.protocol.actions import SYNTAX_ERROR
from cpartnr.rules import FAILURE_PREFIX, NOT_IN_GRAPH, PLACE_API, REARRANGE_API, SKILLS, SUCCESS

FAIL = FAILURE_PREFIX
OK = SUCCESS
PICK_CLOSED = SKILLS["Pick"].reason("inside_closed").text
PICK_TOO_FAR = SKILLS["Pick"].reason("too_far").text
PLACE_CLOSED = SKILLS["Place"].reason("closed_furniture").text
HELD_BY_OTHER = SKILLS["Pick"].reason("held_by_other").text
HUMAN_IN_KITCHEN = (2.0, 2.5)


def test_a_plain_move_succeeds(play, results_of):
    out = play(
        [
            "Navigate[counter_0]",
            "Pick[cup_0]",
            "Navigate[table_5]",
            "Place[cup_0, on, table_5, None, None]",
        ]
    )
    assert results_of(out, "agent_0") == [OK, OK, OK, OK, OK]
    assert out.metrics.success
    assert out.final_state.furniture["cup_0"] == "table_5"


# --- Pick -------------------------------------------------------------------------------


def test_pick_while_grasping_another(play, results_of):
    out = play(["Navigate[counter_0]", "Pick[cup_0]", "Pick[book_2]"])
    assert results_of(out, "agent_0")[2] == FAIL + (
        "Failed to pick book_2! The arm is currently grasping cup_0. "
        "Make the agent place the grasped object first."
    )


def test_pick_furniture_is_not_movable(play, results_of):
    out = play(["Pick[counter_0]"])
    assert results_of(out, "agent_0")[0] == FAIL + "Failed to pick! This is not a movable object."


def test_pick_twice(play, results_of):
    out = play(["Pick[cup_0]", "Pick[cup_0]"])
    # The gripper is checked first, the held object included (the original's text).
    assert results_of(out, "agent_0")[:2] == [
        OK,
        FAIL + "The arm is already grasping cup_0. Make the agent place the cup_0 either on "
        "the floor or at its target location using the place action.",
    ]


def test_pick_held_by_the_other_agent(play, results_of):
    # The human picks the vase in the living room; the robot knows it (robot_sees_human).
    out = play(["Wait[]", "Pick[vase_5]"], ["Navigate[sofa_6]", "Pick[vase_5]"])
    assert results_of(out, "agent_0")[1] == FAIL + "Failed! This object is held by another agent."


def test_pick_inside_closed_furniture(play, results_of):
    out = play(["Navigate[cabinet_2]", "Open[cabinet_2]", "Close[cabinet_2]", "Pick[plate_1]"])
    assert results_of(out, "agent_0")[:4] == [
        OK,
        OK,
        OK,
        FAIL + PICK_CLOSED,
    ]
    assert (
        PICK_CLOSED
        == "Failed to pick! Object is in a closed furniture, you need to open the furniture first."
    )


def test_pick_too_far(play, results_of):
    out = play(["Pick[book_2]"])
    assert results_of(out, "agent_0")[0] == FAIL + "Failed to pick! Not close enough to the object."


def test_pick_at_two_metres_works(play, results_of, episode_with, tiny_episodes):
    # counter_0 is at (1, 1): (1, 3) is exactly 2.0 m away.
    ep = episode_with(tiny_episodes["tiny_move"], robot=(1.0, 3.0))
    assert results_of(play(["Pick[cup_0]"], episode=ep), "agent_0")[0] == OK
    ep = episode_with(tiny_episodes["tiny_move"], robot=(1.0, 3.01))
    assert results_of(play(["Pick[cup_0]"], episode=ep), "agent_0")[0] == FAIL + PICK_TOO_FAR


# --- Place ------------------------------------------------------------------------------


def test_place_wrong_argument_count(play, results_of):
    out = play(["Pick[cup_0]", "Place[cup_0, on, counter_0]"])
    # A call failure: no prefix, no step.
    assert out.actions[1].end_step == out.actions[1].start_step
    assert results_of(out, "agent_0")[1] == (
        "Wrong use of API for place or rearrange. Please use [<object_to_be_moved>, "
        "<spatial_relation>, <furniture/floor to be placed>, <spatial_constraint> "
        "(Optional - None otherwise), <reference_object> (Optional - None otherwise)]"
    )


@pytest.mark.parametrize(
    "call",
    [
        "Place[cup_0, under, counter_0, None, None]",
        "Place[cup_0, on, counter_0, next_to, None]",
        "Place[cup_0, on, counter_0, None, book_2]",
        "Place[cup_0, on, counter_0, beside, book_2]",
    ],
)
def test_place_malformed_arguments(play, results_of, call):
    assert results_of(play(["Pick[cup_0]", call]), "agent_0")[1] == PLACE_API.text


def test_place_without_holding(play, results_of):
    out = play(["Place[cup_0, on, counter_0, None, None]"])
    assert (
        results_of(out, "agent_0")[0]
        == FAIL + "Failed to place! The agent is not holding any object."
    )


def test_place_another_object_than_held(play, results_of):
    out = play(["Pick[cup_0]", "Place[book_2, on, counter_0, None, None]"])
    assert (
        results_of(out, "agent_0")[1] == FAIL + "Failed to place! The agent is not holding book_2."
    )


def test_place_too_far(play, results_of):
    out = play(["Pick[cup_0]", "Place[cup_0, on, table_5, None, None]"])
    assert (
        results_of(out, "agent_0")[1]
        == FAIL + "Failed to place! Not close enough to table_5 or occluded."
    )


def test_place_unsupported_relation(play, results_of):
    out = play(["Pick[cup_0]", "Place[cup_0, within, counter_0, None, None]"])
    assert results_of(out, "agent_0")[1] == FAIL + "No valid placements found for entity counter_0."


def test_place_on_a_room_is_not_a_placement(play, results_of):
    out = play(["Pick[cup_0]", "Place[cup_0, on, kitchen_1, None, None]"])
    assert results_of(out, "agent_0")[1] == (
        FAIL + "Failed to place! Place receptacle is not furniture or floor."
    )


def test_place_within_closed_furniture(play, results_of):
    script = ["Pick[cup_0]", "Navigate[cabinet_2]", "Place[cup_0, within, cabinet_2, None, None]"]
    # The original's oracle Place never checks open or closed: by default it succeeds.
    out = play(script)
    assert results_of(out, "agent_0")[2] == OK
    assert out.final_state.furniture["cup_0"] == "cabinet_2"
    out = play(script, place_checks_open=True)
    assert results_of(out, "agent_0")[2] == FAIL + PLACE_CLOSED
    assert out.final_state.holder["cup_0"] == "agent_0"


def test_place_within_open_furniture(play, results_of):
    script = [
        "Pick[cup_0]",
        "Navigate[cabinet_2]",
        "Open[cabinet_2]",
        "Place[cup_0, within, cabinet_2, None, None]",
    ]
    out = play(script)
    assert results_of(out, "agent_0")[:4] == [OK, OK, OK, OK]
    assert out.final_state.relation["cup_0"] == "within"


def test_place_next_to_reference_elsewhere(play, results_of):
    out = play(["Pick[cup_0]", "Place[cup_0, on, counter_0, next_to, book_2]"])
    assert results_of(out, "agent_0")[1] == FAIL + (
        "No valid placements found for entity counter_0. It looks like the spatial constraint "
        "next_to is not feasible because the reference object book_2 either does not exist or "
        "has not yet been placed on the counter_0. Try placing the grasped object cup_0 on "
        "counter_0 without the spatial constraint next_to."
    )


def test_place_next_to_records_the_relation(play, results_of):
    out = play(
        [
            "Navigate[sofa_6]",
            "Pick[vase_5]",
            "Navigate[table_5]",
            "Place[vase_5, on, table_5, next_to, book_2]",
        ],
        episode="tiny_next_to",
    )
    assert results_of(out, "agent_0")[:4] == [OK, OK, OK, OK]
    assert frozenset(("vase_5", "book_2")) in out.final_state.next_to
    assert out.metrics.success


# --- Open / Close -----------------------------------------------------------------------


def test_open_not_articulated(play, results_of):
    out = play(["Open[counter_0]", "Close[counter_0]"])
    assert results_of(out, "agent_0")[:2] == [
        FAIL + "Failed to Open! counter_0 is not articulated - and cannot be Opened.",
        FAIL + "Failed to Close! counter_0 is not articulated - and cannot be Closed.",
    ]


def test_open_too_far(play, results_of):
    out = play(["Open[chest_of_drawers_8]", "Close[cabinet_2]"])
    assert results_of(out, "agent_0")[:2] == [
        FAIL + "Failed to Open! chest_of_drawers_8 is occluded or too far from agent to Open.",
        FAIL + "Failed to Close! cabinet_2 is occluded or too far from agent to Close.",
    ]


def test_open_then_close(play):
    out = play(["Navigate[fridge_3]", "Open[fridge_3]"])
    assert out.final_state.is_open["fridge_3"] is True
    out = play(["Navigate[fridge_3]", "Open[fridge_3]", "Close[fridge_3]"])
    assert out.final_state.is_open["fridge_3"] is False


# --- state skills -----------------------------------------------------------------------


def test_state_not_afforded(play, results_of):
    out = play(
        human=[
            "Clean[book_2]",
            "PowerOn[book_2]",
            "Fill[vase_5]",
            "Pour[vase_5]",
            "PowerOff[table_5]",
        ]
    )
    assert results_of(out, "agent_1")[:5] == [
        FAIL + "The targeted object does not afford the state: is_clean",
        FAIL + "The targeted object does not afford the state: is_powered_on",
        FAIL + "The targeted object does not afford the state: is_filled",
        FAIL + "The targeted object does not afford the state: is_filled",
        FAIL + "The targeted object does not afford the state: is_powered_on",
    ]


def test_state_too_far(play, results_of, episode_with, tiny_episodes):
    ep = episode_with(tiny_episodes["tiny_clean"], human=(3.0, 0.5))
    out = play(human=["Clean[cup_0]", "Fill[cup_0]"], episode=ep)
    # At the sink; counter_0 (1, 1) is 2.06 m away: beyond the 1.5 m reach.
    assert results_of(out, "agent_1")[:2] == [
        FAIL + "Agent too far from object to clean: Distance 2.06",
        FAIL + "Agent too far from object to fill: Distance 2.06",
    ]


def test_state_skills_check_the_faucet_before_the_distance(
    play, results_of, episode_with, tiny_episodes
):
    ep = episode_with(tiny_episodes["tiny_clean"], human=HUMAN_IN_KITCHEN)
    out = play(human=["Clean[cup_0]", "Fill[cup_0]"], episode=ep)
    # 1.80 m from the cup (too far) and 2.24 m from the sink: the faucet fails first.
    assert results_of(out, "agent_1")[:2] == [
        FAIL + "Object cup_0 requires faucet to clean, but agent is not near faucet.",
        FAIL + "The object is not close enough to a water source",
    ]


def test_pour_checks_holding_before_the_distance(play, results_of, episode_with, tiny_episodes):
    ep = episode_with(tiny_episodes["tiny_fill_pour"], human=(3.0, 0.5))
    out = play(human=["Pour[cup_0]"], episode=ep)
    assert results_of(out, "agent_1")[0] == FAIL + "Unable to pour: Agent is not holding an object"


def test_clean_needs_faucet_for_dishes(play, results_of, episode_with, tiny_episodes):
    ep = episode_with(tiny_episodes["tiny_clean"], human=HUMAN_IN_KITCHEN)
    out = play(human=["Navigate[counter_0]", "Clean[cup_0]", "Fill[cup_0]"], episode=ep)
    assert results_of(out, "agent_1")[1:3] == [
        FAIL + "Object cup_0 requires faucet to clean, but agent is not near faucet.",
        FAIL + "The object is not close enough to a water source",
    ]


def test_clean_and_fill_at_the_sink(play, results_of, episode_with, tiny_episodes):
    ep = episode_with(tiny_episodes["tiny_clean"], human=HUMAN_IN_KITCHEN)
    out = play(
        human=[
            "Navigate[counter_0]",
            "Pick[cup_0]",
            "Navigate[sink_1]",
            "Clean[cup_0]",
            "Fill[cup_0]",
        ],
        episode=ep,
    )
    assert results_of(out, "agent_1")[:5] == [OK] * 5
    assert out.final_state.states["cup_0"] == {"is_clean": True, "is_filled": True}
    assert out.metrics.success


def test_pour(play, results_of, episode_with, tiny_episodes):
    ep = episode_with(tiny_episodes["tiny_fill_pour"], human=HUMAN_IN_KITCHEN)
    out = play(
        human=["Navigate[counter_0]", "Pour[cup_0]", "Pick[cup_0]", "Pour[cup_0]"], episode=ep
    )
    assert results_of(out, "agent_1")[1:4] == [
        FAIL + "Unable to pour: Agent is not holding an object",
        OK,
        FAIL + "Unable to pour: The held object is not filled",
    ]


def test_pour_fills_the_target_and_keeps_the_source(play, results_of, episode_with, tiny_episodes):
    base = tiny_episodes["tiny_fill_pour"].model_dump()
    base["objects"].append(
        {"id": "mug_9", "type": "mug", "on": "sink_1", "states": {"is_filled": False}}
    )
    base["evaluation"]["propositions"] = [
        {"function": "is_filled", "args": {"object_handles": ["mug_9"]}}
    ]
    ep = episode_with(type(tiny_episodes["tiny_fill_pour"]).model_validate(base), human=(3.0, 1.5))
    out = play(
        human=[
            "Navigate[counter_0]",
            "Pick[cup_0]",
            "Navigate[sink_1]",
            "Fill[cup_0]",
            "Pour[mug_9]",
        ],
        episode=ep,
    )
    assert results_of(out, "agent_1")[:5] == [OK] * 5
    assert out.final_state.states["mug_9"]["is_filled"] is True
    assert out.final_state.states["cup_0"]["is_filled"] is True
    assert out.metrics.success


def test_power_on_and_off(play, results_of):
    out = play(human=["PowerOn[lamp_3]", "Navigate[bed_7]", "PowerOn[lamp_3]", "PowerOff[lamp_3]"])
    # The human sees the lamp only once it stands at the bed.
    assert results_of(out, "agent_1")[:4] == [
        NOT_IN_GRAPH.reason(name="lamp_3").text,
        OK,
        OK,
        OK,
    ]
    assert out.final_state.states["lamp_3"]["is_powered_on"] is False
    out = play(human=["Navigate[bed_7]", "PowerOn[lamp_3]"], episode="tiny_temporal")
    assert out.final_state.states["lamp_3"]["is_powered_on"] is True


def test_robot_lacks_the_state_skills(play, results_of):
    out = play(["Clean[cup_0]", "Fill[cup_0]", "Pour[cup_0]", "PowerOn[cup_0]", "PowerOff[cup_0]"])
    assert results_of(out, "agent_0")[:5] == [
        f'Tool "{name}" not found' for name in ("Clean", "Fill", "Pour", "PowerOn", "PowerOff")
    ]


# --- names, tools, syntax ---------------------------------------------------------------


def test_name_not_in_own_graph(play, results_of):
    out = play(["Navigate[lamp_3]", "Pick[apple_4]", "Navigate[garage_9]"])
    # Call failures: no prefix, no step (the original answers them before any env step).
    assert results_of(out, "agent_0")[:3] == [
        f"Node with name {n} not present in the graph. "
        + "Use the appropriate tool to get a valid name."
        for n in ("lamp_3", "apple_4", "garage_9")
    ]
    assert [a.end_step for a in out.actions[:3]] == [0, 0, 0]


def test_unknown_tool(play, results_of):
    out = play(["Fly[kitchen_1]"])
    assert results_of(out, "agent_0")[0] == 'Tool "Fly" not found'
    assert out.actions[0].end_step == 0


def test_no_message_tool_in_no_message(play, results_of):
    out = play(["SendMessageTool[hello]"], condition="no_message")
    assert results_of(out, "agent_0")[0] == 'Tool "SendMessageTool" not found'
    assert out.messages == []


def test_syntax_error_is_the_observation(play, results_of):
    out = play(["Navigate counter_0"])
    assert results_of(out, "agent_0")[0] == SYNTAX_ERROR
    assert out.actions[0].end_step == 0


def test_wrong_argument_count(play, results_of):
    out = play(["Navigate[]", "Pick[cup_0, plate_1]", "Wait[now]"])
    assert results_of(out, "agent_0")[:3] == [
        "Wrong use of API for Navigate. Please use Navigate[<room, furniture or object>]",
        "Wrong use of API for Pick. Please use Pick[<object>]",
        OK,  # Wait ignores its arguments, as the original turns every Wait call into Wait[]
    ]
    assert out.actions[2].end_step - out.actions[2].start_step == 602


def test_explore_a_furniture(play, results_of):
    # A known name that is not a room has no furniture: an empty tour that succeeds.
    out = play(["Explore[counter_0]"])
    assert results_of(out, "agent_0")[0] == OK
    assert out.actions[0].end_step == 2


def test_navigate_to_an_object_the_other_agent_takes(play, results_of):
    # The human reaches the sofa first (37 steps) and picks the vase; the robot arrives later.
    out = play(["Navigate[vase_5]"], ["Navigate[sofa_6]", "Pick[vase_5]"])
    assert results_of(out, "agent_0")[0] == FAIL + "Failed! This object is held by another agent."


def test_same_step_pick_goes_to_agent_0(play, results_of, episode_with, tiny_episodes):
    ep = episode_with(tiny_episodes["tiny_move"], human=(1.5, 2.0))
    out = play(["Pick[cup_0]"], ["Pick[cup_0]"], episode=ep)
    assert results_of(out, "agent_0")[0] == OK
    assert results_of(out, "agent_1")[0] == FAIL + HELD_BY_OTHER
    assert out.final_state.holder["cup_0"] == "agent_0"


def test_rearrange_moves_in_one_action(play, results_of):
    out = play(["Rearrange[cup_0, on, table_5, None, None]"])
    assert results_of(out, "agent_0")[0] == OK
    assert out.metrics.success


def test_rearrange_fails_at_the_first_failing_part(play, results_of):
    out = play(["Rearrange[cup_0, within, table_5, None, None]"])
    assert results_of(out, "agent_0")[0] == FAIL + "No valid placements found for entity table_5."
    assert out.final_state.holder["cup_0"] == "agent_0"
    out = play(["Rearrange[plate_1, on, table_5, None, None]", "Rearrange[cup_0, on, table_5]"])
    assert results_of(out, "agent_0")[:2] == [
        NOT_IN_GRAPH.reason(name="plate_1").text,
        REARRANGE_API.text,
    ]
