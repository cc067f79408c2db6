"""``cpartnr tasks generate|verify|show|stats`` end to end."""

from __future__ import annotations

import json
import sys
import types
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cpartnr.cli.main import app, main

runner = CliRunner()


def run_main(
    args: list[str], monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> tuple[int, str, str]:
    """Run the console entry point (which maps CpartnrError to exit code 2)."""
    monkeypatch.setattr(sys, "argv", ["cpartnr", *args])
    with pytest.raises(SystemExit) as exc:
        main()
    out = capsys.readouterr()
    return int(exc.value.code or 0), out.out, out.err


def test_generate_verify_show_stats_a_train_split(tmp_path: Path) -> None:
    out = tmp_path / "train"
    made = runner.invoke(
        app,
        [
            "tasks",
            "generate",
            "--split",
            "train",
            "--count",
            "25",
            "--houses",
            "2",
            "--out",
            str(out),
        ],
    )
    assert made.exit_code == 0, made.output
    assert "wrote 2 scenes and 25 episodes" in made.output
    assert sorted(p.name for p in (out / "scenes").iterdir()) == [
        "train_house_00.json",
        "train_house_01.json",
    ]
    assert len((out / "episodes.jsonl").read_text().splitlines()) == 25
    checked = runner.invoke(app, ["tasks", "verify", str(out)])
    assert checked.exit_code == 0 and checked.output.startswith("ok:")
    shown = runner.invoke(app, ["tasks", "show", "train_0003", "--path", str(out)])
    assert shown.exit_code == 0, shown.output
    first = json.loads((out / "episodes.jsonl").read_text().splitlines()[3])
    assert f"Instruction: {first['instruction']}" in shown.output
    assert "Evaluation:\n  0. " in shown.output and "House train_house_0" in shown.output
    assert "Agent agent_0 (robot) starts in" in shown.output
    stats = runner.invoke(app, ["tasks", "stats", str(out), "--json"])
    data = json.loads(stats.output)
    assert data["scenes"] == 2 and data["episodes"] == 25
    assert sum(data["category_combos"].values()) == 25


def test_verify_prints_one_line_per_problem_and_exits_2(tmp_path: Path) -> None:
    out = tmp_path / "t"
    assert (
        runner.invoke(
            app,
            [
                "tasks",
                "generate",
                "--split",
                "t",
                "--count",
                "5",
                "--houses",
                "1",
                "--out",
                str(out),
            ],
        ).exit_code
        == 0
    )
    lines = (out / "episodes.jsonl").read_text().splitlines()
    broken = json.loads(lines[0])
    broken["evaluation"]["propositions"][0]["args"]["object_handles"] = ["ghost_1"]
    (out / "episodes.jsonl").write_text("\n".join([json.dumps(broken), *lines[1:]]) + "\n")
    checked = runner.invoke(app, ["tasks", "verify", str(out)])
    assert checked.exit_code == 2
    problems = [line for line in checked.stdout.splitlines() if line]
    assert any("unknown object 'ghost_1'" in p for p in problems)
    assert any("episodes.jsonl: sha256 differs" in p for p in problems)


def test_stats_of_the_committed_val_split() -> None:
    result = runner.invoke(app, ["tasks", "stats", "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    assert data["scenes"] == 12 and data["episodes"] == 1000
    target = {"constraint_free": 0.25, "spatial": 0.35, "temporal": 0.26, "heterogeneous": 0.22}
    for name, share in target.items():
        assert abs(data["shares"][name] - share) <= 0.05
    text = runner.invoke(app, ["tasks", "stats"]).output
    assert "12 scenes, 1000 episodes" in text and "spatial" in text


def test_show_an_unknown_episode_is_a_one_line_error(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = run_main(["tasks", "show", "val_9999"], monkeypatch, capsys)
    assert code == 2 and err.startswith("error: no episode 'val_9999'") and err.count("\n") == 1


def test_solvable_without_the_oracle_is_a_clear_error(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    monkeypatch.setitem(sys.modules, "cpartnr.planning", types.ModuleType("cpartnr.planning"))
    monkeypatch.setitem(sys.modules, "cpartnr.planning.solve", None)  # as if it were not there
    code, _, err = run_main(["tasks", "verify", "val", "--solvable"], monkeypatch, capsys)
    assert code == 2 and "needs the PDDL oracle" in err
    args = [
        "tasks",
        "generate",
        "--split",
        "x",
        "--count",
        "3",
        "--houses",
        "1",
        "--out",
        str(tmp_path),
        "--solvable",
    ]
    code, _, err = run_main(args, monkeypatch, capsys)
    assert code == 2 and "needs the PDDL oracle" in err
    assert not (tmp_path / "episodes.jsonl").exists()


def test_generate_solvable_drops_what_the_oracle_rejects(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    import enum

    class Status(enum.Enum):
        SOLVED = 1
        UNSOLVABLE = 2

    fake = types.ModuleType("cpartnr.planning")
    fake.PlanStatus = Status  # type: ignore[attr-defined]
    fake.solve_episode = lambda scene, episode: types.SimpleNamespace(  # type: ignore[attr-defined]
        status=Status.SOLVED if episode.episode_id.endswith(("0", "2", "4")) else Status.UNSOLVABLE
    )
    monkeypatch.setitem(sys.modules, "cpartnr.planning", fake)
    args = [
        "tasks",
        "generate",
        "--split",
        "x",
        "--count",
        "6",
        "--houses",
        "1",
        "--out",
        str(tmp_path),
        "--solvable",
    ]
    made = runner.invoke(app, args)
    assert made.exit_code == 0, made.output
    assert "3 episodes" in made.output and "3 unsolvable dropped" in made.output
    ids = [
        json.loads(line)["episode_id"]
        for line in (tmp_path / "episodes.jsonl").read_text().splitlines()
    ]
    assert ids == ["x_0000", "x_0002", "x_0004"]


def test_bad_arguments_are_errors(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code, _, err = run_main(
        ["tasks", "generate", "--count", "0", "--out", str(tmp_path)], monkeypatch, capsys
    )
    assert code == 2 and "at least 1" in err
    code, _, err = run_main(["tasks", "verify", str(tmp_path / "nope")], monkeypatch, capsys)
    assert code == 2 and "no such dataset folder" in err
