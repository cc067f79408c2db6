"""The oracle pipeline of the runner: run directory rules, row order, the cache folder."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cpartnr.cli.main import app, main
from cpartnr.errors import ConfigMismatchError
from cpartnr.paths import CACHE_ENV
from cpartnr.planning.cache import default_cache_dir
from cpartnr.runner.oracle import OracleOptions, OracleRequest, load_pairs, run_oracle
from cpartnr.runner.records import ResultRecord
from cpartnr.runner.rundir import RunDir

DATA = Path(__file__).resolve().parents[1] / "data"
CATALOGUE = Path(__file__).resolve().parents[1] / "planning" / "data" / "catalogue.jsonl"
SCENE = DATA / "tiny_scene.json"
IDS = ("cat_move", "cat_next_to", "cat_unsolvable_within_table")


def _request(out: Path | None, **options: object) -> OracleRequest:
    pairs, checksum = load_pairs(None, SCENE, CATALOGUE, IDS)
    opts = OracleOptions(**{"cache": None, "replay": True, **options})  # type: ignore[arg-type]
    return OracleRequest(pairs, checksum, opts, out=out)


def _lines(out: Path) -> list[ResultRecord]:
    text = (out / "results.jsonl").read_text(encoding="utf-8")
    return [ResultRecord.model_validate_json(line) for line in text.splitlines()]


def test_rows_come_in_order_and_a_rerun_skips_the_finished(tmp_path: Path) -> None:
    out = tmp_path / "run"
    rows = run_oracle(_request(out))
    assert [r["episode_id"] for r in rows] == list(IDS)
    assert [r["status"] for r in rows] == ["solved", "solved", "unsolvable"]
    skipped: list[int] = []
    again = run_oracle(_request(out), on_skip=skipped.append)
    assert skipped == [2] and [r["episode_id"] for r in again] == ["cat_unsolvable_within_table"]
    # As on a sweep's resume, the error line was dropped before the episode ran again.
    assert sorted(r.episode_id for r in _lines(out)) == sorted(IDS)


def test_another_configuration_is_refused_naming_the_field(tmp_path: Path) -> None:
    out = tmp_path / "run"
    run_oracle(_request(out, replay=False))
    with pytest.raises(ConfigMismatchError, match="search"):
        run_oracle(_request(out, search="lmcut", replay=False))


def test_lines_added_to_a_sweeps_run_keep_their_own_configuration(tmp_path: Path) -> None:
    out = tmp_path / "ablation"
    checksum = _request(None).checksum
    RunDir.open(out, {"agents": "scripted"}, resume=False, dataset_checksum=checksum).close()
    run_oracle(_request(out, replay=False))
    meta = json.loads((out / "run.json").read_text(encoding="utf-8"))
    assert meta["config"] == {"agents": "scripted"}
    assert meta["oracle"]["search"] == "lama-first" and meta["oracle"]["dataset_checksum"]
    with pytest.raises(ConfigMismatchError, match=r"oracle\.time_limit"):
        run_oracle(_request(out, time_limit=5.0, replay=False))
    same = run_oracle(_request(out, replay=False))  # the same options: accepted, resumed
    assert [r["episode_id"] for r in same] == ["cat_unsolvable_within_table"]
    other = tmp_path / "other-data"
    RunDir.open(other, {"agents": "scripted"}, resume=False, dataset_checksum="0" * 64).close()
    with pytest.raises(ConfigMismatchError, match=r"oracle\.dataset_checksum"):
        run_oracle(_request(other, replay=False))


def test_a_refused_configuration_is_one_line_and_exit_code_2(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    run_oracle(_request(out, replay=False))
    args = ["oracle", "--scene", str(SCENE), "--episodes", str(CATALOGUE), "--no-cache"]
    args += ["--episode-id", "cat_move", "--out", str(out), "--search", "wastar"]
    monkeypatch.setattr(sys, "argv", ["cpartnr", *args])
    with pytest.raises(SystemExit) as exc:
        main()
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "search" in err and len(err.strip().splitlines()) == 1


def test_the_cache_lives_in_the_user_cache_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv(CACHE_ENV)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert default_cache_dir() == tmp_path / "xdg" / "cpartnr" / "oracle"
    monkeypatch.chdir(tmp_path)
    args = ["oracle", "--scene", str(SCENE), "--episodes", str(CATALOGUE)]
    result = CliRunner().invoke(app, [*args, "--episode-id", "cat_move", "--json"])
    assert result.exit_code == 0, result.output
    assert len(list(default_cache_dir().glob("*.json"))) == 1
    assert not (tmp_path / ".cache").exists()
    mine = tmp_path / "mine"
    again = CliRunner().invoke(app, [*args, "--episode-id", "cat_move", "--cache", str(mine)])
    assert again.exit_code == 0 and len(list(mine.glob("*.json"))) == 1
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert default_cache_dir() == tmp_path / "home" / ".cache" / "cpartnr" / "oracle"
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "own"))
    assert default_cache_dir() == tmp_path / "own" / "oracle"


def test_a_carried_walk_is_scheduled_as_the_simulator_scores_it() -> None:
    """val_0070: carrying the vase through the dining room satisfies ``is_in_room`` early.

    The schedule knows it (a carried walk writes the object, and its own evaluation reports
    each room the walk enters, as the simulator does), so the vase's walk waits for the
    wallets of the proposition that must come first, and the parallel schedule is played
    as planned: the replay succeeds and ends at the makespan.
    """
    import asyncio

    from cpartnr.planning import build_schedule, compile_task
    from cpartnr.planning.schedule import carried
    from cpartnr.runner.oracle import oracle_row

    (pair,), _ = load_pairs("val", None, None, ["val_0070"])
    row = asyncio.run(oracle_row(*pair, OracleOptions(cache=None)))
    assert row["status"] == "solved" and row["sim_success"] is True
    assert row["schedule"] == "parallel" and row["sim_steps"] == row["makespan_steps"]
    agents = {a["agent"] for a in row["plan"]}
    assert agents == {"agent_0", "agent_1"}
    from cpartnr.planning import solve_episode

    result = solve_episode(*pair)
    schedule = build_schedule(compile_task(*pair), result.plan)
    walks = [
        a
        for a, held in zip(schedule.actions, carried(result.plan), strict=True)
        if held is not None and held.startswith("vase") and a.step.name == "navigate"
    ]
    assert walks and any(w.after for w in walks)


def test_lines_of_an_older_oracle_are_refused_saying_how_to_resume(tmp_path: Path) -> None:
    out = tmp_path / "ablation"
    RunDir.open(
        out, {"agents": "scripted"}, resume=False, dataset_checksum=_request(None).checksum
    ).close()
    run_oracle(_request(out, replay=False))
    run_file = out / "run.json"
    meta = json.loads(run_file.read_text(encoding="utf-8"))
    del meta["oracle"]["oracle_version"]  # as a run directory made before the version tag
    run_file.write_text(json.dumps(meta), encoding="utf-8")
    with pytest.raises(ConfigMismatchError, match=r"oracle\.oracle_version.*--no-oracle"):
        run_oracle(_request(out, replay=False))
