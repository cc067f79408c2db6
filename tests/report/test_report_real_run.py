"""The report of a small real ablation (``cpartnr ablate`` on three val episodes)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from cpartnr.report import build_report, load_results

SECTIONS = (
    "overview",
    "table1",
    "figure3",
    "oracle-gap",
    "communication",
    "timeline",
    "paper",
    "method",
)
FIGURES = ("figure3", "oracle_gap", "dialogue_length", "timeline")

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def ablation(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    root = tmp_path_factory.mktemp("ablation")
    run = root / "run"
    cmd = [sys.executable, "-m", "cpartnr", "ablate", "--split", "val", "--limit", "3"]
    cmd += ["--out", str(run), "--save-events", "--workers", "1"]
    # cwd: the oracle keeps its plan cache in ./.cache; keep it out of the repository.
    done = subprocess.run(cmd, cwd=root, capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    return run, done.stdout


def test_ablate_ends_by_printing_where_the_report_is(ablation: tuple[Path, str]) -> None:
    run, stdout = ablation
    assert f"report: {run / 'report' / 'report.html'}" in stdout
    # Every successful line, the oracle's too, checked against its episode's lower bound.
    assert "successful episode lines checked, 0 below their episode's bound" in stdout


def test_report_of_a_real_run_has_every_section(ablation: tuple[Path, str]) -> None:
    run, _ = ablation
    html = (run / "report" / "report.html").read_text()
    md = (run / "report" / "report.md").read_text()
    for section in SECTIONS:
        assert f'<section id="{section}">' in html
    for fig in FIGURES:
        assert f'id="fig-{fig}"' in html
        assert (run / "report" / "figures" / f"{fig}.svg").is_file()
    df = load_results(run)
    assert set(df["condition"]) == {
        "no_message",
        "opaque",
        "binary",
        "causal",
        "traceable",
        "oracle",
    }
    table = md.split("## Table 1", 1)[1]
    for cond in ("no_message", "opaque", "binary", "causal", "traceable"):
        assert f"| scripted | {cond} | 3 |" in table
    assert "| oracle | best plan | 3 |" in table and "| oracle | lower bound | 3 |" in table


def test_report_reads_only_the_run_directory(ablation: tuple[Path, str], tmp_path: Path) -> None:
    run, _ = ablation
    moved = shutil.copytree(run, tmp_path / "elsewhere", ignore=shutil.ignore_patterns("report"))
    build_report(moved)
    for name in ("table1", "figure3", "oracle_gap", "communication_by_condition"):
        original = (run / "report" / "tables" / f"{name}.csv").read_bytes()
        assert (moved / "report" / "tables" / f"{name}.csv").read_bytes() == original
