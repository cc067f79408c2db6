"""The two-agent schedule and the OracleAgents that play it."""

from __future__ import annotations

import asyncio
import itertools

from cpartnr.agents.oracle import OracleAgent
from cpartnr.planning import (
    DomainModel,
    PlanStep,
    Schedule,
    build_schedule,
    compile_task,
    solve_episode,
)
from cpartnr.runner.oracle import replay_schedule
from cpartnr.scene.models import Scene
from cpartnr.tasks.models import Episode


def _check_invariants(schedule: Schedule, cost: int) -> None:
    ends = {a.index: a.end for a in schedule.actions}
    for agent in ("agent_0", "agent_1"):
        mine = schedule.of(agent)
        assert [a.index for a in mine] == sorted(a.index for a in mine)
        for prev, nxt in itertools.pairwise(mine):
            assert nxt.start >= prev.end
    for action in schedule.actions:
        assert action.end - action.start == sum(s for _, s in action.calls)
        assert all(action.start >= ends[j] for j in action.after)
        assert all(schedule.actions[j].agent != action.agent for j in action.after)
    assert schedule.makespan == max((a.end for a in schedule.actions), default=0)
    # A wait is rounded up to whole fillers of 10 steps (or a Wait[] before any walk).
    slack = sum(s for a in schedule.actions for _, s in a.waits)
    assert schedule.makespan <= cost + slack
    for action in schedule.actions:
        assert all(s in (10, 602) for _, s in action.waits)


def test_schedules_keep_each_agents_order_and_wait_for_dependencies(
    tiny_scene: Scene, catalogue: dict[str, Episode], domain: DomainModel
) -> None:
    for episode in catalogue.values():
        result = solve_episode(tiny_scene, episode, domain=domain)
        if result.cost_steps is not None:
            schedule = build_schedule(compile_task(tiny_scene, episode), result.plan)
            _check_invariants(schedule, result.cost_steps)
            assert schedule.parallel


def _step(text: str) -> PlanStep:
    name, *args = text.split()
    return PlanStep(name, tuple(args))


HANDOVER = [
    "navigate agent_0 start_agent_0 counter_0",
    "pick agent_0 cup_0 counter_0",
    "navigate agent_0 counter_0 table_5",
    "place-on agent_0 cup_0 table_5",
    "navigate agent_1 start_agent_1 table_5",
    "pick agent_1 cup_0 table_5",
    "navigate agent_1 table_5 sink_1",
    "clean-held-at-faucet agent_1 cup_0 sink_1",
    "place-on agent_1 cup_0 sink_1",
]
HANDOVER_EPISODE = {
    "episode_id": "handover",
    "scene_id": "tiny_house",
    "instruction": "Put the cup on the table or in the sink, and wash it.",
    "objects": [{"id": "cup_0", "type": "cup", "on": "counter_0", "states": {"is_clean": False}}],
    "agents": {"agent_0": {"x": 2.0, "y": 2.5}, "agent_1": {"x": 12.0, "y": 3.0}},
    "evaluation": {
        "propositions": [
            {"function": "is_clean", "args": {"object_handles": ["cup_0"]}},
            {
                "function": "is_on_top",
                "args": {"object_handles": ["cup_0"], "receptacle_handles": ["table_5", "sink_1"]},
            },
        ]
    },
}


def test_independent_work_runs_in_parallel_and_a_handover_waits(tiny_scene: Scene) -> None:
    episode = Episode.model_validate(HANDOVER_EPISODE)
    plan = [_step(t) for t in HANDOVER]
    schedule = build_schedule(compile_task(tiny_scene, episode), plan)
    walk_to_table = schedule.actions[4]
    assert walk_to_table.start == 0  # the human walks while the robot fetches the cup
    pick = schedule.actions[5]
    place_end = schedule.actions[3].end
    assert 3 in pick.after and place_end <= pick.start < place_end + 10
    total = sum(a.end - a.start for a in schedule.actions)
    assert schedule.makespan < total
    outcome, failures = asyncio.run(replay_schedule(tiny_scene, episode, schedule))
    assert failures == [] and outcome.metrics.success
    assert pick.waits, "the human must wait for the robot's Place before its Pick"
    played = [a.action for a in outcome.actions if a.agent == "agent_1"]
    assert played.count("Navigate[table_5]") == 1 + len(pick.waits)  # turning on the spot
    assert outcome.metrics.sim_steps == schedule.makespan
    # The robot's Place first satisfies is_on_top, the human's Clean is_clean.
    assert outcome.metrics.robot_share == 0.5 == schedule.robot_share


def test_a_temporal_child_starts_after_its_parent_ends(
    tiny_scene: Scene, catalogue: dict[str, Episode], domain: DomainModel
) -> None:
    episode = catalogue["cat_temporal"]
    result = solve_episode(tiny_scene, episode, domain=domain)
    schedule = build_schedule(compile_task(tiny_scene, episode), result.plan)
    place = next(a for a in schedule.actions if a.step.name == "place-on")
    power = next(a for a in schedule.actions if a.step.name.startswith("power-on"))
    assert power.start >= place.end


def test_an_action_the_simulator_refuses_is_reported_and_the_agent_stops(
    tiny_scene: Scene, catalogue: dict[str, Episode]
) -> None:
    episode = catalogue["cat_move"]
    plan = [
        _step("navigate agent_0 start_agent_0 counter_0"),
        _step("pick agent_0 book_2 counter_0"),  # the book is on the table
        _step("navigate agent_0 counter_0 table_5"),
    ]
    schedule = build_schedule(compile_task(tiny_scene, episode), plan)
    outcome, failures = asyncio.run(replay_schedule(tiny_scene, episode, schedule))
    assert not outcome.metrics.success
    assert failures == [
        (
            "agent_0",
            "Pick[book_2]",
            "Unexpected failure! - Failed to pick! Not close enough to the object.",
        )
    ]
    assert [a.action for a in outcome.actions if a.agent == "agent_0"][-1] == "Done[]"


def test_oracle_agents_reset_for_a_second_replay(
    tiny_scene: Scene, catalogue: dict[str, Episode], domain: DomainModel
) -> None:
    episode = catalogue["cat_next_to"]
    result = solve_episode(tiny_scene, episode, domain=domain)
    schedule = build_schedule(compile_task(tiny_scene, episode), result.plan)
    first, _ = asyncio.run(replay_schedule(tiny_scene, episode, schedule))
    second, _ = asyncio.run(replay_schedule(tiny_scene, episode, schedule))
    assert first.metrics.success and second.metrics.success
    assert [a.action for a in first.actions] == [a.action for a in second.actions]
    agent = OracleAgent("agent_1", schedule)
    assert agent.kind == "oracle" and agent.usage().calls == 0


def test_a_schedule_is_immutable(tiny_scene: Scene) -> None:
    import dataclasses

    import pytest

    episode = Episode.model_validate(HANDOVER_EPISODE)
    schedule = build_schedule(compile_task(tiny_scene, episode), [_step(t) for t in HANDOVER])
    with pytest.raises(dataclasses.FrozenInstanceError):
        schedule.makespan = 0  # type: ignore[misc]
    assert isinstance(schedule.actions, tuple) and not hasattr(schedule, "ledger")


def test_each_agent_foresees_the_replay_it_then_plays(tiny_scene: Scene) -> None:
    from cpartnr.agents.oracle import replay_timeline

    episode = Episode.model_validate(HANDOVER_EPISODE)
    schedule = build_schedule(compile_task(tiny_scene, episode), [_step(t) for t in HANDOVER])
    timeline = replay_timeline(schedule)
    # The waits are in the schedule: every action ends in the replay where it says.
    for action in schedule.actions:
        assert timeline.ends[action.index] == action.end
    place = schedule.actions[3]
    outcome, failures = asyncio.run(replay_schedule(tiny_scene, episode, schedule))
    assert failures == []
    for agent in ("agent_0", "agent_1"):
        starts = [a.start_step for a in outcome.actions if a.agent == agent]
        assert tuple(starts) == timeline.decisions[agent]
    started_pick = next(
        a.start_step for a in outcome.actions if a.action == "Pick[cup_0]" and a.agent == "agent_1"
    )
    assert started_pick >= timeline.ends[place.index]
    assert started_pick == schedule.actions[5].start
    assert OracleAgent("agent_0", schedule).timeline == OracleAgent("agent_1", schedule).timeline


def test_a_decision_at_an_unforeseen_step_is_a_failure(tiny_scene: Scene) -> None:
    from cpartnr.protocol.agent import Observation
    from cpartnr.scene.worldgraph import WorldGraph

    episode = Episode.model_validate(HANDOVER_EPISODE)
    schedule = build_schedule(compile_task(tiny_scene, episode), [_step(t) for t in HANDOVER])
    agent = OracleAgent("agent_0", schedule)
    world = WorldGraph.from_scene(tiny_scene, "agent_0")
    first = asyncio.run(agent.act(Observation("agent_0", 0, "", (), "", world)))
    assert first.text == schedule.actions[0].calls[0][0]
    late = agent.timeline.decisions["agent_0"][1] + 7
    done = asyncio.run(agent.act(Observation("agent_0", late, "ok", (), "ok", world, first, True)))
    assert done.text == "Done[]" and len(agent.failures) == 1
    assert f"decision at step {late}" in agent.failures[0][1]
