"""One episode spec and one set of agent resources: what every path builds its agents from."""

from __future__ import annotations

import asyncio

import pytest
from pydantic import ValidationError

from cpartnr.agents.policy.goals import GoalCache
from cpartnr.protocol.agent import HUMAN, ROBOT
from cpartnr.runner.episode import (
    AgentResources,
    AgentSpec,
    EpisodeSpec,
    build_agents,
    play_spec,
    registry_factory,
)
from cpartnr.sim.config import SimConfig
from cpartnr.tasks.dataset import load_dataset


def test_the_resources_supply_what_the_runner_supplies() -> None:
    cache = GoalCache()
    resources = AgentResources(goal_cache=cache, per_agent={ROBOT: {"seed": 3}})
    assert resources.options_for("scripted", HUMAN) == {"goal_cache": cache}
    assert resources.options_for("scripted", ROBOT) == {"goal_cache": cache, "seed": 3}
    assert resources.options_for("llm", HUMAN) == {}  # no client: nothing to hand over
    agents = build_agents(
        AgentSpec("scripted"), AgentSpec("script", {"actions": ["Wait[]"]}), resources
    )
    assert set(agents) == {ROBOT, HUMAN}
    assert agents[ROBOT].kind == "scripted" and agents[HUMAN].kind == "script"
    assert (
        registry_factory(AgentSpec("scripted"), AgentSpec("scripted"))()[HUMAN].kind == "scripted"
    )


def test_an_episode_spec_is_frozen_and_validated() -> None:
    spec = EpisodeSpec(episode_id="val_0003", sim=SimConfig(condition="causal", seed=4))
    assert spec.condition == "causal" and spec.seed == 4
    with pytest.raises(ValidationError):
        spec.episode_id = "val_0004"  # type: ignore[misc]
    with pytest.raises(ValidationError):
        EpisodeSpec(episode_id="val_0003", sim=SimConfig(), sample=-1)
    with pytest.raises(ValidationError):
        EpisodeSpec(episode_id="val_0003", sim=SimConfig(), colour="red")  # type: ignore[call-arg]


def test_a_spec_plays_as_the_engine_does() -> None:
    dataset = load_dataset("val")
    episode = dataset.episode("val_0003")
    spec = EpisodeSpec(episode_id="val_0003", sim=SimConfig(condition="binary"))
    outcome = asyncio.run(play_spec(spec, dataset.scene_of(episode), episode))
    again = asyncio.run(play_spec(spec, dataset.scene_of(episode), episode, AgentResources()))
    assert outcome.condition == "binary"
    assert outcome.events.to_jsonl() == again.events.to_jsonl()
    with pytest.raises(ValueError, match="plays val_0003"):
        asyncio.run(play_spec(spec, dataset.scene_of(episode), dataset.episode("val_0007")))
