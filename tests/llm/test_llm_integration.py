"""The real embedded server (SmolLM2-135M via llama.cpp): episodes end to end, then a replay.

Two episodes, two conditions and two action modes with real completions and a small cycle
budget (the robot is the LLM agent and the human is absent, which halves the calls on two
shared cores): four of the eight runs of the whole product, chosen so that every pair of a
mode, a condition and an episode comes once; then the same again from the cache alone (the
client points at a closed port, so any miss would fail) must give byte-identical episodes.
"""

from __future__ import annotations

import asyncio
import itertools
import json
from pathlib import Path
from typing import Any

import pytest

from cpartnr.agents.llm.agent import LLMAgent, make_llm_agent
from cpartnr.io import load_json_model
from cpartnr.llm.client import LLMClient, open_llm
from cpartnr.llm.options import LLMOptions
from cpartnr.llm.server import free_port
from cpartnr.protocol.agent import ROBOT
from cpartnr.scene.models import Scene
from cpartnr.sim.config import SimConfig
from cpartnr.sim.engine import run_episode
from cpartnr.tasks.models import load_episodes

pytestmark = pytest.mark.integration

DATA = Path(__file__).resolve().parents[1] / "data"
EPISODES = ("tiny_move", "tiny_inside")
CONDITIONS = ("no_message", "causal")
MODES = ("react", "constrained")
CYCLES = 2
RUNS = (
    ("react", "no_message", "tiny_move"),
    ("react", "causal", "tiny_inside"),
    ("constrained", "no_message", "tiny_inside"),
    ("constrained", "causal", "tiny_move"),
)
"""Mode, condition, episode: each pair of two of them once (a covering of the product)."""


async def play_all(client: LLMClient, options: LLMOptions) -> dict[str, Any]:
    """Every run of RUNS; what each produced, as plain data."""
    scene = load_json_model(Scene, DATA / "tiny_scene.json")
    episodes = {e.episode_id: e for e in load_episodes(DATA / "tiny_episodes.jsonl")}
    out: dict[str, Any] = {}
    for mode, condition, episode_id in RUNS:
        opts = options.model_copy(update={"action_mode": mode})
        agents = {ROBOT: make_llm_agent(ROBOT, client=client, options=opts)}
        config = SimConfig(condition=condition, max_planning_cycles=CYCLES)
        outcome = await run_episode(scene, episodes[episode_id], agents, config)
        out[f"{mode}/{condition}/{episode_id}"] = summary(outcome, agents)
    return out


def summary(outcome: Any, agents: dict[str, LLMAgent]) -> dict[str, Any]:
    # The engine drains every call into the event log (a replay logs the stored latency).
    calls = [e.model_dump(mode="json") for e in outcome.events if e.kind == "llm_call"]
    usage = [agent.usage() for agent in agents.values()]
    return {
        "error": outcome.error,
        "play": outcome.to_dict(),
        "events": outcome.events.to_jsonl(),
        "calls": calls,
        "cached": [u.cache_hits for u in usage],
        "calls_made": [u.calls for u in usage],
        "parse_errors": sum(u.parse_errors for u in usage),
        "tokens": sum(u.prompt_tokens + u.completion_tokens for u in usage),
    }


def test_the_runs_cover_every_pair_of_mode_condition_and_episode() -> None:
    axes = (MODES, CONDITIONS, EPISODES)
    for (i, first), (j, second) in itertools.combinations(enumerate(axes), 2):
        assert {(run[i], run[j]) for run in RUNS} == set(itertools.product(first, second))
    assert all(run in itertools.product(*axes) for run in RUNS)


def test_real_episodes_run_to_the_end_and_replay_byte_for_byte(tmp_path: Path) -> None:
    options = LLMOptions(
        local=True,
        max_tokens=48,
        cache_path=tmp_path / "cache.sqlite",
        max_retries=1,
        schema_format="json_object",  # the replay, not local, must send the same requests
        keep_cut_answers=True,  # 48 tokens cut most answers: the replay needs them all
    )

    async def live() -> dict[str, Any]:
        async with open_llm(options) as client:
            return await play_all(client, options)

    async def replay() -> dict[str, Any]:
        dead = options.model_copy(
            update={"local": False, "urls": [f"http://127.0.0.1:{free_port()}"], "max_retries": 0}
        )
        async with LLMClient(dead) as client:
            return await play_all(client, dead)

    first = asyncio.run(live())
    second = asyncio.run(replay())
    assert len(first) == len(RUNS)
    for key, run in first.items():
        assert run["error"] is None, key
        assert run["calls"], key
        cycles = run["play"]["metrics"]["planning_cycles"]
        assert len(run["calls"]) == cycles[ROBOT] and 1 <= cycles[ROBOT] <= CYCLES + 1
        assert all(c["output"] is not None for c in run["calls"])
        assert run["tokens"] > 0
        assert not any(run["cached"]), key
    for key, run in second.items():
        assert run["cached"] == run["calls_made"], key  # every call answered by the cache
        strip = {k: v for k, v in run.items() if k != "cached"}
        live_run = {k: v for k, v in first[key].items() if k != "cached"}
        assert json.dumps(strip, sort_keys=True) == json.dumps(live_run, sort_keys=True), key
