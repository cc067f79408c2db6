"""Parameter grids: expansion and naming, a 2 x 2 grid run, resumed, and its report."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cpartnr.cli.grid import GRID_AXES
from cpartnr.cli.main import app
from cpartnr.errors import CpartnrError
from cpartnr.runner.episode import AgentSpec
from cpartnr.runner.grid import (
    GRID_FILE,
    Axis,
    axis_fields,
    cell_request,
    expand,
    format_value,
    parse_axis,
    run_grid,
)
from cpartnr.runner.lock import RunLock, RunLockedError
from cpartnr.runner.rundir import RESULTS_FILE
from cpartnr.runner.sweep import SweepRequest
from cpartnr.sim.config import CONDITIONS, SimConfig

CELLS = [
    "range=3,loss_probability=0",
    "range=3,loss_probability=0.3",
    "range=7,loss_probability=0",
    "range=7,loss_probability=0.3",
]


def test_the_cli_offers_every_sweepable_option() -> None:
    assert list(GRID_AXES) == axis_fields()


def test_expansion_is_the_cartesian_product_in_the_given_order() -> None:
    axes = [parse_axis("range", "3,7"), parse_axis("loss_probability", "0,0.3")]
    cells = expand(axes)
    assert [c.name for c in cells] == CELLS
    assert cells[1].as_dict() == {"range": 3.0, "loss_probability": 0.3}
    base = SweepRequest(
        "val", CONDITIONS, AgentSpec("scripted"), AgentSpec("scripted"), sim=SimConfig(latency=2)
    )
    sim = cell_request(base, cells[1]).sim
    assert (sim.channel.range, sim.channel.loss_probability, sim.channel.latency) == (3.0, 0.3, 2)
    three = expand([*axes, parse_axis("seed", "0,1,2")])
    assert len(three) == 12 and three[0].name == "range=3,loss_probability=0,seed=0"


def test_values_are_validated_and_named_plainly() -> None:
    assert parse_axis("range", "inf,0").values == (math.inf, 0.0)
    assert parse_axis("wake_up", "true,false").values == (True, False)
    assert parse_axis("max_chars", "none,40").values == (None, 40)
    assert [format_value(v) for v in (3.0, 0.25, math.inf, True, None, 2)] == [
        "3", "0.25", "inf", "true", "none", "2",
    ]  # fmt: skip
    for name, text, match in (
        ("loss_probability", "0,1.5", "--loss-probability: '1.5': Input should be less"),
        ("range", "3,,7", "not a comma-separated list"),
        ("range", "3,3.0", "repeats a value"),
        ("condition", "opaque", "not an option a grid can sweep"),
        ("range_metric", "manhattan", "--range-metric: 'manhattan'"),
    ):
        with pytest.raises(CpartnrError, match=match):
            parse_axis(name, text)
    with pytest.raises(CpartnrError, match="at least one axis"):
        expand([])
    with pytest.raises(CpartnrError, match="twice"):
        expand([Axis("range", (3.0,)), Axis("range", (7.0,))])


def test_a_two_by_two_grid_runs_resumes_and_reports(mini_split: Path, tmp_path: Path) -> None:
    root = tmp_path / "grid"
    args = ["grid", "--split", str(mini_split), "--range", "3,7", "--loss-probability", "0,0.3"]
    args += ["--limit", "10", "--workers", "2", "--out", str(root)]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    for name in CELLS:
        assert f"{name}: 50 episodes run" in result.output
        assert len((root / name / RESULTS_FILE).read_text().splitlines()) == 50
    doc = json.loads((root / GRID_FILE).read_text())
    assert [a["field"] for a in doc["axes"]] == ["range", "loss_probability"]
    report = (root / "report" / "report.md").read_text()
    assert "4 cells (4 with results) over range: 3, 7; loss_probability: 0, 0.3." in report
    assert "| 7 | 0.3 | scripted | traceable | 10 |" in report
    assert (root / "report" / "figures" / "grid_heatmap.png").stat().st_size > 1000
    assert (root / "report" / "tables" / "grid.csv").read_text().count("\n") == 1 + 4 * 5

    # A cell cut short (a kill) is finished; complete cells are skipped.
    cut = root / CELLS[2] / RESULTS_FILE
    cut.write_text("".join(cut.read_text().splitlines(keepends=True)[:20]))
    again = CliRunner().invoke(app, [*args, "--no-report"])
    assert again.exit_code == 0, again.output
    assert again.output.count("complete, skipped") == 3
    assert f"{CELLS[2]}: 30 episodes run" in again.output

    # `cpartnr report ROOT` gives the grid view.
    shown = CliRunner().invoke(app, ["report", str(root), "--out", str(tmp_path / "rep")])
    assert shown.exit_code == 0, shown.output
    assert "Parameter grid" in (tmp_path / "rep" / "report.md").read_text()


def test_a_grid_in_use_is_refused(mini_split: Path, tmp_path: Path) -> None:
    base = SweepRequest(
        str(mini_split), ("opaque",), AgentSpec("scripted"), AgentSpec("scripted"), limit=2
    )
    with RunLock(tmp_path / "g"), pytest.raises(RunLockedError):
        run_grid([parse_axis("latency", "0,1")], base, tmp_path / "g")


def test_bad_grid_options_are_one_sentence_and_exit_2(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from cpartnr.cli.main import main

    for argv, message in (
        (["--latency", "1,-1"], "error: --latency: '-1': Input should be greater than or equal"),
        (["--conditions", "loud", "--range", "3"], "error: --conditions: 'loud'; use some of"),
        ([], "error: a grid needs at least one axis (e.g. --range 3,7,15)"),
    ):
        monkeypatch.setattr("sys.argv", ["cpartnr", "grid", "--out", str(tmp_path / "g"), *argv])
        with pytest.raises(SystemExit) as info:
            main()
        assert info.value.code == 2
        err = capsys.readouterr().err
        assert err.startswith(message) and err.count("\n") == 1
    assert not (tmp_path / "g").exists()
