"""The HTML report in a real headless Chromium: tables and images render, nothing runs.

Needs Debian's chromium at /usr/bin/chromium (the Makefile's ``browser`` target installs
it); playwright drives it, and never downloads a browser of its own.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from cpartnr.report import build_report
from tests.browser import NEEDS_CHROMIUM, launch
from tests.report.synthetic import write_synthetic_run

PAYLOAD = "<script>window.__pwned=1</script>"
AGENT = 'llm:<img src=x onerror="window.__pwned=2">'
SHARED_SCREENSHOT = Path("/tmp/report_screenshot.png")

pytestmark = [pytest.mark.integration, NEEDS_CHROMIUM]


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run = write_synthetic_run(
        tmp_path_factory.mktemp("run") / "browser_run",
        n_episodes=24,
        agents=("scripted", AGENT),
        errors=[(3, "opaque")],
        events_for=[4],
        message_text=PAYLOAD,
    )
    return build_report(run, episode="syn_0004")


def test_report_renders_and_runs_nothing(report: Path, tmp_path: Path) -> None:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = launch(pw)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 900})
            errors: list[str] = []
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            page.goto(report.resolve().as_uri())
            page.wait_for_load_state("load")

            assert page.locator("table").count() >= 10
            header = page.locator("#table1 > .table-wrap table thead th").all_inner_texts()
            assert header[:4] == ["Agents", "Condition", "n", "Sim steps↓"]
            body = page.locator("#table1 > .table-wrap table tbody tr").all_inner_texts()
            assert len(body) == 2 * 5 + 2 and body[-1].startswith("oracle")

            images = page.locator("img")
            assert images.count() == 4
            widths = page.evaluate(
                "() => Array.from(document.images).map(i => i.complete ? i.naturalWidth : 0)"
            )
            assert all(w > 0 for w in widths), widths

            timeline = page.locator("#timeline").inner_text()
            assert PAYLOAD in timeline
            assert AGENT in page.locator("#table1").inner_text()
            assert page.evaluate("() => typeof window.__pwned") == "undefined"
            assert page.locator("script").count() == 0
            assert errors == []

            shot = tmp_path / "report.png"
            page.screenshot(path=str(shot), full_page=True)
        finally:
            browser.close()
    assert shot.read_bytes()[:4] == b"\x89PNG"
    shutil.copyfile(shot, SHARED_SCREENSHOT)
