"""Merging shards: the unsharded run's rows, a directory that reports and resumes; resume keys."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from cpartnr.cli.main import app
from cpartnr.errors import ConfigMismatchError, CpartnrError, InputFileError
from cpartnr.runner.episode import AgentSpec
from cpartnr.runner.merge import MergeConflictError, merge
from cpartnr.runner.resume_key import resume_key, without_shard
from cpartnr.runner.rundir import RESULTS_FILE, RUN_FILE
from cpartnr.runner.shard import ShardSpec
from cpartnr.runner.sweep import SweepRequest, sweep
from cpartnr.sim.config import CONDITIONS, SimConfig
from tests.runner.helpers import comparable

SCRIPTED = AgentSpec("scripted")
CONDS = ("no_message", "opaque", "traceable")


def request(split: Path, **kw: Any) -> SweepRequest:
    return SweepRequest(str(split), CONDS, SCRIPTED, SCRIPTED, limit=24, workers=1, **kw)


@pytest.fixture(scope="module")
def whole(mini_split: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("whole") / "run"
    sweep(request(mini_split, save_events=True), out)
    return out


@pytest.fixture(scope="module")
def shards(mini_split: Path, tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    root = tmp_path_factory.mktemp("shards")
    dirs = [root / f"x-{k}" for k in (1, 2)]
    for k, out in enumerate(dirs, start=1):
        sweep(request(mini_split, save_events=True, shard=ShardSpec(k, 2)), out)
    return dirs


def test_two_merged_shards_are_the_unsharded_run(
    mini_split: Path, whole: Path, shards: list[Path], tmp_path: Path
) -> None:
    sizes = [len(comparable(s)) for s in shards]
    assert sizes == [36, 36]  # 12 episodes x 3 conditions each
    done = merge(shards, tmp_path / "merged")
    assert (done.lines, done.duplicates, done.event_logs) == (72, 0, 72)
    merged = tmp_path / "merged"
    assert comparable(merged) == comparable(whole)
    run_ids = {json.loads(x)["run_id"] for x in (merged / RESULTS_FILE).read_text().splitlines()}
    assert run_ids == {"merged"}
    meta = json.loads((merged / RUN_FILE).read_text())
    assert meta["run_id"] == "merged" and [m["run_id"] for m in meta["merged_from"]] == [
        "x-1",
        "x-2",
    ]
    for log in (whole / "episodes").glob("*/*.jsonl"):
        assert (merged / log.relative_to(whole)).read_bytes() == log.read_bytes()


def test_the_merged_run_reports_and_resumes_running_nothing(
    mini_split: Path, shards: list[Path], tmp_path: Path
) -> None:
    from cpartnr.report import build_report

    merged = tmp_path / "merged"
    merge(shards, merged)
    html = build_report(merged, paper=False)
    assert html.is_file() and "traceable" in (merged / "report" / "report.md").read_text()
    again = sweep(request(mini_split, save_events=True), merged, resume=True)
    assert again.stats.ran == 0 and again.stats.skipped == 72


def test_duplicates_are_dropped_and_a_disagreement_stops_the_merge(
    shards: list[Path], tmp_path: Path
) -> None:
    done = merge([shards[0], shards[0], shards[1]], tmp_path / "dup")
    assert (done.lines, done.duplicates) == (72, 36)
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / RUN_FILE).write_bytes((shards[0] / RUN_FILE).read_bytes())
    lines = (shards[0] / RESULTS_FILE).read_text().splitlines()
    first = json.loads(lines[0])
    first["wall_s"] += 1.0  # wall time may differ
    second = json.loads(lines[1])
    second["sim_steps"] += 1  # a result may not
    (bad / RESULTS_FILE).write_text(json.dumps(first) + "\n" + json.dumps(second) + "\n")
    with pytest.raises(MergeConflictError, match="sim_steps"):
        merge([shards[0], bad], tmp_path / "conflict")
    assert not (tmp_path / "conflict" / RUN_FILE).exists()


def test_runs_of_different_sweeps_are_refused(
    mini_split: Path, shards: list[Path], tmp_path: Path
) -> None:
    other = tmp_path / "other"
    sweep(request(mini_split, sim=SimConfig(range=3.0)), other)
    with pytest.raises(ConfigMismatchError, match=r"sim\.range"):
        merge([shards[0], other], tmp_path / "m")
    with pytest.raises(InputFileError, match=r"run\.json"):
        merge([shards[0], tmp_path / "nothing"], tmp_path / "m2")
    with pytest.raises(CpartnrError, match="is one of the runs to merge"):
        merge(shards, shards[0])
    with pytest.raises(CpartnrError, match="already holds a run"):
        merge(shards, other)


def test_the_merge_command(shards: list[Path], tmp_path: Path) -> None:
    result = CliRunner().invoke(app, ["merge", *map(str, shards), "--out", str(tmp_path / "m")])
    assert result.exit_code == 0, result.output
    assert "72 result lines (0 duplicates dropped), 72 event logs" in result.output
    again = CliRunner().invoke(app, ["merge", *map(str, shards), "--out", str(tmp_path / "m")])
    assert again.exit_code != 0


def config(**changes: Any) -> dict[str, Any]:
    llm = {
        "urls": ["http://gpu1:8000/v1"],
        "model": "m",
        "max_in_flight": 64,
        "timeout_s": 120.0,
        "max_retries": 5,
        "temperature": 0.0,
    }
    base: dict[str, Any] = {
        "split": "val",
        "selection": {"limit": None, "episodes": [], "categories": []},
        "conditions": list(CONDITIONS),
        "sim": {"range": 7.0, "loss_probability": 0.0},
        "llm": llm,
        "workers": 2,
    }
    for path, value in changes.items():
        node = base
        *heads, last = path.split("__")
        for head in heads:
            node = node[head]
        node[last] = value
    return base


def test_the_resume_key_ignores_what_cannot_change_results() -> None:
    key = resume_key(config())
    assert resume_key(config(llm__urls=["http://gpu7:9000/v1", "http://gpu8:9000/v1"])) == key
    assert resume_key(config(llm__max_in_flight=8)) == key
    assert resume_key(config(llm__timeout_s=5.0, llm__max_retries=0, workers=16)) == key
    assert resume_key({**config(), "executor": "ray", "ray_address": "head:6379"}) == key
    assert resume_key({**config(), "shard": "3/8"}) == key
    assert resume_key(config(sim__range=3.0)) != key
    assert resume_key(config(llm__model="other")) != key
    assert resume_key(config(llm__temperature=0.7)) != key
    assert "shard" not in without_shard({**config(), "shard": "1/2"})
    original = config()
    resume_key(original)
    assert original["llm"]["urls"] == ["http://gpu1:8000/v1"]  # the input is left alone


def test_merge_needs_a_directory(tmp_path: Path) -> None:
    empty: Sequence[Path] = ()
    with pytest.raises(CpartnrError, match="at least one"):
        merge(empty, tmp_path / "m")
