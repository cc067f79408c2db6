"""The message channel inside an episode: delivery at the send instant, inboxes, wake-ups."""

from __future__ import annotations

import math
from typing import Any

import pytest

from cpartnr.protocol.agent import HUMAN, ROBOT
from cpartnr.rules import FAILURE_PREFIX, MESSAGE_STEPS, SUCCESS, TURN_STEPS, walk_steps
from cpartnr.rules.skills import WAIT
from cpartnr.sim.channel import WAKE_UP_TEXT
from cpartnr.sim.config import CONDITIONS
from cpartnr.sim.runtime import SceneGeometry
from cpartnr.sim.tools import tool_names


def _human_obs(out) -> list[str]:
    return [a.observation for a in out.actions if a.agent == HUMAN]


def test_a_message_reaches_a_walking_partner_exactly_when_the_rule_holds(
    play, tiny_scene, tiny_geometry: SceneGeometry
):
    # The human walks from the living room to the counter in the kitchen while the robot,
    # standing still in the kitchen, sends one message per step (a send takes no step, a
    # failed Pick one). The true rooms: the rule is pinned apart from the room estimate.
    path = tiny_geometry.path((12.0, 3.0), tiny_geometry.furniture_point["counter_0"])
    steps = walk_steps(path.length)
    robot_lines = [
        line for i in range(steps + 3) for line in (f"SendMessageTool[m{i}]", "Pick[counter_0]")
    ]
    out = play(
        robot_lines,
        ["Navigate[counter_0]"],
        condition="binary",
        channel_true_rooms=True,
        max_planning_cycles=1000,
    )
    robot = (2.0, 2.5)
    for message in out.messages:
        walked = min(max((message.step - TURN_STEPS) / 12, 0.0), path.length)
        point, room = path.point_at(walked), path.room_at(walked)
        if message.step >= steps:
            point, room = path.points[-1], path.rooms[-1]
        near = round(math.hypot(point[0] - robot[0], point[1] - robot[1]), 2) <= 7.0
        expected = room == "kitchen_1" or near
        assert (message.delivered_to == [HUMAN]) == expected, message
        ok = "Successfully sent message: Agent 1"
        assert message.feedback == (ok if expected else "Message send failed")
    delivered = [m for m in out.messages if m.delivered_to]
    failed = [m for m in out.messages if not m.delivered_to]
    assert delivered and failed  # the walk crosses the 7 m line
    assert out.metrics.messages.attempted == len(out.messages) == out.metrics.dialogue_length
    assert out.metrics.messages.delivered == len(delivered)
    assert out.metrics.messages.failed_by_reason == {"out_of_range": len(failed)}


@pytest.mark.parametrize(("metric", "delivered"), [("euclidean", True), ("geodesic", False)])
def test_geodesic_range(play, episode_with, tiny_episodes, metric, delivered):
    # Kitchen (5.5, 1) and bedroom (5.5, 6.5): 5.5 m apart, 7.64 m of walking via the door (3, 5).
    ep = episode_with(tiny_episodes["tiny_move"], robot=(5.5, 1.0), human=(5.5, 6.5))
    out = play(
        ["SendMessageTool[hi]"], ["Wait[]"], episode=ep, range_metric=metric, condition="causal"
    )
    assert bool(out.messages[0].delivered_to) is delivered


def test_same_room_delivers_at_any_distance(play, episode_with, tiny_episodes):
    ep = episode_with(tiny_episodes["tiny_move"], robot=(9.2, 0.2), human=(14.8, 4.8))
    # true rooms: the robot's graph puts the robot at (9.2, 0.2) in the kitchen
    only = {"same_room_only": True, "condition": "causal", "channel_true_rooms": True}
    out = play(["SendMessageTool[hi]"], ["Wait[]"], episode=ep, **only)
    assert out.messages[0].delivered_to == [HUMAN]
    out = play(["SendMessageTool[hi]"], ["Wait[]"], **only)
    assert out.messages[0].feedback == (
        "Message send failed (not in the same room or within 0.0 meters)"
    )
    out = play(["SendMessageTool[hi]"], ["Wait[]"], **only, feedback_preset="paper")
    assert out.messages[0].feedback == (
        "Message failed (partner not in the same room or beyond 0.0m range)."
    )


def test_range_zero_is_any_distance(play):
    # send_message_tool.py:55-56: the original's configuration (range 0.0) is unlimited
    out = play(["SendMessageTool[hi]"], ["Wait[]"], range=0.0, condition="binary")
    assert out.messages[0].delivered_to == [HUMAN]
    out = play(["SendMessageTool[hi]"], ["Wait[]"], condition="binary")
    assert out.messages[0].delivered_to == []  # the default 7 m: 10 m apart


def test_the_channel_compares_the_robots_room_estimate(play, episode_with, tiny_episodes):
    # The robot in the kitchen at (5, 2.5), the human in the hallway at (7.5, 2.5), 2.5 m
    # apart, range 1 m. The robot's graph puts the human in the kitchen: of the five
    # furniture nearest it, three are the kitchen's (fridge, cabinet, sink), one the
    # hallway's shelf, one the living room's table (dynamic_world_graph.py:423-455).
    ep = episode_with(tiny_episodes["tiny_move"], robot=(5.0, 2.5), human=(7.5, 2.5))
    args = {"episode": ep, "range": 1.0, "condition": "traceable"}
    out = play(["SendMessageTool[hi]"], ["Wait[]"], **args)
    assert out.messages[0].delivered_to == [HUMAN]
    true = play(["SendMessageTool[hi]"], ["Wait[]"], **args, channel_true_rooms=True)
    assert true.messages[0].delivered_to == []
    assert true.messages[0].feedback == (
        "Message send failed (not in the same room or within 1.0 meters)"
        " [Agent 1 in hallway_1 Distance: 2.5m]"
    )


def test_traceable_prints_the_estimated_room(play, episode_with, tiny_episodes):
    # The human in the hallway at (7.5, 2.5), the robot in the bedroom: out of range, and
    # traceable names the room the robot's graph gives the human (the kitchen).
    ep = episode_with(tiny_episodes["tiny_move"], robot=(1.0, 9.5), human=(7.5, 2.5))
    out = play(["SendMessageTool[hi]"], ["Wait[]"], episode=ep, condition="traceable")
    assert out.messages[0].feedback == (
        "Message send failed (not in the same room or within 7.0 meters)"
        " [Agent 1 in kitchen_1 Distance: 9.55m]"
    )
    robot_action = next(a for a in out.actions if a.agent == ROBOT)
    assert robot_action.result == out.messages[0].feedback


def test_inbox_order_and_no_early_reading(play, episode_with, tiny_episodes):
    ep = episode_with(tiny_episodes["tiny_move"], human=(3.0, 3.0))
    out = play(
        ["SendMessageTool[one]", "SendMessageTool[two]", "SendMessageTool[three]"],
        ["Wait[]", "Wait[]"],
        episode=ep,
    )
    waits = [a for a in out.actions if a.agent == HUMAN]
    # Nothing interrupts the running Wait; the messages come with its end, in order.
    assert waits[0].end_step == 602
    assert waits[0].observation == "\n".join(
        [
            "Successful execution!",
            "Message from Agent 0: one",
            "Message from Agent 0: two",
            "Message from Agent 0: three",
        ]
    )
    assert waits[1].observation == "Successful execution!"


def test_messages_come_after_the_result_line(play, episode_with, tiny_episodes):
    ep = episode_with(tiny_episodes["tiny_move"], human=(3.0, 3.0))
    out = play(
        ["SendMessageTool[take the cup]"], ["Navigate[counter_0]", "Pick[cup_0]"], episode=ep
    )
    first = next(a for a in out.actions if a.agent == HUMAN)
    assert first.observation == "Successful execution!\nMessage from Agent 0: take the cup"
    paper = play(
        ["SendMessageTool[take the cup]"],
        ["Navigate[counter_0]", "Pick[cup_0]"],
        episode=ep,
        feedback_preset="paper",
    )
    first = next(a for a in paper.actions if a.agent == HUMAN)
    assert first.observation == 'Successful execution!\nMessage from Agent_0: "take the cup"'


def test_wake_up_on(play):
    # The human is Done from step 0; the robot walks into the living room and calls it.
    out = play(
        ["Navigate[table_5]", "SendMessageTool[come help]", "Done[]"],
        ["Done[]", "Navigate[sofa_6]"],
        condition="traceable",
    )
    done, walk = [a for a in out.actions if a.agent == HUMAN][:2]
    assert done.action == "Done[]" and done.end_step == 130
    assert done.observation == f"{WAKE_UP_TEXT}\nMessage from Agent 0: come help"
    assert walk.start_step == 130
    assert out.metrics.wake_ups == 1
    assert out.messages[0].feedback == "Successfully sent message: Agent 1"
    assert out.metrics.planning_cycles == {ROBOT: 3, HUMAN: 3}


def test_wake_up_off(play):
    out = play(
        ["Navigate[table_5]", "SendMessageTool[come help]", "Done[]"],
        ["Done[]", "Navigate[sofa_6]"],
        condition="traceable",
        wake_up=False,
    )
    assert [a.action for a in out.actions if a.agent == HUMAN] == ["Done[]"]
    assert out.messages[0].delivered_to == []
    assert out.messages[0].feedback == (
        "Message send failed (not in the same room or within 7.0 meters) [Agent 1: Done]"
    )
    assert out.metrics.messages.failed_by_reason == {"partner_done": 1}
    assert out.metrics.wake_ups == 0


def test_an_agent_without_a_script_can_be_woken(play, episode_with, tiny_episodes):
    ep = episode_with(tiny_episodes["tiny_move"], human=(3.0, 3.0))
    out = play(["SendMessageTool[hello]"], None, episode=ep)
    assert out.metrics.wake_ups == 1
    assert out.metrics.planning_cycles == {ROBOT: 2, HUMAN: 1}


def _capped_human(play: Any, episode: Any, **options: Any) -> Any:
    return play(
        ["Wait[]", "SendMessageTool[hello]"],
        ["Pick[counter_0]"] * 5,
        episode=episode,
        max_planning_cycles=3,
        condition="causal",
        feedback_preset="paper",
        **options,
    )


def test_a_capped_agent_is_woken_and_capped_again(play, episode_with, tiny_episodes):
    ep = episode_with(tiny_episodes["tiny_move"], human=(3.0, 3.0))
    out = _capped_human(play, ep)
    # Calls 1-3 act, the 4th is discarded (Done); the message wakes it, the 5th is discarded.
    assert out.messages[0].feedback == "Message delivered."
    assert out.metrics.wake_ups == 1
    assert out.metrics.planning_cycles[HUMAN] == 5
    assert [a.action for a in out.actions if a.agent == HUMAN] == ["Pick[counter_0]"] * 3
    events = [e for e in out.events if e.kind == "agent_done" and e.agent == HUMAN]
    assert [e.reason for e in events] == ["max_cycles", "max_cycles"]


def test_quirk_uncapped_after_wake(play, episode_with, tiny_episodes):
    ep = episode_with(tiny_episodes["tiny_move"], human=(3.0, 3.0))
    out = _capped_human(play, ep, quirks="uncapped_after_wake")
    # The original's strict ==: once woken it is never capped again and plays on.
    assert out.metrics.wake_ups == 1
    assert [a.action for a in out.actions if a.agent == HUMAN] == ["Pick[counter_0]"] * 4 + [
        "Done[]"
    ]
    assert out.metrics.planning_cycles[HUMAN] == 6


def test_no_message_condition_has_no_tool(play):
    assert "SendMessageTool" not in tool_names(ROBOT, "no_message")
    assert "SendMessageTool" in tool_names(HUMAN, "opaque")
    out = play(["SendMessageTool[hi]"], ["SendMessageTool[hi]"], condition="no_message")
    assert [a.result for a in out.actions][:2] == ['Tool "SendMessageTool" not found'] * 2
    assert out.metrics.messages.attempted == 0 and out.messages == []


def test_empty_message(play):
    # send_message_tool.py:175-181: no prefix, the example with causal and traceable
    out = play(["SendMessageTool[   ]"], condition="traceable")
    assert out.actions[0].result == (
        "Message send failed: empty message field (ex. SendMessageTool[Message_content])"
    )
    assert out.metrics.messages.failed_by_reason == {"empty": 1}
    assert out.actions[0].end_step == 0
    assert play(["SendMessageTool[]"], condition="binary").actions[0].result == (
        "Message send failed: empty message field"
    )
    paper = play(["SendMessageTool[]"], condition="binary", feedback_preset="paper")
    assert paper.actions[0].result == FAILURE_PREFIX + "Message send failed: empty message field"


def test_a_send_takes_no_step(play, episode_with, tiny_episodes):
    assert MESSAGE_STEPS == 0
    ep = episode_with(tiny_episodes["tiny_move"], human=(3.0, 3.0))
    out = play(["SendMessageTool[a]", "SendMessageTool[b]", "Wait[]"], ["Wait[]"], episode=ep)
    robot = [a for a in out.actions if a.agent == ROBOT]
    assert [(a.start_step, a.end_step) for a in robot][:3] == [(0, 0), (0, 0), (0, WAIT.steps)]


def test_two_agents_that_only_send_end_at_their_planning_cycles(play):
    # Sends cost no step: both agents talk at step 0 until their planning cycles run out.
    out = play(["SendMessageTool[hi]"] * 100, ["SendMessageTool[ho]"] * 100, range=0.0)
    assert out.metrics.sim_steps == 0 and not out.metrics.truncated
    assert out.metrics.planning_cycles == {ROBOT: 51, HUMAN: 51}  # the 51st call is capped
    assert out.metrics.messages.attempted == 100


def test_first_message_drop_quirk(play, episode_with, tiny_episodes):
    # The original's first loop iteration has an empty action history: a send there finds
    # no recipient (send_message_tool.py:184-188, evaluation_runner.py:677-680).
    ep = episode_with(tiny_episodes["tiny_move"], human=(3.0, 3.0))
    lines = ["SendMessageTool[first]", "SendMessageTool[second]"]
    out = play(lines, ["Wait[]"], episode=ep, condition="traceable", quirks="first_message_drop")
    first, second = out.messages
    assert (first.delivered_to, first.reason) == ([], "dropped")
    assert first.feedback == "Message send failed (not in the same room or within 7.0 meters) "
    assert (second.delivered_to, second.reason) == ([HUMAN], "delivered")
    assert _human_obs(out)[0] == "Successful execution!\nMessage from Agent 0: second"
    assert out.metrics.messages.failed_by_reason == {"dropped": 1}
    # the human's first action is its first decision too, even after the robot's sends
    out = play(["Wait[]"], ["SendMessageTool[x]"], episode=ep, quirks="first_message_drop")
    assert out.messages[0].reason == "dropped"
    assert out.messages[0].feedback == (
        "Message sent done, but it's unclear if the other agent received it."
    )
    # off by default: the first message is delivered
    out = play(lines, ["Wait[]"], episode=ep, condition="traceable")
    assert [m.delivered_to for m in out.messages] == [[HUMAN], [HUMAN]]


@pytest.mark.parametrize("condition", [c for c in CONDITIONS if c != "no_message"])
def test_opaque_feedback_hides_delivery(play, episode_with, tiny_episodes, condition):
    near = episode_with(tiny_episodes["tiny_move"], human=(3.0, 3.0))
    far = play(["SendMessageTool[x]"], ["Wait[]"], condition=condition).messages[0]
    close = play(["SendMessageTool[x]"], ["Wait[]"], episode=near, condition=condition).messages[0]
    assert close.delivered_to == [HUMAN] and far.delivered_to == []
    assert (close.feedback == far.feedback) is (condition == "opaque")


def test_interrupt_on_message_ends_wait(play, episode_with, tiny_episodes):
    ep = episode_with(tiny_episodes["tiny_move"], human=(3.0, 3.0))
    out = play(["Wait[]", "Wait[]", "SendMessageTool[now]"], ["Wait[]", "Wait[]"], episode=ep)
    assert [a.end_step for a in out.actions if a.agent == HUMAN][:2] == [602, 1204]
    out = play(
        ["Navigate[counter_0]", "SendMessageTool[now]"],
        ["Wait[]", "Explore[bedroom_1]"],
        episode=ep,
        interrupt_on_message=True,
    )
    wait = next(a for a in out.actions if a.agent == HUMAN)
    assert wait.end_step == 32 and wait.result == SUCCESS
    assert wait.observation.endswith("Message from Agent 0: now")


def test_interrupt_on_message_ends_explore(play, episode_with, tiny_episodes):
    # The human explores the bedroom (117 steps, floor first); the robot calls at step 40.
    ep = episode_with(tiny_episodes["tiny_move"], human=(3.0, 3.0))
    robot = ["Pick[counter_0]"] * 40 + ["SendMessageTool[stop]"]
    out = play(robot, ["Explore[bedroom_1]", "Done[]"], episode=ep, range=math.inf)
    assert next(a for a in out.actions if a.agent == HUMAN).end_step == 117
    out = play(
        robot,
        ["Explore[bedroom_1]", "Done[]"],
        episode=ep,
        interrupt_on_message=True,
        range=math.inf,
    )
    explore = next(a for a in out.actions if a.agent == HUMAN)
    assert explore.end_step == 40 and explore.result == SUCCESS
    assert explore.observation.endswith("Message from Agent 0: stop")


def test_a_message_cuts_an_action_no_earlier_than_its_first_step(play):
    # Both decide at step 0; the robot's Wait starts first, the human's message reaches it
    # in that same instant: the cut waits for the Wait's first step.
    out = play(["Wait[]"], ["SendMessageTool[now]"], interrupt_on_message=True, range=math.inf)
    wait = next(a for a in out.actions if a.agent == ROBOT)
    assert (wait.start_step, wait.end_step, wait.result) == (0, 1, SUCCESS)
    assert wait.observation.endswith("Message from Agent 1: now")


def test_a_message_that_comes_before_the_action_starts_does_not_cut_it(play):
    # The robot's message is delivered at step 0 before the human's Wait has started.
    out = play(["SendMessageTool[now]"], ["Wait[]"], interrupt_on_message=True, range=math.inf)
    wait = next(a for a in out.actions if a.agent == HUMAN)
    assert wait.end_step == WAIT.steps
    assert wait.observation.endswith("Message from Agent 0: now")


def test_a_message_cuts_a_wait_late_through_latency(play):
    out = play(
        ["SendMessageTool[later]"],
        ["Pick[counter_0]", "Wait[]"],
        interrupt_on_message=True,
        range=math.inf,
        latency=5,
    )
    wait = [a for a in out.actions if a.agent == HUMAN][1]
    assert (wait.start_step, wait.end_step) == (1, 5)


def test_latency_delays_delivery(play, episode_with, tiny_episodes):
    ep = episode_with(tiny_episodes["tiny_move"], human=(3.0, 3.0))
    out = play(
        ["SendMessageTool[late]"],
        ["Pick[counter_0]", "Pick[counter_0]", "Pick[counter_0]", "Pick[counter_0]"],
        episode=ep,
        latency=2,
    )
    obs = _human_obs(out)
    assert "Message from Agent 0: late" not in obs[0]
    assert obs[1].endswith("Message from Agent 0: late")  # delivered at 2, read at 2's end
    assert [e.step for e in out.events if e.kind == "message_delivered"] == [2]


def test_loss_probability_one_loses_everything(play, episode_with, tiny_episodes):
    ep = episode_with(tiny_episodes["tiny_move"], human=(3.0, 3.0))
    out = play(
        ["SendMessageTool[a]", "SendMessageTool[b]"],
        ["Wait[]"],
        episode=ep,
        loss_probability=1.0,
        condition="causal",
    )
    assert out.metrics.messages.failed_by_reason == {"lost": 2}
    assert _human_obs(out)[0] == "Successful execution!"


def test_max_chars_cuts_the_text(play, episode_with, tiny_episodes):
    ep = episode_with(tiny_episodes["tiny_move"], human=(3.0, 3.0))
    out = play(["SendMessageTool[abcdefgh]"], ["Wait[]"], episode=ep, max_chars=3)
    assert out.messages[0].text == "abc"
    assert _human_obs(out)[0].endswith("Message from Agent 0: abc")
