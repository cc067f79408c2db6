"""One episode end to end: the record's metrics on handmade episodes with known answers."""

from __future__ import annotations

import asyncio
import dataclasses
from pathlib import Path
from typing import Any

import pytest
from pydantic import ValidationError

from cpartnr.agents.script import ScriptAgent
from cpartnr.errors import InfrastructureError
from cpartnr.protocol.actions import Action
from cpartnr.protocol.agent import HUMAN, ROBOT, Agent, AgentUsage, EpisodeView, Observation
from cpartnr.runner.episode import (
    AgentSpec,
    EpisodeRunner,
    Task,
    agents_label,
    registry_factory,
    run_one,
)
from cpartnr.runner.records import ResultRecord
from cpartnr.scene.models import Scene
from cpartnr.sim.config import SimConfig
from cpartnr.sim.events import EventLog
from cpartnr.sim.outcome import EpisodeMetrics
from cpartnr.tasks.models import Episode

REARRANGE = "Rearrange[cup_0, on, table_5, None, None]"
IDENTITY = {
    "run_id": "r",
    "episode_id": "e",
    "scene_id": "s",
    "condition": "opaque",
    "agents": "scripted",
    "categories": [],
}


@pytest.fixture
def scene(tiny_scene: Scene) -> Scene:
    return tiny_scene


@pytest.fixture
def episodes(tiny_episodes: dict[str, Episode]) -> dict[str, Episode]:
    return tiny_episodes


def one(
    scene: Scene, episode: Episode, agents: dict[str, Agent], **config: Any
) -> tuple[ResultRecord, EventLog | None]:
    return asyncio.run(
        run_one(scene, episode, agents, SimConfig(**config), run_id="r", record_events=True)
    )


def test_known_answer_move_with_a_lost_message(scene: Scene, episodes: dict[str, Episode]) -> None:
    # Robot: message at step 0 (no step), then Rearrange: 1.80 m to counter_0 (32 steps),
    # Pick 2, 11.22 m through both doors to table_5 (145 steps), Place 2 -> ends at 181.
    # The human Waits 602 steps in the living room, 10 m away: the message is out of range.
    # The robot looks before its first decision (look_at_start): a send takes no step, so
    # without it the Rearrange would be decided blind, before any look.
    agents: dict[str, Agent] = {
        ROBOT: ScriptAgent(ROBOT, ["SendMessageTool[hello]", REARRANGE]),
        HUMAN: ScriptAgent(HUMAN, ["Wait[]"]),
    }
    record, events = one(
        scene, episodes["tiny_move"], agents, condition="causal", look_at_start=True
    )
    assert record.status == "ok" and record.error is None
    assert (record.episode_id, record.scene_id, record.condition) == (
        "tiny_move",
        "tiny_house",
        "causal",
    )
    assert record.agents == "script" and record.categories == ["constraint_free"]
    assert record.success and record.percent_complete == 1.0 and not record.truncated
    assert record.sim_steps == 602  # both Done: the human after its 602-step Wait
    assert (record.planning_cycles.agent_0, record.planning_cycles.agent_1) == (3, 2)
    assert record.messages.attempted == 1 and record.messages.delivered == 0
    assert record.messages.failed == 1 and record.messages.failed_by_reason == {"out_of_range": 1}
    assert record.dialogue_length == 1 and record.wake_ups == 0
    assert record.robot_share == 1.0
    assert record.llm.calls == 0 and record.wall_s > 0
    assert isinstance(events, EventLog) and len(events) > 0


def test_known_answer_truncated_at_the_step_limit(
    scene: Scene, episodes: dict[str, Episode]
) -> None:
    agents: dict[str, Agent] = {ROBOT: ScriptAgent(ROBOT, [REARRANGE])}
    # It looks at the start, so that the Rearrange of the cup it sees can start at once.
    record, _ = one(
        scene, episodes["tiny_move"], agents, condition="opaque", step_limit=100, look_at_start=True
    )
    assert record.truncated and not record.success
    assert record.sim_steps == 100 and record.percent_complete == 0.0


def test_known_answer_delivered_message_wakes_the_done_partner(
    scene: Scene, episodes: dict[str, Episode]
) -> None:
    # The human walks to the hallway centre (7.5, 2.5) and is Done there; the robot waits
    # 600 steps in the kitchen at (2, 2.5), then speaks: 5.5 m, in range, so the message is
    # delivered and wakes the human (whose script has ended: it is Done again at once).
    agents: dict[str, Agent] = {
        ROBOT: ScriptAgent(ROBOT, ["Wait[]", "SendMessageTool[done?]"]),
        HUMAN: ScriptAgent(HUMAN, ["Navigate[hallway_1]"]),
    }
    record, _ = one(scene, episodes["tiny_move"], agents, condition="binary")
    assert record.messages.delivered == 1 and record.messages.failed == 0
    assert record.wake_ups == 1
    assert not record.success and record.robot_share is None


class _Broken:
    """An agent whose model server is gone."""

    kind = "llm:test"

    def reset(self, view: EpisodeView) -> None:
        pass

    async def act(self, observation: Observation) -> Action:
        raise InfrastructureError("server unreachable")

    def usage(self) -> AgentUsage:
        return AgentUsage(calls=2, prompt_tokens=30, completion_tokens=5, cache_hits=1)


def test_infrastructure_failure_is_an_error_not_a_task_failure(
    scene: Scene, episodes: dict[str, Episode]
) -> None:
    agents: dict[str, Agent] = {ROBOT: _Broken(), HUMAN: _Broken()}
    record, _ = one(scene, episodes["tiny_move"], agents, condition="opaque")
    assert record.status == "error" and "server unreachable" in (record.error or "")
    assert record.agents == "llm:test"
    assert (record.llm.calls, record.llm.prompt_tokens, record.llm.cache_hits) == (4, 60, 2)


def test_labels_name_mixes_robot_first() -> None:
    assert agents_label("scripted", "scripted") == "scripted"
    assert agents_label("llm:m", "scripted") == "llm:m+scripted"


def test_runner_writes_event_logs_and_reuses_configs(
    scene: Scene, episodes: dict[str, Episode], tmp_path: Path
) -> None:
    make = registry_factory(AgentSpec("scripted"), AgentSpec("scripted"))
    runner = EpisodeRunner(
        {"tiny_house": scene}, episodes, SimConfig(), make, "r", "scripted", events_dir=tmp_path
    )
    finished = asyncio.run(runner.run(Task("tiny_next_to", "traceable")))
    assert (
        finished.ok
        and finished.success
        and finished.key == ("tiny_next_to", "traceable", "scripted")
    )
    log = EventLog.read_jsonl(tmp_path / "traceable" / "tiny_next_to.jsonl")
    assert len(log) > 0
    assert runner.config("traceable") is runner.config("traceable")
    assert runner.config("binary").condition == "binary"


def test_the_line_takes_every_metric_by_name() -> None:
    metrics = EpisodeMetrics(success=True, sim_steps=7, planning_cycles={ROBOT: 3, HUMAN: 2})
    metrics.messages.failed_by_reason.update({"out_of_range": 1, "empty": 2})
    usage = [AgentUsage(calls=2, prompt_tokens=10), AgentUsage(calls=1, cache_hits=1)]
    record = ResultRecord.of_episode(
        metrics, usage=usage, wall_s=0.5, **IDENTITY, status="ok", error=None
    )
    assert record.success and record.sim_steps == 7 and record.wall_s == 0.5
    assert (record.planning_cycles.agent_0, record.planning_cycles.agent_1) == (3, 2)
    assert list(record.messages.failed_by_reason) == ["empty", "out_of_range"]
    assert (record.llm.calls, record.llm.prompt_tokens, record.llm.cache_hits) == (3, 10, 1)


def test_a_metric_without_a_field_in_the_line_fails_loudly() -> None:
    @dataclasses.dataclass
    class Wider(EpisodeMetrics):
        collisions: int = 0

    with pytest.raises(ValidationError, match="collisions"):
        ResultRecord.of_episode(Wider(), usage=[], wall_s=0.0, **IDENTITY)
