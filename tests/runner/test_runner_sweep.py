"""Sweeps: determinism across runs and executors, and resume after a kill -9."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cpartnr.errors import CpartnrError, UnknownNameError
from cpartnr.runner.episode import AgentSpec, EpisodeRunner, Task, registry_factory
from cpartnr.runner.executor import AsyncExecutor, InlineExecutor, ProcessExecutor
from cpartnr.runner.rundir import RESULTS_FILE
from cpartnr.runner.sweep import SweepRequest, plan_tasks, select_episodes, sweep
from cpartnr.sim.config import CONDITIONS, SimConfig
from cpartnr.tasks.dataset import load_dataset
from tests.runner.helpers import comparable

SCRIPTED = AgentSpec("scripted")


def request(split: Path, workers: int, **kw: object) -> SweepRequest:
    return SweepRequest(str(split), CONDITIONS, SCRIPTED, SCRIPTED, workers=workers, **kw)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def reference(mini_split: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An uninterrupted two-worker ablation of the mini split."""
    out = tmp_path_factory.mktemp("reference") / "run"
    outcome = sweep(request(mini_split, 2), out)
    assert outcome.stats.ran == 60 * len(CONDITIONS) and outcome.stats.errors == 0
    return out


def test_the_same_sweep_twice_gives_the_same_results(
    mini_split: Path, reference: Path, tmp_path: Path
) -> None:
    sweep(request(mini_split, 2), tmp_path / "again")
    assert comparable(tmp_path / "again") == comparable(reference)


def test_inline_and_process_executors_agree(
    mini_split: Path, reference: Path, tmp_path: Path
) -> None:
    sweep(request(mini_split, 1), tmp_path / "inline")
    assert comparable(tmp_path / "inline") == comparable(reference)
    lines = (tmp_path / "inline" / RESULTS_FILE).read_text().splitlines()
    # inline keeps the planned order: episode-major, conditions in the paper's order
    first = [json.loads(x)["condition"] for x in lines[: len(CONDITIONS)]]
    assert first == list(CONDITIONS)


def test_the_async_executor_plays_many_episodes_at_once(mini_split: Path) -> None:
    dataset = load_dataset(mini_split)
    episodes = {e.episode_id: e for e in dataset.episodes[:6]}
    make = registry_factory(SCRIPTED, SCRIPTED)

    def runner(_: object = None) -> EpisodeRunner:
        return EpisodeRunner(dataset.scenes, episodes, SimConfig(), make, "r", "scripted")

    tasks = plan_tasks(list(episodes.values()), CONDITIONS)

    async def collect(executor: InlineExecutor | AsyncExecutor) -> list[str]:
        return sorted([f.line async for f in executor.results(tasks)])

    def strip(lines: list[str]) -> list[dict[str, object]]:
        return [{**json.loads(x), "wall_s": 0} for x in lines]

    inline = asyncio.run(collect(InlineExecutor(runner)))
    many = asyncio.run(collect(AsyncExecutor(runner, max_in_flight=8)))
    assert strip(many) == strip(inline) and len(many) == len(tasks)


def test_process_executor_reports_a_worker_failure(mini_split: Path) -> None:
    dataset = load_dataset(mini_split)
    runner = EpisodeRunner(
        dataset.scenes, {}, SimConfig(), registry_factory(SCRIPTED, SCRIPTED), "r", "scripted"
    )
    executor = ProcessExecutor(lambda: runner, workers=2)
    executor.start()

    async def drain() -> None:
        async for _ in executor.results([Task("no_such_episode", "opaque")] * 4):
            pass

    try:
        with pytest.raises(RuntimeError, match="KeyError"):
            asyncio.run(drain())
    finally:
        executor.close()


def test_selection_by_id_category_and_limit(mini_split: Path) -> None:
    episodes = load_dataset(mini_split).episodes
    ids = (episodes[3].episode_id, episodes[1].episode_id)
    assert [e.episode_id for e in select_episodes(episodes, episode_ids=ids)] == list(ids)
    spatial = select_episodes(episodes, categories=("spatial",), limit=2)
    assert len(spatial) == 2 and all("spatial" in e.categories for e in spatial)
    with pytest.raises(UnknownNameError, match="no episode 'nope'"):
        select_episodes(episodes, episode_ids=("nope",))
    with pytest.raises(UnknownNameError, match="unknown category"):
        select_episodes(episodes, categories=("fun",))
    plain = next(e for e in episodes if e.categories == ("constraint_free",))
    with pytest.raises(CpartnrError, match="leaves no episode"):
        select_episodes(episodes, episode_ids=(plain.episode_id,), categories=("spatial",))


def _command(split: Path, out: Path, *extra: str) -> list[str]:
    return [
        sys.executable, "-m", "cpartnr", "ablate", "--split", str(split), "--out", str(out),
        "--workers", "2", "--no-oracle", "--no-report", *extra,
    ]  # fmt: skip


def test_a_sweep_killed_part_way_and_resumed_equals_an_uninterrupted_one(
    mini_split: Path, reference: Path, tmp_path: Path
) -> None:
    out = tmp_path / "killed"
    results = out / RESULTS_FILE
    proc = subprocess.Popen(
        _command(mini_split, out),
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    total = 60 * len(CONDITIONS)
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline:
            if results.exists() and results.read_bytes().count(b"\n") >= 20:
                break
            time.sleep(0.005)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its workers: our own process group
        proc.wait()
    written = results.read_bytes().count(b"\n")
    assert 20 <= written < total, "the kill must land part-way through the sweep"
    done = subprocess.run(_command(mini_split, out, "--resume"), capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    lines = results.read_text().splitlines()
    keys = [(d["episode_id"], d["condition"]) for d in map(json.loads, lines)]
    assert len(keys) == len(set(keys)) == total  # no line lost, none doubled
    assert comparable(out) == comparable(reference)
