"""Both agents decide at once when they decide at one instant; history cuts are logged.

The engine gathers the acts of one sim instant (their observations are fixed before
either acts) and hands the actions back in agent-id order; an LLM call that shortened its
agent's history is an ``llm_call`` event with ``history_cut: true``.
"""

from __future__ import annotations

import asyncio
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cpartnr.agents.llm.prompt import Cut
from cpartnr.errors import InfrastructureError
from cpartnr.protocol.actions import Action, parse_call
from cpartnr.protocol.agent import HUMAN, ROBOT, AgentUsage, EpisodeView, Observation
from cpartnr.scene.models import Scene
from cpartnr.sim.config import SimConfig
from cpartnr.sim.engine import run_episode
from cpartnr.sim.events import EventLog, LLMCall
from cpartnr.tasks.models import Episode


@dataclass(frozen=True)
class Call:
    """A call record as the LLM agent keeps it (only what the engine reads)."""

    prompt: str
    output: str
    prompt_tokens: int = 3
    completion_tokens: int = 2
    latency_s: float = 0.5
    history_cut: Cut | None = None


class Meeting:
    """An agent whose first act waits until its partner's first act has begun.

    Acted one after the other, the first waits forever (the test's timeout fails it).
    """

    kind = "meeting"

    def __init__(self, started: dict[str, asyncio.Event], me: str, partner: str) -> None:
        self.started, self.me, self.partner = started, me, partner
        self.acts = 0
        self.calls: list[Call] = []

    def reset(self, view: EpisodeView) -> None:
        """Nothing to forget."""

    async def act(self, observation: Observation) -> Action:
        self.acts += 1
        if self.acts == 1:
            self.started[self.me].set()
            await asyncio.wait_for(self.started[self.partner].wait(), timeout=5)
        cut = Cut(dropped=1) if self.acts == 2 else None
        self.calls.append(Call(f"{self.me} {self.acts}", "Wait[]", history_cut=cut))
        return parse_call("Wait[]") if self.acts < 3 else Action.call("Done")

    def drain_calls(self) -> list[Call]:
        calls, self.calls = self.calls, []
        return calls

    def usage(self) -> AgentUsage:
        return AgentUsage()


def play(scene: Scene, episode: Episode, agents: dict[str, Any]) -> Any:
    async def go() -> Any:
        return await run_episode(scene, episode, agents, SimConfig(), record_events=True)

    return asyncio.run(go())


def test_both_agents_of_one_instant_act_at_once_and_hand_back_in_order(
    tiny_scene: Scene, tiny_episodes: dict[str, Episode]
) -> None:
    started = {ROBOT: asyncio.Event(), HUMAN: asyncio.Event()}
    agents = {ROBOT: Meeting(started, ROBOT, HUMAN), HUMAN: Meeting(started, HUMAN, ROBOT)}
    out = play(tiny_scene, tiny_episodes["tiny_move"], agents)
    assert out.status == "ok", out.error
    calls = [e for e in out.events if isinstance(e, LLMCall)]
    steps = [(c.step, c.agent) for c in calls]
    assert steps == sorted(steps)  # agent-id order within each instant
    assert [c.agent for c in calls[:2]] == [ROBOT, HUMAN]


def test_a_history_cut_is_in_the_llm_call_event_and_old_logs_load(
    tiny_scene: Scene, tiny_episodes: dict[str, Episode], tmp_path: Path
) -> None:
    started = {ROBOT: asyncio.Event(), HUMAN: asyncio.Event()}
    agents = {ROBOT: Meeting(started, ROBOT, HUMAN), HUMAN: Meeting(started, HUMAN, ROBOT)}
    out = play(tiny_scene, tiny_episodes["tiny_move"], agents)
    calls = [e for e in out.events if isinstance(e, LLMCall)]
    assert [c.history_cut for c in calls if c.agent == ROBOT] == [False, True, False]
    path = tmp_path / "log.jsonl"
    out.events.write_jsonl(path)
    assert EventLog.read_jsonl(path) == out.events
    old = [json.loads(line) for line in path.read_text().splitlines()]
    for event in old:
        event.pop("history_cut", None)  # a log written before the field existed
    path.write_text("".join(json.dumps(e) + "\n" for e in old))
    loaded = [e for e in EventLog.read_jsonl(path) if isinstance(e, LLMCall)]
    assert loaded and not any(e.history_cut for e in loaded)


class Failing(Meeting):
    """Fails with an infrastructure error on its first act (after meeting its partner)."""

    async def act(self, observation: Observation) -> Action:
        await super().act(observation)
        raise InfrastructureError("server gone")


def test_an_infrastructure_error_of_either_agent_ends_the_episode(
    tiny_scene: Scene, tiny_episodes: dict[str, Episode]
) -> None:
    started = {ROBOT: asyncio.Event(), HUMAN: asyncio.Event()}
    agents = {ROBOT: Meeting(started, ROBOT, HUMAN), HUMAN: Failing(started, HUMAN, ROBOT)}
    out = play(tiny_scene, tiny_episodes["tiny_move"], agents)
    assert out.status == "error" and out.error == "agent_1: server gone"
    assert out.metrics.planning_cycles == {ROBOT: 1, HUMAN: 1}
