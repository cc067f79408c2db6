"""Durations and limits: walks, in-place skills, Explore, the 600/2,400/1,000 caps, step limit."""

from __future__ import annotations

import math

import pytest

from cpartnr.rules import FAILURE_PREFIX, SKILLS, SUCCESS, walk_steps
from cpartnr.scene.models import Scene
from cpartnr.sim.runtime import SceneGeometry
from cpartnr.tasks.models import Episode

FAIL = FAILURE_PREFIX


def _one_room(furniture: list[tuple[str, float, float]]) -> Scene:
    return Scene.model_validate(
        {
            "scene_id": "hall",
            "rooms": [{"id": "hall_0", "type": "hall", "x": 0, "y": 0, "width": 10, "depth": 4}],
            "furniture": [
                {"id": f, "type": "table", "room": "hall_0", "x": x, "y": y}
                for f, x, y in furniture
            ],
        }
    )


def _episode(scene: Scene, robot: tuple[float, float]) -> Episode:
    first = scene.furniture[0].id
    return Episode.model_validate(
        {
            "episode_id": "e",
            "scene_id": scene.scene_id,
            "instruction": "x",
            "objects": [{"id": "cup_0", "type": "cup", "on": first}],
            "agents": {"agent_0": {"x": robot[0], "y": robot[1]}, "agent_1": {"x": 9.5, "y": 3.5}},
            "evaluation": {
                "propositions": [{"function": "is_on_floor", "args": {"object_handles": ["cup_0"]}}]
            },
        }
    )


def _span(out, index: int = 0, agent: str = "agent_0") -> int:
    action = [a for a in out.actions if a.agent == agent][index]
    return action.end_step - action.start_step


def test_walk_steps_formula():
    assert walk_steps(6.5) == 88
    assert walk_steps(0.0) == 10
    assert walk_steps(1 / 12) == 11
    assert walk_steps(1.0 + 1e-6) == 23


def test_a_6_5_metre_walk_takes_88_steps(play):
    scene = _one_room([("a", 1.0, 2.0), ("b", 7.5, 2.0)])
    out = play(["Navigate[b]"], episode=_episode(scene, (1.0, 2.0)), scene=scene)
    assert out.actions[0].result == SUCCESS
    assert _span(out) == 88


@pytest.mark.parametrize(
    ("target", "metres"),
    [
        ("table_5", 10.0),  # (2, 2.5) -> doors (6, 2.5), (9, 2.5) -> (12, 2.5): a straight 10 m
        ("counter_0", math.hypot(1.0, 1.5)),
        ("kitchen_1", 1.0),  # the room's centre (3, 2.5)
        ("cup_0", math.hypot(1.0, 1.5)),  # the cup's furniture
        ("bed_7", math.hypot(1.0, 2.5) + 3.0),  # via the door (3, 5)
    ],
)
def test_navigate_durations_through_doors(play, target, metres):
    out = play([f"Navigate[{target}]"])
    assert out.actions[0].result == SUCCESS
    assert _span(out) == math.ceil(10 + 12 * metres - 1e-9)


def test_in_place_durations(play, episode_with, tiny_episodes):
    ep = episode_with(tiny_episodes["tiny_move"], robot=(1.0, 1.5), human=(3.0, 1.0))
    robot = [
        "Pick[cup_0]",
        "SendMessageTool[hi]",
        "Navigate[cabinet_2]",
        "Open[cabinet_2]",
        "Close[cabinet_2]",
        "Place[cup_0, on, cabinet_2, None, None]",
        "Wait[]",
        "Pick[lamp_3]",
        "Done[]",
    ]
    human = ["Navigate[cup_0]", "Wait[]", "Navigate[bed_7]", "PowerOn[lamp_3]", "PowerOff[lamp_3]"]
    out = play(robot, human, episode=ep)
    spans = [_span(out, i) for i in range(len(robot))]
    assert spans[0:2] == [2, 0]  # a send takes no step (SEND_MESSAGE.steps)
    # Wait: 601 acts past the 600 threshold, then the report (the original's wait skill).
    assert spans[3:9] == [3, 3, 2, 602, 1, 0]
    human_spans = [_span(out, i, "agent_1") for i in range(len(human))]
    assert human_spans[1] == 602
    assert human_spans[3:5] == [3, 2]


def test_clean_and_fill_take_two(play, episode_with, tiny_episodes):
    ep = episode_with(tiny_episodes["tiny_clean"], human=(3.0, 1.0))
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
    assert [_span(out, i, "agent_1") for i in (3, 4)] == [2, 2]


def test_explore_visits_every_furniture_in_order(play, tiny_geometry: SceneGeometry, tiny_scene):
    out = play(
        ["Explore[kitchen_1]", "Navigate[cabinet_2]", "Open[cabinet_2]"], robot_sees_human=False
    )
    start, room = (2.0, 2.5), "kitchen_1"
    expected = 0
    here = start
    order = out.world_graphs["agent_0"].furniture_of_room[room]
    for furniture in order:
        point = tiny_geometry.furniture_point[furniture]
        expected += walk_steps(tiny_geometry.path_length(here, point, room, room))
        here = point
    # The agent's graph order, floor first; it ends at the last furniture.
    assert order == ("floor_kitchen_1", *tiny_scene.furniture_of_room[room][:-1])
    assert out.actions[0].result == SUCCESS
    assert _span(out) == expected
    # It saw the cup on the counter; the closed cabinet and fridge hid their contents.
    assert set(out.world_graphs["agent_0"].objects) == {"cup_0", "plate_1"}
    first_look = out.actions[1]
    assert first_look.start_step == expected


def test_explore_looks_at_each_furniture(play, episode_with, tiny_episodes):
    # With a 1 m view radius only the stops at the furniture reveal what stands there.
    out = play(["Explore[kitchen_1]"], view_radius=1.0, robot_sees_human=False)
    assert set(out.world_graphs["agent_0"].objects) == {"cup_0"}
    out = play(["Navigate[kitchen_1]"], view_radius=1.0, robot_sees_human=False)
    assert set(out.world_graphs["agent_0"].objects) == set()


def test_navigate_longer_than_600_steps_times_out(play, corridor):
    scene, episode = corridor(6)  # table_5 at x = 51: a 50 m walk, 611 steps
    geo = SceneGeometry(scene)
    path = geo.path((1.0, 1.0), geo.furniture_point["table_5"])
    assert walk_steps(path.length) > 600
    out = play(["Navigate[table_5]", "Navigate[table_5]"], episode=episode, scene=scene)
    first, second = [a for a in out.actions if a.agent == "agent_0"][:2]
    assert first.result == FAIL + SKILLS["Navigate"].reason("timeout").text
    # It fails with the act that exceeds the limit: the 601st (the original's `> 600`).
    assert (first.start_step, first.end_step) == (0, 601)
    # It stopped on the way after 591 steps of walking (10 of turning), and goes on from there.
    rest = path.length - 591 / 12
    assert second.result == SUCCESS
    assert second.end_step - second.start_step == walk_steps(rest)


def test_navigate_just_under_the_limit(play, corridor):
    scene, episode = corridor(5)  # table_4 at x = 41: about 40 m
    geo = SceneGeometry(scene)
    steps = walk_steps(geo.path_length((1.0, 1.0), geo.furniture_point["table_4"]))
    assert steps < 600
    out = play(["Navigate[table_4]"], episode=episode, scene=scene)
    assert out.actions[0].result == SUCCESS and _span(out) == steps


def test_explore_is_cut_at_2400(play, corridor):
    scene, episode = corridor(25)  # hall_24's table at x = 241: the first leg alone is 2,890 steps
    out = play(["Explore[hall_24]"], episode=episode, scene=scene)
    assert out.actions[0].result == FAIL + "Skill took too long to finish."
    assert _span(out) == 2401


def test_rearrange_is_cut_at_1000(play, corridor):
    scene, episode = corridor(6, robot=(45.0, 2.0))
    # 44 m to the cup (538 steps) + Pick (2) + 40 m back to table_4 (490 steps) > 1,000.
    out = play(
        ["Rearrange[cup_0, on, table_4, None, None]"],
        episode=episode,
        scene=scene,
        robot_sees_human=True,
        full_observability=True,
    )
    assert out.actions[0].result == FAIL + "Skill took too long to finish."
    assert _span(out) == 1001
    assert out.final_state.holder["cup_0"] == "agent_0"


def test_rearrange_duration_is_the_sum_of_its_parts(play):
    out = play(["Rearrange[cup_0, on, table_5, None, None]"])
    to_cup = walk_steps(math.hypot(1.0, 1.5))
    to_table = walk_steps(math.hypot(5.0, 1.5) + 6.0)  # (1, 1) -> door (6, 2.5) -> (12, 2.5)
    assert _span(out) == to_cup + 2 + to_table + 2


def test_step_limit_truncates(play):
    out = play(["Wait[]"] * 5, ["Wait[]"] * 5, step_limit=1000)
    assert out.metrics.truncated
    assert out.metrics.sim_steps == 1000
    assert not out.metrics.success
    assert [a.end_step for a in out.actions if a.agent == "agent_0"] == [602]


def test_episode_ends_when_both_are_done(play):
    out = play(["Wait[]", "Done[]"], ["Done[]"])
    assert out.metrics.sim_steps == 602
    assert not out.metrics.truncated


def test_planning_cycle_limit_makes_the_agent_done(play):
    out = play(["Pick[counter_0]"] * 60, max_planning_cycles=50)
    # As the original counts: 51 calls, the 51st output discarded, 51 reported.
    assert out.metrics.planning_cycles["agent_0"] == 51
    assert len([a for a in out.actions if a.agent == "agent_0"]) == 50
    assert out.metrics.sim_steps == 50
    assert not out.metrics.truncated
    events = [e for e in out.events if e.kind == "agent_done" and e.agent == "agent_0"]
    assert [e.reason for e in events] == ["max_cycles"]


def test_skill_failures_take_a_step_and_call_failures_none(play):
    out = play(["Pick[counter_0]", "Navigate counter", "Fly[x]", "Navigate[kitchen_1]", "Done[]"])
    spans = [_span(out, i) for i in range(5)]
    assert spans[:3] == [1, 0, 0]
    assert spans[3] >= 10
    assert spans[4] == 0
