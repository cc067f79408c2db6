"""The Ray executor: the fork executor's results, event logs and in-flight limit, on Ray actors."""

from __future__ import annotations

import asyncio
import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from cpartnr.runner.episode import AgentSpec, Finished, Task
from cpartnr.runner.ray_executor import RayExecutor, RunnerSpec, split_in_flight
from cpartnr.runner.rundir import RESULTS_FILE
from cpartnr.runner.sweep import SweepRequest, plan_tasks, sweep
from cpartnr.sim.config import SimConfig
from cpartnr.tasks.dataset import load_dataset
from tests.runner.helpers import comparable_lines

pytestmark = pytest.mark.slow  # a local Ray instance takes 10-20 s to start here
SCRIPTED = AgentSpec("scripted")
CONDS = ("no_message", "traceable")


@pytest.fixture(scope="module")
def ray_instance() -> Iterator[Any]:
    """A local Ray instance for this module (two CPUs, no dashboard, nothing sent out)."""
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield ray
    ray.shutdown()


def play(executor: RayExecutor, tasks: list[Task]) -> list[Finished]:
    async def go() -> list[Finished]:
        return [f async for f in executor.results(tasks)]

    executor.start()
    try:
        return asyncio.run(go())
    finally:
        executor.close()


def test_ray_results_and_event_logs_equal_the_fork_executors(
    ray_instance: Any, tmp_path: Path
) -> None:
    request = SweepRequest("val", CONDS, SCRIPTED, SCRIPTED, limit=40, workers=2, save_events=True)
    fork = sweep(request, tmp_path / "run")
    assert fork.stats.ran == 80 and fork.stats.errors == 0
    ids = tuple(e.episode_id for e in load_dataset("val").episodes[:40])
    events = tmp_path / "ray-events"
    spec = RunnerSpec("val", ids, SimConfig(), SCRIPTED, SCRIPTED, "run", "scripted", events)
    executor = RayExecutor(spec, num_cpus=2, chunk_size=7)
    got = play(executor, plan_tasks(fork.episodes, CONDS))
    assert len(got) == 80 and len({f.key for f in got}) == 80
    lines = (tmp_path / "run" / RESULTS_FILE).read_text().splitlines()
    assert comparable_lines([f.line for f in got], ("wall_s",)) == comparable_lines(
        lines, ("wall_s",)
    )
    logs = sorted(p.relative_to(events) for p in events.glob("*/*.jsonl"))
    assert len(logs) == 80
    for rel in logs[::9]:
        assert (events / rel).read_bytes() == (tmp_path / "run" / "episodes" / rel).read_bytes()
    assert executor.actors == 0  # closed: the actors are gone, Ray (the fixture's) stays up
    assert ray_instance.is_initialized()


def test_a_failing_actor_reaches_the_caller(ray_instance: Any) -> None:
    spec = RunnerSpec("val", ("no-such-episode",), SimConfig(), SCRIPTED, SCRIPTED, "r", "s")
    with pytest.raises(RuntimeError, match="a Ray worker failed"):
        play(RayExecutor(spec, num_cpus=1), [Task("no-such-episode", "opaque")])


def test_the_in_flight_limit_is_divided_over_the_actors() -> None:
    assert split_in_flight(64, 2) == [32, 32]
    assert split_in_flight(5, 2) == [3, 2]
    assert split_in_flight(1, 2) == [1]  # never more actors than requests in flight
    assert sum(split_in_flight(7, 3)) == 7


def test_llm_agents_on_ray_keep_the_cluster_wide_in_flight_limit(ray_instance: Any) -> None:
    from cpartnr.bench.stub_server import StubProcess
    from cpartnr.llm.options import LLMOptions

    episodes = load_dataset("val").episodes[:6]
    ids = tuple(e.episode_id for e in episodes)
    with StubProcess(delay_ms=40) as stub:
        llm = LLMOptions(urls=[stub.url], model="stub", max_in_flight=3)
        sim = SimConfig(max_planning_cycles=3)
        spec = RunnerSpec("val", ids, sim, AgentSpec("llm"), AgentSpec("llm"), "r", "llm", llm=llm)
        executor = RayExecutor(spec, num_cpus=2, chunk_size=3)
        got = play(executor, plan_tasks(episodes, ("opaque",)))
        stats = stub.stats()
    assert len(got) == 6 and all(f.ok for f in got)
    assert stats["answered"] > 0 and stats["max_in_flight"] <= 3
    assert {json.loads(f.line)["llm"]["calls"] > 0 for f in got} == {True}


def test_the_embedded_llm_server_is_refused_on_ray() -> None:
    from cpartnr.errors import CpartnrError
    from cpartnr.llm.options import LLMOptions
    from cpartnr.runner.ray_executor import ray_executor_for

    llm = AgentSpec("llm")
    request = SweepRequest("val", ("opaque",), llm, llm, llm=LLMOptions(local=True))
    episodes = load_dataset("val").episodes[:2]
    with pytest.raises(CpartnrError, match="--llm local would start one embedded server"):
        ray_executor_for(request, episodes, "r", None)
    scripted = SweepRequest("val", ("opaque",), SCRIPTED, SCRIPTED)
    executor = ray_executor_for(scripted, episodes, "r", None, num_cpus=1)
    assert isinstance(executor, RayExecutor) and executor.actors == 0  # nothing started yet
