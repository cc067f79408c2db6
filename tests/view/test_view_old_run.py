"""A run directory written before the event log had motion events still views and reports."""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import pytest

from cpartnr.report import build_report
from cpartnr.view import write_index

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
