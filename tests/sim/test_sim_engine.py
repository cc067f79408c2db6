"""The engine's contract with agents: views, observations, errors, determinism, concurrency."""

from __future__ import annotations

import asyncio

import pytest

from cpartnr.agents.script import ScriptAgent
from cpartnr.errors import InfrastructureError
from cpartnr.protocol.actions import Action, parse_call
from cpartnr.protocol.agent import HUMAN, ROBOT, AgentUsage, EpisodeView, Observation
from cpartnr.sim.config import SimConfig
from cpartnr.sim.engine import play_episode, run_episode
from cpartnr.sim.events import NullEventLog
from cpartnr.sim.tools import describe_tools, tool_names, tool_specs


class Recorder:
    """Answers from a list and keeps what it was given."""

    kind = "recorder"

    def __init__(
        self,
        lines: list[str],
        fail_at: int | None = None,
        error: type[Exception] = InfrastructureError,
    ):
        self.lines = lines
        self.fail_at = fail_at
        self.error = error
        self.views: list[EpisodeView] = []
        self.seen: list[Observation] = []

    def reset(self, view: EpisodeView) -> None:
        self.views.append(view)

    async def act(self, observation: Observation) -> Action:
        self.seen.append(observation)
        if self.fail_at is not None and len(self.seen) > self.fail_at:
            raise self.error("server gone")
        await asyncio.sleep(0)
        index = len(self.seen) - 1
        return parse_call(self.lines[index]) if index < len(self.lines) else Action.call("Done")

    def usage(self) -> AgentUsage:
        return AgentUsage()


def test_tools_per_agent_and_condition():
    robot = tool_names(ROBOT, "opaque")
    human = tool_names(HUMAN, "opaque")
    assert robot[-1] == human[-1] == "Done"
    assert list(robot[:-1]) == sorted(robot[:-1])
    assert set(human) - set(robot) == {"Clean", "Fill", "Pour", "PowerOn", "PowerOff"}
    assert "SendMessageTool" not in tool_names(HUMAN, "no_message")
    assert describe_tools(ROBOT, "opaque").splitlines()[0].startswith("- Close[<furniture>]: ")


def test_reset_gets_the_view(tiny_scene, tiny_episodes):
    robot, human = Recorder([]), Recorder([])
    play_episode(
        tiny_scene,
        tiny_episodes["tiny_clean"],
        {ROBOT: robot, HUMAN: human},
        SimConfig(condition="causal", seed=7),
    )
    view = robot.views[0]
    assert (view.episode_id, view.agent_id, view.condition, view.seed) == (
        "tiny_clean",
        ROBOT,
        "causal",
        7,
    )
    assert view.tool_names == tool_names(ROBOT, "causal")
    assert view.tools == tool_specs(ROBOT, "causal")
    assert human.views[0].tool_names == tool_names(HUMAN, "causal")
    assert view.instruction == "Wash the cup."


def test_observations(tiny_scene, tiny_episodes):
    robot = Recorder(["Navigate[counter_0]", "Pick[table_5]"])
    play_episode(tiny_scene, tiny_episodes["tiny_move"], {ROBOT: robot}, SimConfig())
    first, second, third = robot.seen
    assert (first.step, first.result, first.text, first.last_action, first.position_room) == (
        0,
        "",
        "",
        None,
        "kitchen_1",
    )
    assert "cup_0" in first.world.objects
    assert (second.step, second.result, second.last_success) == (32, "Successful execution!", True)
    assert second.last_action == parse_call("Navigate[counter_0]")
    assert third.last_success is False and third.result.startswith("Unexpected failure! - ")


def test_infrastructure_error_ends_the_episode(tiny_scene, tiny_episodes):
    robot = Recorder(["Navigate[counter_0]", "Pick[cup_0]", "Wait[]"], fail_at=2)
    out = play_episode(
        tiny_scene,
        tiny_episodes["tiny_move"],
        {ROBOT: robot, HUMAN: Recorder(["Wait[]"])},
        SimConfig(),
    )
    assert out.status == "error" and out.error == "agent_0: server gone"
    assert not out.metrics.success and not out.metrics.truncated
    assert [a.action for a in out.actions if a.agent == ROBOT] == [
        "Navigate[counter_0]",
        "Pick[cup_0]",
    ]


def test_other_exceptions_propagate(tiny_scene, tiny_episodes):
    robot = Recorder([], fail_at=0, error=RuntimeError)
    with pytest.raises(RuntimeError):
        play_episode(tiny_scene, tiny_episodes["tiny_move"], {ROBOT: robot}, SimConfig())


def test_same_play_gives_the_same_event_log(tiny_scene, tiny_episodes):
    def once(seed: int) -> str:
        agents = {
            ROBOT: ScriptAgent(
                # a send takes no step: a failed Pick (1 step) spreads them over the walk
                ROBOT,
                ["Navigate[counter_0]", "Pick[cup_0]"]
                + ["SendMessageTool[x]", "Pick[counter_0]"] * 22,
            ),
            HUMAN: ScriptAgent(HUMAN, ["Navigate[counter_0]", "Wait[]"]),
        }
        config = SimConfig(condition="traceable", loss_probability=0.5, seed=seed, latency=3)
        return play_episode(
            tiny_scene, tiny_episodes["tiny_move"], agents, config
        ).events.to_jsonl()

    assert once(1) == once(1)
    assert once(1) != once(2)


def test_episodes_run_concurrently(tiny_scene, tiny_episodes):
    async def many() -> list[int]:
        runs = [
            run_episode(
                tiny_scene,
                tiny_episodes["tiny_move"],
                {ROBOT: Recorder(["Wait[]"] * 3)},
                SimConfig(),
                record_events=False,
            )
            for _ in range(8)
        ]
        return [o.metrics.sim_steps for o in await asyncio.gather(*runs)]

    assert asyncio.run(many()) == [1806] * 8


def test_without_events_the_log_is_empty(tiny_scene, tiny_episodes):
    out = play_episode(
        tiny_scene,
        tiny_episodes["tiny_move"],
        {ROBOT: ScriptAgent(ROBOT, ["Wait[]"])},
        SimConfig(),
        record_events=False,
    )
    assert len(out.events) == 0 and out.actions[0].end_step == 602
    assert isinstance(out.events, NullEventLog)


def test_metrics_of_a_helped_task(play, episode_with, tiny_episodes):
    # The human moves the vase next to the book; the robot waits: robot_share 0.
    out = play(
        ["Wait[]"],
        [
            "Navigate[sofa_6]",
            "Pick[vase_5]",
            "Navigate[table_5]",
            "Place[vase_5, on, table_5, next_to, book_2]",
        ],
        episode="tiny_next_to",
    )
    assert out.metrics.success and out.metrics.robot_share == 0.0
    assert out.metrics.percent_complete == 1.0
    events = [(e.index, e.actor) for e in out.events if e.kind == "proposition_satisfied"]
    assert events == [(0, HUMAN), (1, HUMAN)]


def test_action_started_carries_the_planned_duration(play):
    robot = [
        "Explore[kitchen_1]",
        "Rearrange[cup_0, on, table_5, None, None]",
        "Pick[table_5]",
        "Wait[]",
    ]
    out = play(robot, ["SendMessageTool[hi]", "Done[]"])
    started = [e for e in out.events if e.kind == "action_started"]
    ended = {(a.agent, a.start_step): a.end_step - a.start_step for a in out.actions}
    for event in started:
        assert event.duration == ended[(event.agent, event.step)], event


class Chatter:
    """Sends a message at every decision: a send takes no step."""

    kind = "chatter"

    def reset(self, view: EpisodeView) -> None:
        self.view = view

    async def act(self, observation: Observation) -> Action:
        return Action.call("SendMessageTool", "still here")

    def usage(self) -> AgentUsage:
        return AgentUsage()


def test_decisions_that_take_no_time_are_bounded_by_the_step_limit(tiny_scene, tiny_episodes):
    # Uncapped agents that only send: the clock never moves, the rounds end the episode.
    config = SimConfig(condition="binary", step_limit=40, max_planning_cycles=10**6)
    out = play_episode(
        tiny_scene, tiny_episodes["tiny_move"], {ROBOT: Chatter(), HUMAN: Chatter()}, config
    )
    assert out.metrics.truncated and out.metrics.sim_steps == 0
    assert out.metrics.planning_cycles == {ROBOT: 40, HUMAN: 40}
