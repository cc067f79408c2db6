"""Replayed scripted decisions walk the recorded trajectories; the clock adds up; profiles split."""

from __future__ import annotations

import asyncio
import dataclasses
from pathlib import Path

import pytest

from cpartnr.bench.profile import PARTS, _entered, profile
from cpartnr.bench.workload import DecisionClock, Recorded, ReplayAgent, Workload, record, replay
from cpartnr.protocol.actions import Action
from cpartnr.protocol.agent import Observation
from cpartnr.scene.models import load_scene
from cpartnr.sim.config import CONDITIONS
from cpartnr.tasks.models import load_episodes

DATA = Path(__file__).resolve().parents[1] / "data"


@pytest.fixture(scope="module")
def workload() -> Workload:
    scene = load_scene(DATA / "tiny_scene.json")
    episodes = load_episodes(DATA / "tiny_episodes.jsonl")
    return Workload.of({scene.scene_id: scene}, episodes)


@pytest.fixture(scope="module")
def recorded(workload: Workload) -> list[Recorded]:
    jobs = workload.jobs(2 * len(CONDITIONS))
    return asyncio.run(record(workload, jobs))


def test_jobs_cycle_episodes_through_every_condition(workload: Workload) -> None:
    jobs = workload.jobs(7)
    assert [c for _, c in jobs[:5]] == list(CONDITIONS)
    assert {e.episode_id for e, _ in jobs[:5]} == {workload.episodes[0].episode_id}
    assert jobs[5] == (workload.episodes[1], CONDITIONS[0])
    assert len(workload.jobs(10 * len(workload.episodes) * 5)) == 50 * len(workload.episodes)


def test_replay_walks_the_recorded_trajectories(
    workload: Workload, recorded: list[Recorded]
) -> None:
    assert all(r.decisions == sum(len(a) for a in r.actions.values()) for r in recorded)
    clock = DecisionClock()
    total = asyncio.run(replay(workload, recorded, clock, record_events=True))
    assert total == sum(r.decisions for r in recorded) > 0
    assert len(clock.samples_ns) == total
    assert all(ns >= 0 for ns in clock.samples_ns)


def test_a_changed_recording_is_caught(workload: Workload, recorded: list[Recorded]) -> None:
    rec = next(r for r in recorded if r.actions["agent_0"][0].tool != "Wait")
    waits = (Action.call("Wait"), *rec.actions["agent_0"][1:])
    changed = dataclasses.replace(rec, actions={**rec.actions, "agent_0": waits})
    with pytest.raises(RuntimeError, match="diverged"):
        asyncio.run(replay(workload, [changed], None, False))


def test_replay_agent_answers_done_when_it_runs_out() -> None:
    agent = ReplayAgent([Action.call("Wait")])
    agent.reset(None)  # type: ignore[arg-type]
    obs: Observation = None  # type: ignore[assignment]
    assert asyncio.run(agent.act(obs)).tool == "Wait"
    assert asyncio.run(agent.act(obs)).tool == "Done"


def test_clock_overheads_add_up_to_wall_less_agent_time() -> None:
    ticks = iter([0, 5, 8, 20, 21, 30])
    clock = DecisionClock(now=lambda: next(ticks))
    clock.start()  # 0
    clock.asked()  # 5: 5 of engine before the first decision
    clock.answered()  # 8: 3 inside the agent
    clock.asked()  # 20: 12 of engine
    clock.answered()  # 21
    clock.stop()  # 30: the tail of 9 goes to the last decision
    assert clock.samples_ns == [5, 21]
    assert sum(clock.samples_ns) == 30 - 3 - 1


def test_profile_splits_replay_time_into_parts(
    workload: Workload, recorded: list[Recorded]
) -> None:
    found = profile(lambda: asyncio.run(replay(workload, recorded, None, True)))
    assert set(found.parts_s) == set(PARTS)
    assert found.parts_s["perception"] > 0 and found.parts_s["evaluation"] > 0
    assert found.parts_s["event_log"] > 0
    assert sum(found.parts_s.values()) <= found.total_s * 1.01
    assert sum(found.shares().values()) == pytest.approx(1.0)
    assert found.top and all(seconds >= 0 for _, seconds in found.top)


def test_entries_from_inside_a_part_are_not_counted_twice() -> None:
    outer = ("/x/cpartnr/sim/engine.py", 1, "drive")
    look = ("/x/cpartnr/sim/perception.py", 10, "look")
    helper = ("/x/cpartnr/sim/perception.py", 20, "_apply")
    table = {
        look: (1, 1, 0.1, 0.5, {outer: (1, 1, 0.1, 0.5)}),
        helper: (1, 1, 0.4, 0.4, {look: (1, 1, 0.4, 0.4)}),
        outer: (1, 1, 0.5, 1.0, {}),
    }
    assert _entered(table, PARTS["perception"]) == pytest.approx(0.5)
    assert _entered(table, ("cpartnr/sim/engine.py",)) == 0.0
