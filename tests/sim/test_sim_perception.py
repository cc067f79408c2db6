"""Partial observability: what each agent's world graph holds, and when it changes."""

from __future__ import annotations

from cpartnr.rules import FAILURE_PREFIX, SKILLS
from cpartnr.sim.runtime import Runtime


def _objects(out, agent: str) -> set[str]:
    return set(out.world_graphs[agent].objects)


def test_graphs_start_with_the_house_and_what_is_in_view(play):
    out = play(["Done[]"], ["Done[]"], robot_sees_human=False)
    robot, human = out.world_graphs["agent_0"], out.world_graphs["agent_1"]
    assert set(robot.furniture_of_room) == {"kitchen_1", "hallway_1", "living_room_1", "bedroom_1"}
    assert robot.knows("chest_of_drawers_8") and robot.knows("floor_bedroom_1")
    # The robot sees the cup (1.8 m); the plate and the apple are in closed furniture.
    assert set(robot.objects) == {"cup_0"}
    assert set(human.objects) == {"book_2", "vase_5"}
    cup = robot.objects["cup_0"]
    assert (cup.furniture, cup.relation, cup.held_by, cup.unknown) == (
        "counter_0",
        "on",
        None,
        False,
    )


def test_view_radius_limits_sight(play):
    out = play(["Done[]"], ["Done[]"], robot_sees_human=False, view_radius=1.5)
    assert _objects(out, "agent_0") == set()
    assert _objects(out, "agent_1") == {"book_2"}  # the sofa's vase is 2.24 m away


def test_objects_in_another_room_are_not_seen(play, episode_with, tiny_episodes):
    base = tiny_episodes["tiny_move"].model_dump()
    base["objects"][0]["on"] = "shelf_4"  # the cup now stands in the hallway at (7.5, 4.5)
    ep = episode_with(type(tiny_episodes["tiny_move"]).model_validate(base), robot=(5.9, 4.5))
    out = play(["Done[]"], ["Done[]"], episode=ep, robot_sees_human=False)
    assert "cup_0" not in _objects(out, "agent_0")  # 1.6 m away, behind the wall
    out = play(["Navigate[hallway_1]"], ["Done[]"], episode=ep, robot_sees_human=False)
    assert "cup_0" in _objects(out, "agent_0")


def test_opening_reveals_and_closing_keeps_the_belief(play):
    out = play(["Navigate[cabinet_2]", "Close[cabinet_2]"], robot_sees_human=False)
    assert "plate_1" not in _objects(out, "agent_0")
    out = play(
        ["Navigate[cabinet_2]", "Open[cabinet_2]", "Close[cabinet_2]", "Wait[]"],
        robot_sees_human=False,
    )
    plate = out.world_graphs["agent_0"].objects["plate_1"]
    assert (plate.furniture, plate.relation, plate.unknown) == ("cabinet_2", "within", False)


def test_a_stale_belief_stays_where_last_seen(play, episode_with, tiny_episodes):
    # The human starts in the kitchen, takes the cup and carries it to the living room.
    ep = episode_with(tiny_episodes["tiny_move"], human=(1.5, 2.0))
    out = play(
        ["Wait[]"],
        ["Pick[cup_0]", "Navigate[table_5]", "Place[cup_0, on, table_5, None, None]"],
        episode=ep,
        robot_sees_human=False,
    )
    cup = out.world_graphs["agent_0"].objects["cup_0"]
    # The counter is in view at the robot's next look and the cup is not there: the robot
    # still believes it where it last saw it (the original has no "location unknown").
    assert (cup.furniture, cup.held_by, cup.unknown) == ("counter_0", None, False)
    assert "cup_0: counter_0 in kitchen_1" in out.world_graphs["agent_0"].to_text()
    human_cup = out.world_graphs["agent_1"].objects["cup_0"]
    assert (human_cup.furniture, human_cup.unknown) == ("table_5", False)


def test_an_object_held_by_a_visible_agent(play, episode_with, tiny_episodes):
    ep = episode_with(tiny_episodes["tiny_move"], human=(1.5, 2.0))
    out = play(
        ["Wait[]", "Wait[]"],
        ["Pick[cup_0]", "Wait[]"],
        episode=ep,
        robot_sees_human=False,
        step_limit=700,
    )
    cup = out.world_graphs["agent_0"].objects["cup_0"]
    assert cup.held_by == "agent_1" and not cup.unknown
    assert "held by the other agent" in out.world_graphs["agent_0"].to_text()
    assert "cup_0: held by the agent" in out.world_graphs["agent_1"].to_text()


def test_states_come_only_from_own_actions(play, episode_with, tiny_episodes):
    ep = episode_with(tiny_episodes["tiny_clean"], human=(3.0, 1.0))
    human = [
        "Navigate[counter_0]",
        "Pick[cup_0]",
        "Navigate[sink_1]",
        "Clean[cup_0]",
        "Place[cup_0, on, sink_1, None, None]",
    ]
    out = play(["Wait[]"], human, episode=ep, robot_sees_human=False)
    # A first sighting brings the true states; later ones only the place.
    washed, dirty = {"is_clean": True, "is_filled": False}, {"is_clean": False, "is_filled": False}
    assert out.world_graphs["agent_1"].objects["cup_0"].states == washed
    robot_cup = out.world_graphs["agent_0"].objects["cup_0"]
    assert robot_cup.furniture == "sink_1"  # it saw the cup move ...
    assert robot_cup.states == dirty  # ... but not that it was washed
    out = play(["Wait[]"], human, episode=ep, robot_sees_human=True)
    assert out.world_graphs["agent_0"].objects["cup_0"].states == washed


def test_robot_sees_what_the_human_sees(play):
    out = play(["Done[]"], ["Navigate[bed_7]"], robot_sees_human=True)
    assert _objects(out, "agent_0") == {"cup_0", "book_2", "vase_5", "lamp_3"}
    assert _objects(out, "agent_1") == {"book_2", "vase_5", "lamp_3"}
    out = play(["Done[]"], ["Navigate[bed_7]"], robot_sees_human=False)
    assert _objects(out, "agent_0") == {"cup_0"}


def test_the_human_does_not_see_what_the_robot_sees(play):
    out = play(["Navigate[bed_7]"], ["Done[]"], robot_sees_human=True)
    assert "lamp_3" in _objects(out, "agent_0")
    assert "lamp_3" not in _objects(out, "agent_1")


def test_full_observability(play):
    out = play(["Pick[apple_4]"], ["Done[]"], full_observability=True)
    assert _objects(out, "agent_0") == {"cup_0", "plate_1", "book_2", "lamp_3", "apple_4", "vase_5"}
    assert out.actions[0].result == FAILURE_PREFIX + SKILLS["Pick"].reason("inside_closed").text


def test_looks_when_entering_a_room(play):
    looks: list[tuple[int, str, str]] = []

    def probe(kind: str, rt: Runtime, agent: str) -> None:
        if kind == "look" and agent == "agent_0":
            looks.append((rt.now, agent, rt.room(agent)))

    out = play(["Navigate[table_5]"], ["Done[]"], probe=probe)
    # Decision at 0, the hallway's door (4 m: step 58), the living room's door (7 m: 94), arrival.
    assert [step for step, _, _ in looks] == [0, 58, 94, 130]
    assert out.actions[0].end_step == 130


def test_entering_a_room_reveals_what_is_near_the_door(play, episode_with, tiny_episodes):
    base = tiny_episodes["tiny_move"].model_dump()
    base["objects"][0]["on"] = "shelf_4"  # (7.5, 4.5): 2.5 m from the hallway's west door
    ep = episode_with(type(tiny_episodes["tiny_move"]).model_validate(base))
    # The robot walks through the hallway to the bedroom and back to the kitchen: the
    # only time it is in the hallway is between its doors on the way to the living room.
    out = play(
        ["Navigate[table_5]"], ["Done[]"], episode=ep, robot_sees_human=False, view_radius=3.0
    )
    cup = out.world_graphs["agent_0"].objects["cup_0"]
    assert cup.furniture == "shelf_4" and cup.last_seen == 58


def test_observation_carries_the_world_graph(play):
    out = play(
        ["Navigate[cabinet_2]", "Open[cabinet_2]", "Done[]"], ["Done[]"], robot_sees_human=False
    )
    text = out.world_graphs["agent_0"].to_text()
    assert "plate_1: cabinet_2 in kitchen_1" in text
    assert "The following furnitures have a faucet: sink_1" in text
