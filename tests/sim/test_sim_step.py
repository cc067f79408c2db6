"""The engine you can step: pending decisions, answers, the outcome; run_episode is its loop."""

from __future__ import annotations

import asyncio
from collections.abc import Coroutine
from typing import Any

import pytest

from cpartnr.agents.scripted import make_scripted
from cpartnr.protocol.actions import Action
from cpartnr.protocol.agent import AGENT_IDS, HUMAN, ROBOT
from cpartnr.sim.config import SimConfig
from cpartnr.sim.engine import Simulation, run_episode
from cpartnr.tasks.dataset import load_dataset

DATASET = load_dataset("val")
EPISODES = [e.episode_id for e in DATASET.episodes[::50][:6]]


def _now(coro: Coroutine[Any, Any, Action]) -> Action:
    """A scripted agent's act never awaits: run it to its end at once."""
    try:
        coro.send(None)
    except StopIteration as stop:
        action: Action = stop.value
        return action
    raise AssertionError("a scripted agent awaited")


def _stepped(episode_id: str, config: SimConfig) -> tuple[Simulation, list[int]]:
    """Scripted agents through the stepping API by hand; the instants of the decisions."""
    episode = DATASET.episode(episode_id)
    sim = Simulation(DATASET.scene_of(episode), episode, config)
    agents = {aid: make_scripted(aid) for aid in AGENT_IDS}
    for aid, view in sim.views.items():
        agents[aid].reset(view)
    instants = []
    while not sim.done:
        batch = sim.pending
        assert [d.agent_id for d in batch] == sorted(d.agent_id for d in batch)
        assert len({d.observation.step for d in batch}) == 1
        instants.append(batch[0].observation.step)
        actions = [_now(agents[d.agent_id].act(d.observation)) for d in batch]
        for decision, action in zip(batch, actions, strict=True):
            sim.answer(decision.agent_id, action)
    return sim, instants


@pytest.mark.parametrize("condition", ["no_message", "causal"])
def test_stepping_by_hand_is_run_episode(condition: str) -> None:
    config = SimConfig(condition=condition)
    for episode_id in EPISODES:
        episode = DATASET.episode(episode_id)
        agents = {aid: make_scripted(aid) for aid in AGENT_IDS}
        ran = asyncio.run(run_episode(DATASET.scene_of(episode), episode, agents, config))
        sim, instants = _stepped(episode_id, config)
        stepped = sim.outcome()
        assert stepped.events.to_jsonl() == ran.events.to_jsonl(), episode_id
        assert stepped.metrics == ran.metrics
        assert instants == sorted(instants)
        assert sim.pending == () and sim.done
        assert sim.outcome() is stepped  # closed once
        assert sim.percent_complete() == stepped.metrics.percent_complete


def test_answers_are_handed_back_only_when_the_instant_is_complete() -> None:
    episode = DATASET.episode(EPISODES[0])
    sim = Simulation(DATASET.scene_of(episode), episode, SimConfig())
    first = sim.pending
    assert [d.agent_id for d in first] == [ROBOT, HUMAN]  # both decide at step 0
    sim.answer(HUMAN, Action.call("Wait"))  # any order; handed back in agent-id order
    assert [d.agent_id for d in sim.pending] == [ROBOT]
    assert sim.now == 0
    with pytest.raises(ValueError, match="agent_1 has no pending decision"):
        sim.answer(HUMAN, Action.call("Wait"))
    with pytest.raises(RuntimeError, match="not over"):
        sim.outcome()
    sim.answer(ROBOT, Action.call("Wait"))
    nxt = sim.pending
    assert nxt and sim.now > 0 and all(d.observation.last_action is not None for d in nxt)


def test_an_agent_nobody_plays_is_never_pending() -> None:
    episode = DATASET.episode(EPISODES[1])
    sim = Simulation(DATASET.scene_of(episode), episode, SimConfig(), players=[ROBOT])
    assert set(sim.views) == {ROBOT}
    decisions = 0
    while not sim.done:
        for decision in sim.pending:
            assert decision.agent_id == ROBOT
            decisions += 1
            sim.answer(ROBOT, Action.call("Done" if decisions > 3 else "Wait"))
    outcome = sim.outcome()
    assert outcome.metrics.planning_cycles == {ROBOT: 4, HUMAN: 0}
    assert not outcome.metrics.truncated


def test_a_failed_decision_ends_the_episode_with_its_error() -> None:
    episode = DATASET.episode(EPISODES[2])
    sim = Simulation(DATASET.scene_of(episode), episode, SimConfig())
    sim.answer(ROBOT, Action.call("Wait"))
    sim.fail(HUMAN, "the server is down")
    assert sim.done and sim.pending == ()
    outcome = sim.outcome()
    assert outcome.error == "agent_1: the server is down" and outcome.status == "error"
    assert outcome.metrics.planning_cycles == {ROBOT: 1, HUMAN: 1}
    assert not outcome.metrics.success


async def test_it_steps_inside_a_running_loop() -> None:
    # No thread and no loop of its own: stepping is plain calls, wherever they are made.
    asyncio.get_running_loop()
    sim, _ = _stepped(EPISODES[3], SimConfig())
    assert sim.outcome().metrics.sim_steps > 0
