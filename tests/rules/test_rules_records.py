"""The skill records: one per tool, every old text still produced, durations kept as one."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

from cpartnr.agents.script import ScriptAgent
from cpartnr.planning.compile import NavTable
from cpartnr.planning.steps import KINDS, NAVIGATE_LIMIT
from cpartnr.protocol.actions import Action
from cpartnr.protocol.agent import AGENT_IDS, HUMAN, ROBOT, Observation
from cpartnr.protocol.tools import FAILURE_KINDS, MessageFeedback
from cpartnr.rules import CALL_FAILURES, PLACE_API, REARRANGE_API, SKILLS, Skill, skills, walk_steps
from cpartnr.scene.models import Scene
from cpartnr.sim.config import CONDITIONS, SimConfig
from cpartnr.sim.engine import play_episode
from cpartnr.sim.events import ActionEnded, ActionStarted
from cpartnr.sim.skills import EXECUTORS
from cpartnr.sim.skills_state import IN_PLACE
from cpartnr.sim.tools import tool_names
from cpartnr.tasks.models import Episode

SAMPLE: dict[str, Any] = dict(
    name="x_1", obj="cup_0", other="plate_1", furniture="table_5", ref="book_2",
    state="is_clean", distance=2.5, tool="Pick", usage="Pick[<object>]", constraint="next_to",
)  # fmt: skip
TEXTS = (
    "Node with name x_1 not present in the graph. Use the appropriate tool to get a valid name.",
    'Tool "x_1" not found',
    PLACE_API.text,
    REARRANGE_API.text,
    "Wrong use of API for Pick. Please use Pick[<object>]",
    "Failed! This object is held by another agent.",
    "Failed to pick cup_0! The arm is currently grasping plate_1. "
    "Make the agent place the grasped object first.",
    "Failed to pick! This is not a movable object.",
    "The arm is already grasping cup_0. Make the agent place the cup_0 either on the floor or "
    "at its target location using the place action.",
    "Failed to pick! Object is in a closed furniture, you need to open the furniture first.",
    "Failed to pick! Not close enough to the object.",
    "Failed to place! The agent is not holding any object.",
    "Failed to place! The agent is not holding cup_0.",
    "Failed to place! Not close enough to table_5 or occluded.",
    "No valid placements found for entity table_5.",
    "Failed to place! Place receptacle is not furniture or floor.",
    "Failed to place! Furniture is closed, you need to open the furniture first.",
    "No valid placements found for entity table_5. It looks like the spatial constraint next_to "
    "is not feasible because the reference object book_2 either does not exist or has not yet "
    "been placed on the table_5. Try placing the grasped object cup_0 on table_5 without the "
    "spatial constraint next_to.",
    "Failed to Open! You can't Open a x_1.",
    "Failed to Close! You can't Close a x_1.",
    "Failed to Open! x_1 is not articulated - and cannot be Opened.",
    "Failed to Close! x_1 is not articulated - and cannot be Closed.",
    "Failed to Open! x_1 is occluded or too far from agent to Open.",
    "Failed to Close! x_1 is occluded or too far from agent to Close.",
    "The targeted object does not afford the state: is_clean",
    *(f"Agent too far from object to {v}: Distance 2.5" for v in
      ("clean", "fill", "pour", "power on", "power off")),
    "Object cup_0 requires faucet to clean, but agent is not near faucet.",
    "The object is not close enough to a water source",
    "Unable to pour: Agent is not holding an object",
    "Unable to pour: The held object is not filled",
    "Skill took too long to finish.",
)  # fmt: skip
"""Every failure text the simulator produces (filled with SAMPLE): the original's, and ours
where it has none (holding_other, closed_furniture, the generic wrong use)."""


def _records() -> Iterator[Skill]:
    return (v for v in vars(skills).values() if isinstance(v, Skill))


def test_each_tool_has_exactly_one_record() -> None:
    names = [skill.name for skill in _records()]
    assert len(names) == len(set(names)) == len(SKILLS)
    assert set(names) == set(SKILLS)
    offered = {n for a in AGENT_IDS for c in CONDITIONS for n in tool_names(a, c)}
    assert offered == set(SKILLS)
    assert {s.execution for s in SKILLS.values()} <= set(EXECUTORS)
    assert set(IN_PLACE) == {n for n, s in SKILLS.items() if s.execution == "in_place"}


def test_roles_and_conditions_come_from_the_records() -> None:
    assert "Clean" in tool_names(HUMAN, "causal") and "Clean" not in tool_names(ROBOT, "causal")
    assert "SendMessageTool" not in tool_names(HUMAN, "no_message")
    assert tool_names(ROBOT, "opaque")[-1] == "Done"


def test_every_old_text_is_still_produced_with_a_kind() -> None:
    produced = {f.reason(**SAMPLE).text for f in (*CALL_FAILURES, PLACE_API, REARRANGE_API)}
    for skill in SKILLS.values():
        for failure in skill.failures:
            reason = skill.reason(failure.name, **SAMPLE)
            assert reason.kind in FAILURE_KINDS
            assert reason.runtime  # a skill's own failures are prefixed and take a step
            produced.add(reason.text)
    assert set(TEXTS) <= produced
    assert len(produced) == len(set(TEXTS))  # and no text beyond them


def test_call_failures_are_bare_and_instant() -> None:
    assert not any(f.runtime for f in (*CALL_FAILURES, PLACE_API, REARRANGE_API))
    assert SKILLS["Place"].wrong_use == PLACE_API
    assert SKILLS["Rearrange"].wrong_use == REARRANGE_API


def test_keys_are_unique_within_a_record() -> None:
    for skill in SKILLS.values():
        keys = [f.name for f in skill.failures]
        assert len(keys) == len(set(keys)), skill.name


SCRIPT = (
    "Foo[]", "Navigate[nowhere_9]", "Pick[cup_0]", "Explore[kitchen_1]", "Navigate[counter_0]",
    "Pick[cup_0]", "Navigate[sink_1]", "Clean[cup_0]", "Fill[cup_0]", "Pour[lamp_3]",
    "PowerOn[cup_0]", "Navigate[cabinet_2]", "Open[cabinet_2]",
    "Place[cup_0, within, cabinet_2, None, None]", "Close[cabinet_2]", "Open[cabinet_2]",
    "Rearrange[cup_0, on, table_5, None, None]", "Explore[bedroom_1]", "Navigate[bed_7]",
    "PowerOn[lamp_3]", "PowerOff[lamp_3]", "Place[cup_0, on]", "Wait[]",
    "SendMessageTool[hello]", "Navigate[kitchen_1]", "Done[]",
)  # fmt: skip


@pytest.mark.parametrize("condition", ["causal", "no_message"])
def test_planned_steps_equal_the_real_durations(
    tiny_scene: Scene, tiny_episodes: dict[str, Episode], condition: str
) -> None:
    agents = {HUMAN: ScriptAgent(HUMAN, list(SCRIPT)), ROBOT: ScriptAgent(ROBOT, ["Wait[]"])}
    config = SimConfig(condition=condition, interrupt_on_message=False)
    out = play_episode(tiny_scene, tiny_episodes["tiny_move"], agents, config)
    started: dict[str, list[ActionStarted]] = {a: [] for a in AGENT_IDS}
    tools: set[str] = set()
    successes = 0
    for event in out.events:
        if isinstance(event, ActionStarted):
            started[event.agent].append(event)
        elif isinstance(event, ActionEnded):
            begun = started[event.agent].pop(0)
            assert event.step - begun.step == begun.duration, (event.action, event.result)
            tools.add(event.action.split("[")[0])
            successes += event.success
    assert tools >= set(SKILLS) - {"Foo"} and successes > 15


def test_the_planner_durations_are_the_simulators() -> None:
    for name, kind in KINDS.items():
        if kind.effect == "navigate":
            continue
        assert kind.steps == SKILLS[kind.tool].steps == IN_PLACE[kind.tool].steps, name
        if kind.state is not None:
            assert kind.state == SKILLS[kind.tool].state, name
    assert SKILLS["Navigate"].limit == NAVIGATE_LIMIT
    nav = NavTable({}, {})
    assert nav.legs("a", "a") == (("a", walk_steps(0.0)),)


class _Watching(ScriptAgent):
    """A script agent that keeps every observation it is given."""

    def __init__(self, agent_id: str, lines: list[str]) -> None:
        super().__init__(agent_id, lines)
        self.seen: list[Observation] = []

    async def act(self, observation: Observation) -> Action:
        self.seen.append(observation)
        return await super().act(observation)


def test_failure_and_feedback_kinds_reach_the_observation(
    tiny_scene: Scene, tiny_episodes: dict[str, Episode]
) -> None:
    lines = ["Pick[plate_1]", "Navigate[table_5]", "Pick[cup_0]", "Foo[]", "Pick[]",
             "SendMessageTool[hi]", "SendMessageTool[ ]", "Done[]"]  # fmt: skip
    robot = _Watching(ROBOT, lines)
    # It looks at the start, so that the cup is known at once (the first look has its tests).
    config = SimConfig(condition="causal", range=0.0, look_at_start=True)
    play_episode(tiny_scene, tiny_episodes["tiny_move"], {ROBOT: robot}, config)
    after = robot.seen[1:]
    assert [o.last_failure for o in after] == [
        "not_in_graph", None, "too_far", "tool_not_found", "wrong_use", None, "message_empty",
    ]  # fmt: skip
    assert after[5].feedback == MessageFeedback("message_delivered")  # range 0: any distance
    assert after[6].feedback == MessageFeedback("message_empty")
    # the original's empty-message text has no failure prefix
    assert after[6].text == (
        "Message send failed: empty message field (ex. SendMessageTool[Message_content])"
    )
    assert all(o.feedback is None for i, o in enumerate(after) if i not in (5, 6))
