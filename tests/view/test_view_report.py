"""The report links the episode it draws to that episode's view, written beside it."""

from __future__ import annotations

import shutil
from pathlib import Path

from cpartnr.report import build_report


def test_the_report_links_its_episode_to_the_view(played: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    shutil.copytree(played / "run_opaque", run)
    html = build_report(run, episode="tiny_move", paper=False)
    assert '<a href="view/tiny_move.html">' in html.read_text(encoding="utf-8")
    view = html.parent / "view" / "tiny_move.html"
    assert 'id="data"' in view.read_text(encoding="utf-8")
    assert "(view/tiny_move.html)" in (html.parent / "report.md").read_text(encoding="utf-8")
