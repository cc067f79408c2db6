"""``people``: a person's decision round trip, from the click to the next observation shown.

The human is the ``browser`` agent, the robot the scripted one; a headless Chromium
(Debian's, at /usr/bin/chromium, driven by playwright) clicks the Wait button at every
decision, and the page itself measures each round trip: ``performance.now()`` from the
answer sent to the next decision screen drawn (the websocket, the server, the engine
running both agents up to the human's next decision, the page's rendering). Without
Chromium the page's websocket is driven directly and the round trip ends when the next
screen arrives (the figure's ``client`` says which).
"""

from __future__ import annotations

import json
import statistics
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING

from cpartnr.bench.core import Figure, Target, percentile, summarize

if TYPE_CHECKING:
    from playwright.sync_api import Page

    from cpartnr.jsontypes import JSONObject
    from cpartnr.web.agent import BrowserAgent

TARGET = Target(100.0, "max", "median <= 100 ms, click to next observation shown")
CHROMIUM = Path("/usr/bin/chromium")
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-sync"]
EPISODE = "val_0024"
SIZES = {True: (12, 1), False: (25, 5)}
"""quick -> (decisions per repeat, repeats)."""


def _episode(hub_port: int, session: str) -> tuple[BrowserAgent, threading.Thread]:
    """Start the episode in a thread of its own (the engine's loop); its agent and thread."""
    from cpartnr.agents import registry
    from cpartnr.sim.config import SimConfig
    from cpartnr.sim.engine import play_episode
    from cpartnr.tasks.dataset import load_dataset
    from cpartnr.web.agent import BrowserAgent

    dataset = load_dataset("val")
    episode = next(e for e in dataset.episodes if e.episode_id == EPISODE)
    human = registry.make("browser", "agent_1", port=hub_port, session=session)
    if not isinstance(human, BrowserAgent):
        raise TypeError(f"the browser kind made a {type(human).__name__}")
    robot = registry.make("scripted", "agent_0")
    agents = {"agent_0": robot, "agent_1": human}
    config = SimConfig(condition="traceable")

    def play() -> None:
        play_episode(dataset.scene_of(episode), episode, agents, config, record_events=True)

    thread = threading.Thread(target=play, name="bench-episode", daemon=True)
    thread.start()
    return human, thread


def _next_screen(page: Page, before: str | None, episode: threading.Thread) -> bool:
    """Wait for the page's next screen; False if the episode ended instead."""
    from playwright.sync_api import TimeoutError as PageTimeout

    while True:
        try:
            page.wait_for_function(
                "s => document.getElementById('app').dataset.seq !== s", arg=before, timeout=500
            )
            return str(page.get_attribute("#app", "data-screen")) == "decision"
        except PageTimeout:
            if not episode.is_alive():
                return False


def _chromium(url: str, decisions: int, episode: threading.Thread) -> list[float]:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
        page = browser.new_page()
        page.goto(url)
        page.wait_for_selector("#app[data-screen='decision']")
        for _ in range(decisions):
            before = page.get_attribute("#app", "data-seq")
            page.click("button[data-tool='Wait']")
            if not _next_screen(page, before, episode):
                break  # the episode ended (its step limit)
        trips: list[float] = page.evaluate("window.cpartnrRoundTrips")
        while episode.is_alive():  # Done, and Done again whenever a message wakes the human
            if page.get_attribute("#app", "data-screen") == "decision":
                page.keyboard.press("d")
            episode.join(timeout=0.1)
        browser.close()
    return [float(t) for t in trips]


def _key(screen: JSONObject) -> JSONObject:
    """What names the screen an answer is for."""
    return {"seq": screen["seq"], "epoch": screen["epoch"]}


def _socket(url: str, decisions: int, episode: threading.Thread) -> list[float]:
    from websockets.sync.client import connect

    base, _, token = url.partition("?token=")
    trips = []
    with connect(base.replace("http://", "ws://") + "/ws?token=" + token) as ws:
        screen = json.loads(ws.recv())
        while screen["screen"] != "decision":
            screen = json.loads(ws.recv())
        for _ in range(decisions):
            started = time.perf_counter()
            ws.send(json.dumps({**_key(screen), "type": "action", "action": "Wait[]"}))
            while episode.is_alive():
                try:
                    screen = json.loads(ws.recv(timeout=0.5))
                    break
                except TimeoutError:
                    continue
            if not episode.is_alive():
                break  # the episode ended (its step limit)
            trips.append((time.perf_counter() - started) * 1000.0)
        while episode.is_alive():
            if screen["screen"] == "decision":
                ws.send(json.dumps({**_key(screen), "type": "action", "action": "Done[]"}))
            try:
                screen = json.loads(ws.recv(timeout=0.1))
            except TimeoutError:
                continue
    return trips


def run(quick: bool) -> list[Figure]:
    """Round trips of a person's decisions against the scripted robot."""
    decisions, repeats = SIZES[quick]
    use_browser = CHROMIUM.exists()
    if use_browser:
        try:
            import playwright.sync_api  # noqa: F401
        except ImportError:
            use_browser = False
    medians, p95s, samples = [], [], 0
    for k in range(repeats):
        human, thread = _episode(0, f"bench-{k}-{time.monotonic_ns()}")
        url = human.hub.url(human.session)
        client = _chromium if use_browser else _socket
        trips = client(url, decisions, thread)
        thread.join(timeout=60)
        medians.append(statistics.median(trips))
        p95s.append(percentile(trips, 95))
        samples += len(trips)
    details: dict[str, float | int | str] = {
        "client": "chromium" if use_browser else "websocket",
        "decisions": samples,
        "episode": EPISODE,
    }
    return [
        summarize("people", "roundtrip_median", "ms", medians, TARGET, details),
        summarize("people", "roundtrip_p95", "ms", p95s, details=details),
    ]
