"""The Python API: sweeps and episodes from a script or a notebook, and what they leave."""

from __future__ import annotations

import asyncio
import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

import cpartnr
from cpartnr.errors import CpartnrError, InputFileError
from cpartnr.protocol.actions import Action
from cpartnr.protocol.agent import AgentUsage, EpisodeView, Observation


def _lines(path: Path) -> list[dict[str, Any]]:
    text = (path / "results.jsonl").read_text(encoding="utf-8")
    return [json.loads(line) for line in text.splitlines()]


async def test_asweep_writes_results_and_events(tmp_path: Path) -> None:
    out = tmp_path / "a"
    outcome = await cpartnr.asweep(
        split="val", limit=2, out=out, condition=["opaque", "causal"], save_events=True,
        workers=1, view_radius=4.0,
    )  # fmt: skip
    assert outcome.path == out and outcome.stats.ran == 4
    frame = cpartnr.load_results(out)
    assert sorted(set(frame["condition"])) == ["causal", "opaque"] and len(frame) == 4
    events = cpartnr.load_events(out)
    assert list(events.columns[:6]) == ["episode_id", "condition", "seq", "step", "kind", "agent"]
    assert set(events["condition"]) == {"opaque", "causal"}
    assert {"action_started", "observation", "episode_ended"} <= set(events["kind"])
    one = cpartnr.load_events(out, episode_id=frame["episode_id"][0], condition="causal")
    assert (
        set(one["episode_id"]) == {frame["episode_id"][0]}
        and (one["seq"].diff().dropna() == 1).all()
    )
    ended = one[one["kind"] == "episode_ended"]
    row = frame[(frame["episode_id"] == frame["episode_id"][0]) & (frame["condition"] == "causal")]
    assert bool(ended["success"].iloc[0]) == bool(row["success"].iloc[0])


async def test_the_sync_sweep_works_inside_a_running_loop(tmp_path: Path) -> None:
    asyncio.get_running_loop()
    outcome = cpartnr.sweep(split="val", limit=1, out=tmp_path / "b", workers=1)
    assert [r["condition"] for r in _lines(outcome.path)] == ["opaque"]


def test_a_sweep_over_worker_processes_from_a_thread(tmp_path: Path) -> None:
    async def main() -> Any:
        return await cpartnr.asweep(limit=3, condition="all", out=tmp_path / "c", workers=2)

    outcome = asyncio.run(main())
    assert len(_lines(outcome.path)) == 15


def test_a_bad_value_is_the_command_lines_sentence(tmp_path: Path) -> None:
    out = tmp_path / "d"
    with pytest.raises(CpartnrError, match=r"^--view-radius: Input should be greater than 0"):
        cpartnr.sweep(limit=1, out=out, view_radius=-1)
    with pytest.raises(CpartnrError, match=r"^--condition: "):
        cpartnr.sweep(limit=1, out=out, condition=["opaque", "loud"])
    with pytest.raises(CpartnrError, match="unknown option 'viewradius'"):
        cpartnr.sweep(limit=1, out=out, viewradius=3)
    with pytest.raises(CpartnrError, match="cannot play a sweep"):
        cpartnr.sweep(limit=1, out=out, robot="oracle")
    assert not out.exists()


def test_a_failure_after_the_directory_was_made_leaves_none(tmp_path: Path) -> None:
    out = tmp_path / "deep" / "e"
    with pytest.raises(CpartnrError, match="unknown scripted agent option"):
        cpartnr.sweep(limit=1, out=out, workers=1, robot_options={"nonsense": 1})
    assert not out.exists() and not out.parent.exists()
    retry = cpartnr.sweep(limit=1, out=out, workers=1)  # not refused as a half-made run
    assert len(_lines(retry.path)) == 1


def test_a_start_that_fails_inside_the_made_directory_leaves_none(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def broken(*args: object, **kwargs: object) -> object:
        assert (out / "run.json").exists()  # the directory was made and written
        raise RuntimeError("planning broke")

    monkeypatch.setattr("cpartnr.runner.sweep.plan_tasks", broken)
    out = tmp_path / "deeper" / "f"
    with pytest.raises(RuntimeError, match="planning broke"):
        cpartnr.sweep(limit=1, out=out, workers=1)
    assert not out.exists() and not out.parent.exists()


class _Raises:
    kind = "raises"

    def reset(self, view: EpisodeView) -> None:
        pass

    async def act(self, observation: Observation) -> Action:
        raise RuntimeError("this agent has a bug")

    def usage(self) -> AgentUsage:
        return AgentUsage()


def _raises(agent_id: str, **options: Any) -> _Raises:
    return _Raises()


@pytest.fixture
def own_registry(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """Kinds registered by a test are gone after it (other tests list the registry)."""
    from cpartnr import api
    from cpartnr.agents import registry

    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    monkeypatch.setattr(api, "_CUSTOM", set())
    yield
    vars(api).pop("_agent_test_api_raises", None)


@pytest.mark.usefixtures("own_registry")
def test_an_agent_that_raises_fails_its_own_episode(tmp_path: Path) -> None:
    cpartnr.register_agent("test_api_raises", _raises)
    cpartnr.register_agent("test_api_raises", _raises)  # a re-run cell replaces it
    out = tmp_path / "f"
    outcome = cpartnr.sweep(limit=2, out=out, workers=1, robot="test_api_raises")
    lines = _lines(outcome.path)
    assert [line["status"] for line in lines] == ["error", "error"]
    assert lines[0]["error"] == "the episode raised RuntimeError: this agent has a bug"
    assert outcome.stats.errors == 2
    assert (out / "errors.log").read_text().count("RuntimeError: this agent has a bug") >= 2


@pytest.mark.usefixtures("own_registry")
def test_register_agent_refuses_a_taken_name() -> None:
    with pytest.raises(CpartnrError, match="already registered"):
        cpartnr.register_agent("scripted", _raises)
    with pytest.raises(CpartnrError, match="agent kind"):
        cpartnr.register_agent("has space", _raises)
    from cpartnr.agents import registry

    assert "has space" not in registry.kinds()


async def test_run_episode_and_play_episode_agree() -> None:
    from cpartnr.agents.scripted import make_scripted
    from cpartnr.sim.config import SimConfig
    from cpartnr.sim.engine import run_episode

    dataset = cpartnr.load_split("val")
    episode = dataset.episode("val_0003")
    agents = {aid: make_scripted(aid) for aid in ("agent_0", "agent_1")}
    config = SimConfig(condition="binary", range=3.0)
    expected = await run_episode(dataset.scene_of(episode), episode, agents, config)
    got = await cpartnr.run_episode("val_0003", condition="binary", range=3.0)
    again = cpartnr.play_episode("val_0003", condition="binary", range=3.0)  # inside a loop
    assert got.metrics == expected.metrics == again.metrics
    assert got.events == expected.events
    solo = cpartnr.play_episode("val_0003", human=None, record_events=False)
    assert solo.metrics.planning_cycles["agent_0"] > 0


def test_play_episode_validates_like_play() -> None:
    with pytest.raises(CpartnrError, match=r"^--latency: "):
        cpartnr.play_episode("val_0003", latency=-2)
    with pytest.raises(CpartnrError, match="no episode"):
        cpartnr.play_episode("val_9999")


def test_load_events_needs_event_logs(tmp_path: Path) -> None:
    outcome = cpartnr.sweep(limit=1, out=tmp_path / "g", workers=1, save_events=False)
    with pytest.raises(InputFileError, match="save_events=True"):
        cpartnr.load_events(outcome.path)
    with pytest.raises(InputFileError, match="no such run directory"):
        cpartnr.load_events(tmp_path / "nothing")


def test_import_cpartnr_stays_light() -> None:
    code = (
        "import sys, cpartnr; print(sorted({'pandas', 'simpy', 'pydantic'} & set(sys.modules)));"
        "print(callable(cpartnr.load_split))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.split("\n")[:2] == ["[]", "True"]
