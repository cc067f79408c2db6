"""Explore's quiet stops: reached without a clock event, they change no result and no event.

A probe makes every stop wait on the clock (a probe reads the clock at each look), so the
same episode played with and without one must give the same log, actions and graphs.
"""

from __future__ import annotations

import asyncio
import dataclasses
from functools import cache
from typing import Any

import pytest
import simpy

from cpartnr.bench.workload import Workload, scripted_pair
from cpartnr.protocol.conditions import NO_MESSAGE
from cpartnr.sim import skills_move
from cpartnr.sim.config import SimConfig
from cpartnr.sim.engine import run_episode
from cpartnr.sim.outcome import EpisodeOutcome
from cpartnr.sim.runtime import Runtime


@cache
def _workload() -> Workload:
    return Workload.load()


def _play(episode_index: int, config: SimConfig, probe: bool) -> EpisodeOutcome:
    workload = _workload()
    episode = workload.episodes[episode_index]

    def watch(kind: str, rt: Runtime, agent: str) -> None:
        pass

    return asyncio.run(
        run_episode(
            workload.scenes[episode.scene_id],
            episode,
            scripted_pair(),
            config,
            geometry=workload.geometries[episode.scene_id],
            probe=watch if probe else None,
        )
    )


def _fingerprint(outcome: EpisodeOutcome) -> tuple[Any, ...]:
    return (
        outcome.events.to_jsonl(),
        [dataclasses.asdict(a) for a in outcome.actions],
        [dataclasses.asdict(m) for m in outcome.messages],
        dataclasses.asdict(outcome.metrics),
        {a: g.to_text(list_states=True) for a, g in outcome.world_graphs.items()},
    )


CONFIGS = {
    "default": {},
    "interrupts": {"interrupt_on_message": True, "latency": 3},
    "short": {"step_limit": 600, "robot_sees_human": False},
}


@pytest.mark.parametrize("options", CONFIGS.values(), ids=CONFIGS.keys())
def test_quiet_stops_change_nothing(options: dict[str, Any], monkeypatch: Any) -> None:
    quiet = 0
    plain = skills_move._quiet_until

    def counting(rt: Runtime, instant: float) -> bool:
        nonlocal quiet
        found = plain(rt, instant)
        quiet += found
        return found

    monkeypatch.setattr(skills_move, "_quiet_until", counting)
    for index in range(0, 40, 4):
        for condition in (NO_MESSAGE, "traceable"):
            config = SimConfig(condition=condition, **options)
            fast = _play(index, config, probe=False)
            assert _fingerprint(fast) == _fingerprint(_play(index, config, probe=True))
    assert quiet > 0, "no stop was reached between clock events: the test proves nothing"


def test_the_quiet_rule() -> None:
    workload = _workload()
    episode = workload.episodes[0]
    scene, geo = workload.scenes[episode.scene_id], workload.geometries[episode.scene_id]
    env = simpy.Environment()
    rt = Runtime.create(env, scene, geo, episode, SimConfig(step_limit=500))
    assert skills_move._quiet_until(rt, 499)  # nothing scheduled, before the limit
    assert not skills_move._quiet_until(rt, 500)  # the engine stops the clock there
    env.timeout(40)
    assert skills_move._quiet_until(rt, 39)
    assert not skills_move._quiet_until(rt, 40)  # an event at the instant itself
    rt.asking = [object()]
    assert not skills_move._quiet_until(rt, 10)  # an agent waits for its decision now
    rt.asking = []
    rt.probe = lambda kind, runtime, agent: None
    assert not skills_move._quiet_until(rt, 10)
