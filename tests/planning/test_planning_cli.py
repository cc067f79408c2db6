"""``cpartnr oracle`` end to end on the catalogue of the tiny house."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cpartnr.cli.main import app, main
from cpartnr.runner.records import ResultRecord

DATA = Path(__file__).resolve().parents[1] / "data"
CATALOGUE = Path(__file__).resolve().parent / "data" / "catalogue.jsonl"
FILES = ["--scene", str(DATA / "tiny_scene.json"), "--episodes", str(CATALOGUE)]
FIELDS = {
    "episode_id",
    "status",
    "plan",
    "plan_length",
    "cost_steps",
    "makespan_steps",
    "robot_share",
    "solve_s",
    "sim_success",
}
runner = CliRunner()


def _rows(output: str) -> list[dict[str, object]]:
    return [json.loads(line) for line in output.splitlines() if line.startswith("{")]


def test_json_rows_carry_the_bound_and_the_replay(tmp_path: Path) -> None:
    args = ["oracle", *FILES, "--episode-id", "cat_temporal", "--json", "--cache", str(tmp_path)]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    (row,) = _rows(result.output)
    assert set(row) >= FIELDS
    assert row["status"] == "solved" and row["sim_success"] is True
    assert row["plan_length"] == len(row["plan"])  # type: ignore[arg-type]
    assert row["makespan_steps"] <= row["cost_steps"]  # type: ignore[operator]
    assert row["sim_steps"] >= row["makespan_steps"]  # type: ignore[operator]


def test_results_go_to_a_run_directory_as_oracle_lines(tmp_path: Path) -> None:
    out = tmp_path / "run"
    ids = ["--episode-id", "cat_move", "--episode-id", "cat_unsolvable_within_table"]
    args = ["oracle", *FILES, *ids, "--out", str(out), "--cache", str(tmp_path / "c")]
    first = runner.invoke(app, args)
    assert first.exit_code == 1  # one episode is unsolvable
    assert "cat_unsolvable_within_table: unsolvable" in first.output
    lines = (out / "results.jsonl").read_text().splitlines()
    records = {r.episode_id: r for r in map(ResultRecord.model_validate_json, lines)}
    solved = records["cat_move"]
    assert (solved.agents, solved.condition, solved.status, solved.success) == (
        "oracle",
        "oracle",
        "ok",
        True,
    )
    assert solved.makespan_steps and solved.plan_length == 4 and solved.solve_s is not None
    assert solved.sim_steps >= solved.makespan_steps
    assert records["cat_unsolvable_within_table"].status == "error"
    assert (out / "run.json").exists()
    again = runner.invoke(app, args)
    assert "1 episodes already have oracle results" in again.output, again.output
    # As on a runner's resume, the error line is dropped and that episode runs again.
    again_ids = [
        ResultRecord.model_validate_json(x).episode_id
        for x in (out / "results.jsonl").read_text().splitlines()
    ]
    assert sorted(again_ids) == ["cat_move", "cat_unsolvable_within_table"]


def test_two_workers_give_the_rows_of_one(tmp_path: Path) -> None:
    ids = [
        "--episode-id",
        "cat_move",
        "--episode-id",
        "cat_next_to",
        "--episode-id",
        "cat_same_arg",
    ]
    base = ["oracle", *FILES, *ids, "--json", "--no-cache"]
    one = _rows(runner.invoke(app, base).output)
    two = _rows(runner.invoke(app, [*base, "--workers", "2"]).output)
    strip = ("solve_s", "wall_s")
    assert [{k: v for k, v in r.items() if k not in strip} for r in one] == [
        {k: v for k, v in r.items() if k not in strip} for r in two
    ]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["oracle", "val", *FILES], "give a dataset, or both --scene and --episodes"),
        (["oracle", *FILES, "--planner", "ff"], "'ff' is not one of"),
        (["oracle", *FILES, "--episode-id", "nope"], "no episode 'nope'"),
        (["oracle", "--scene", "missing.json", "--episodes", str(CATALOGUE)], "missing.json"),
    ],
)
def test_bad_input_is_one_line_and_exit_code_2(
    args: list[str],
    message: str,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.setattr(sys, "argv", ["cpartnr", *args])
    with pytest.raises(SystemExit) as exc:
        main()
    err = capsys.readouterr().err
    assert exc.value.code == 2 and err.startswith("error: ") and message in err
    assert len(err.strip().splitlines()) == 1
