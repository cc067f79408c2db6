"""A run directory written before the event log had motion events still views and reports."""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import pytest

from cpartnr.report import build_report
from cpartnr.view import write_index
from cpartnr.view.episode import episode_data
from cpartnr.view.source import RunSource

OLD_RUN = Path(__file__).resolve().parents[1] / "fixtures" / "run_0ea69e5"


@pytest.fixture
def old_run(tmp_path: Path) -> Path:
    """A copy of the fixture (viewing writes into the run directory)."""
    return Path(shutil.copytree(OLD_RUN, tmp_path / "run_0ea69e5"))


def test_the_fixture_is_the_bytes_its_commit_wrote() -> None:
    for line in (OLD_RUN / "SHA256SUMS").read_text(encoding="utf-8").splitlines():
        digest, name = line.split(maxsplit=1)
        assert hashlib.sha256((OLD_RUN / name).read_bytes()).hexdigest() == digest, name


def test_an_old_run_views_and_reports(old_run: Path) -> None:
    index, pages = write_index(old_run)
    assert pages == 2 and "val_0001" in index.read_text(encoding="utf-8")
    page = (index.parent / "val_0000.html").read_text(encoding="utf-8")
    assert "Rearrange[" in page
    report = build_report(old_run, episode="val_0000")
    assert report.exists() and "val_0000" in report.read_text(encoding="utf-8")


def test_an_old_log_shows_its_agents_at_their_starts_and_says_so() -> None:
    source = RunSource.open(OLD_RUN)
    data = episode_data(source, "val_0000", ["traceable"])
    cond = data["conditions"][0]
    episode = source.episode("val_0000")
    assert cond["motion"] == 0
    for agent, start in episode.agents.items():
        assert [frame[1:] for frame in cond["traj"][agent]] == [
            [round(start.x, 2), round(start.y, 2)]
        ]
    assert all(len(changes) == 1 for changes in cond["objects"].values())
    assert cond["held"] == [] and len(cond["messages"]) >= 1
    assert {e["k"] for e in cond["transcript"]["agent_0"]} >= {"obs", "act", "end"}


def test_an_old_run_resumes_and_its_mixed_logs_view(old_run: Path) -> None:
    from .conftest import invoke

    # Drop the second episode, then resume: its new log is version 2, the first stays 1.
    (old_run / "episodes" / "traceable" / "val_0001.jsonl").unlink()
    results = old_run / "results.jsonl"
    results.write_text(results.read_text(encoding="utf-8").splitlines()[0] + "\n")
    invoke(
        "run", "--agents", "scripted", "--split", "val", "--limit", "2",
        "--condition", "traceable", "--save-events", "--workers", "1",
        "--out", str(old_run), "--resume",
    )  # fmt: skip
    source = RunSource.open(old_run)
    assert len(source.results) == 2
    data = episode_data(source, "val_0001", ["traceable"])
    assert data["conditions"][0]["motion"] == 1
    assert episode_data(source, "val_0000", ["traceable"])["conditions"][0]["motion"] == 0
