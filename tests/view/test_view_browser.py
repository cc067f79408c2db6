"""The views in a real headless Chromium: agents move, failures show, nothing runs, nothing loads.

Needs Debian's chromium at /usr/bin/chromium; playwright drives it and never downloads a
browser of its own. Every request but the page's own file fails the test.
"""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any, ClassVar

import pytest

from cpartnr.view import write_episode_view, write_index
from tests.browser import NEEDS_CHROMIUM, launch

from .conftest import PAYLOAD

SCREENSHOT = Path("/tmp/view_screenshot.png")

pytestmark = [pytest.mark.integration, NEEDS_CHROMIUM]


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        chromium = launch(pw)
        try:
            yield chromium
        finally:
            chromium.close()


class Opened:
    """A page opened from a file, with its console errors and foreign requests."""

    def __init__(self, browser: Any, path: Path) -> None:
        self.url = path.resolve().as_uri()
        self.errors: list[str] = []
        self.foreign: list[str] = []
        self.page = browser.new_page(viewport={"width": 1500, "height": 1000})
        self.page.route("**/*", self._route)
        self.page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        self.page.on("pageerror", lambda exc: self.errors.append(str(exc)))
        self.page.goto(self.url)
        self.page.wait_for_load_state("load")

    def _route(self, route: Any) -> None:
        url = route.request.url.split("#", 1)[0]
        if url == self.url.split("#", 1)[0] or (self.allowed and url in self.allowed):
            route.continue_()
        else:
            self.foreign.append(url)
            route.abort()

    allowed: ClassVar[set[str]] = set()

    def agents(self, panel: int = 0) -> dict[str, tuple[float, float]]:
        return {
            a: tuple(
                float(v)
                for v in self.page.eval_on_selector(
                    f"section.panel >> nth={panel} >> circle.agent-{a}",
                    "c => [c.getAttribute('cx'), c.getAttribute('cy')]",
                )
            )
            for a in ("agent_0", "agent_1")
        }

    def slide(self, step: int) -> None:
        self.page.eval_on_selector(
            "#slider",
            "(s, v) => { s.value = String(v); s.dispatchEvent(new Event('input')); }",
            step,
        )

    def timing(self) -> dict[str, float]:
        return dict(
            self.page.evaluate(
                "() => { const n = performance.getEntriesByType('navigation')[0];"
                " return {dcl: n.domContentLoadedEventEnd, load: n.loadEventEnd}; }"
            )
        )

    def clean(self) -> None:
        assert self.errors == []
        assert self.foreign == []
        assert self.page.evaluate("() => typeof window.pwned") == "undefined"


def test_a_scripted_episode_side_by_side(browser: Any, played: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    shutil.copytree(played / "run_traceable", run)
    shutil.copytree(played / "run_opaque" / "episodes" / "opaque", run / "episodes" / "opaque")
    view = write_episode_view(run, "tiny_move", ("opaque", "traceable"))
    opened = Opened(browser, view)
    page = opened.page
    assert page.locator("section.panel").count() == 2
    before = opened.agents(0)
    opened.slide(60)
    after = opened.agents(0)
    assert all(before[a] != after[a] for a in before), (before, after)
    assert opened.agents(1) == after  # one time axis: the same script, the same places
    # At the failed send (step 34) the card shows the failure and its feedback text.
    opened.slide(40)
    cards = page.locator(".msgcard").all_inner_texts()
    assert "failed" in cards[0] and "it's unclear if the other agent received it" in cards[0]
    assert "within 7.0 meters" in cards[1]
    assert PAYLOAD in cards[0]
    assert PAYLOAD in page.locator(".transcript").first.inner_text()
    assert page.locator("img").count() == 0 and page.locator("script").count() == 2
    page.click("#play")
    page.wait_for_timeout(400)
    page.click("#play")
    assert int(page.eval_on_selector("#slider", "s => s.value")) > 40
    opened.clean()
    page.close()


def test_an_llm_episode_opens_fast_and_runs_nothing(browser: Any, llm_run: Path) -> None:
    view = write_episode_view(llm_run, "val_0000", ("traceable",))
    # The first page of a fresh browser also pays for starting its renderer, and two cores
    # are shared by several test runs: the best of three warm opens is the page's own cost.
    Opened(browser, view).page.close()
    timings = []
    for _ in range(3):
        opened = Opened(browser, view)
        timings.append(opened.timing())
        opened.page.close()
    print(f"open times of the 100-cycle LLM view (ms): {timings}")
    assert min(t["load"] for t in timings) < 1000, timings
    opened = Opened(browser, view)
    page = opened.page
    before = opened.agents()
    opened.slide(700)
    after = opened.agents()
    assert all(before[a] != after[a] for a in before), (before, after)
    details = page.locator(".transcript details").first
    details.locator("summary").click()
    text = details.inner_text()
    assert "[system]" in text and "raw answer" in text
    failed = page.locator(".entry.msg", has_text="out of range").first
    assert "feedback: Message send failed" in failed.inner_text()
    assert PAYLOAD in page.locator(".transcript").first.inner_text()
    opened.slide(593)
    page.screenshot(path=str(SCREENSHOT))
    opened.clean()
    page.close()


def test_the_index_links_work_from_a_copied_folder(
    browser: Any, played: Path, tmp_path: Path
) -> None:
    write_index(played / "run_opaque")
    copy = tmp_path / "elsewhere"
    shutil.copytree(played / "run_opaque" / "view", copy)
    opened = Opened(browser, copy / "index.html")
    page = opened.page
    assert page.locator("table.index tbody tr").count() == 1
    target = (copy / "tiny_move.html").resolve().as_uri()
    Opened.allowed = {target}
    try:
        with page.expect_navigation():
            page.click("table.index a")
        page.wait_for_load_state("load")
        assert page.url.split("#")[0] == target
        assert page.locator("section.panel").count() == 1
        assert page.locator("a", has_text="all episodes").count() == 1
    finally:
        Opened.allowed = set()
    opened.clean()
    page.close()


def test_an_episode_of_the_embedded_llm_is_viewed(browser: Any, tmp_path: Path) -> None:
    """A real model (SmolLM2 through the embedded llama.cpp server) plays; its view opens."""
    import asyncio
    from concurrent.futures import ThreadPoolExecutor

    from cpartnr.agents.llm.agent import make_llm_agent
    from cpartnr.llm.client import open_llm
    from cpartnr.llm.options import LLMOptions
    from cpartnr.protocol.agent import ROBOT
    from cpartnr.scene.models import load_scene
    from cpartnr.sim.config import SimConfig
    from cpartnr.sim.engine import run_episode
    from cpartnr.tasks.models import load_episodes
    from cpartnr.view.playdir import write_play_dir

    from .conftest import DATA

    scene = load_scene(DATA / "tiny_scene.json")
    episode = {e.episode_id: e for e in load_episodes(DATA / "tiny_episodes.jsonl")}["tiny_move"]
    config = SimConfig(condition="causal", max_planning_cycles=2)
    options = LLMOptions(local=True, max_tokens=48, max_retries=1)

    async def play() -> Any:
        async with open_llm(options) as client:
            agents = {ROBOT: make_llm_agent(ROBOT, client=client, options=options)}
            return await run_episode(scene, episode, agents, config)

    # The browser's sync API holds an event loop in this thread: play in another one.
    with ThreadPoolExecutor(1) as pool:
        outcome = pool.submit(asyncio.run, play()).result()
    assert outcome.error is None
    calls = [e for e in outcome.events if e.kind == "llm_call"]
    assert calls
    root = write_play_dir(tmp_path / "llm_play", scene, episode, config, outcome)
    view = write_episode_view(root, "tiny_move", ("causal",))
    opened = Opened(browser, view)
    details = opened.page.locator(".transcript details").first
    details.locator("summary").click()
    assert "raw answer" in details.inner_text()
    opened.clean()
    opened.page.close()
