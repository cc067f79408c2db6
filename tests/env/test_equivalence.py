"""Scripted agents driven through the environment reach what the engine's own loop reaches."""

from __future__ import annotations

import asyncio
from collections.abc import Coroutine
from typing import Any

import pytest

from cpartnr.agents.scripted import make_scripted
from cpartnr.env import env, parallel_env, single_agent_env
from cpartnr.protocol.actions import Action
from cpartnr.protocol.agent import AGENT_IDS, HUMAN
from cpartnr.sim.config import SimConfig
from cpartnr.sim.engine import run_episode
from cpartnr.tasks.dataset import load_dataset

DATASET = load_dataset("val")
SAMPLE = [e.episode_id for e in DATASET.episodes[::7][:20]]
CONDITIONS = ("opaque", "causal")


def _now(coro: Coroutine[Any, Any, Action]) -> Action:
    """A scripted agent's act never awaits: run it to its end at once."""
    try:
        coro.send(None)
    except StopIteration as stop:
        action: Action = stop.value
        return action
    raise AssertionError("a scripted agent awaited")


def _reference(episode_id: str, condition: str) -> tuple[Any, ...]:
    episode = DATASET.episode(episode_id)
    agents = {aid: make_scripted(aid) for aid in AGENT_IDS}
    config = SimConfig(condition=condition)
    outcome = asyncio.run(
        run_episode(DATASET.scene_of(episode), episode, agents, config, record_events=False)
    )
    return _key(outcome)


def _key(outcome: Any) -> tuple[Any, ...]:
    m = outcome.metrics
    return (m.success, m.percent_complete, m.sim_steps, dict(m.planning_cycles))


def _through_env(episode_id: str, condition: str) -> tuple[tuple[Any, ...], float]:
    aec = env(episode_id=episode_id, condition=condition)
    aec.reset()
    agents = {aid: make_scripted(aid) for aid in AGENT_IDS}
    for aid, agent in agents.items():
        agent.reset(aec.episode_view(aid))
    rewards = dict.fromkeys(AGENT_IDS, 0.0)
    for aid in aec.agent_iter():
        _, reward, terminated, truncated, info = aec.last()
        rewards[aid] += reward
        if terminated or truncated:
            aec.step(None)
            continue
        aec.step(_now(agents[aid].act(info["observation"])).text)
    assert aec.outcome is not None
    aec.close()
    return _key(aec.outcome), rewards[HUMAN]


@pytest.mark.parametrize("condition", CONDITIONS)
def test_scripted_agents_through_the_env_match_the_engine(condition: str) -> None:
    assert len(SAMPLE) == 20
    for episode_id in SAMPLE:
        expected = _reference(episode_id, condition)
        got, total_reward = _through_env(episode_id, condition)
        assert got == expected, episode_id
        assert total_reward == pytest.approx(expected[1]), episode_id


def test_one_scripted_agent_through_the_gymnasium_env_matches() -> None:
    for episode_id in SAMPLE[:5]:
        expected = _reference(episode_id, "opaque")
        single = single_agent_env(role="robot", partner="scripted", episode_id=episode_id)
        robot = make_scripted(AGENT_IDS[0])
        _, info = single.reset()
        robot.reset(single.episode_view())
        terminated = truncated = False
        while not (terminated or truncated):
            action = _now(robot.act(info["observation"])).text
            _, _, terminated, truncated, info = single.step(action)
        assert _key(single.outcome) == expected, episode_id
        single.close()


def test_scripted_agents_through_the_parallel_env_match_the_engine() -> None:
    for episode_id in SAMPLE[:5]:
        expected = _reference(episode_id, "causal")
        par = parallel_env(episode_id=episode_id, condition="causal")
        _, infos = par.reset()
        agents = {aid: make_scripted(aid) for aid in AGENT_IDS}
        for aid, agent in agents.items():
            agent.reset(par.episode_view(aid))
        while par.agents:
            actions = {
                aid: _now(agents[aid].act(infos[aid]["observation"])).text
                if infos[aid]["deciding"]
                else "Wait[]"  # ignored: this agent is not deciding
                for aid in par.agents
            }
            _, _, _, _, infos = par.step(actions)
        assert _key(par.outcome) == expected, episode_id
        par.close()
