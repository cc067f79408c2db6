"""A person's page in a real headless Chromium: an episode played by clicking, XSS, tokens.

The server is the real command (``cpartnr run`` / ``cpartnr play`` with the browser kind)
on 127.0.0.1; the browser is Debian's Chromium driven by playwright, which only clicks
and types. Screenshots of the page go to docs/people/ when CPARTNR_SCREENSHOTS=1.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from tests.browser import NEEDS_CHROMIUM, launch
from tests.web.helpers import ROOT, env, finish, free_port, start

pytest.importorskip("starlette")
pytestmark = [pytest.mark.integration, NEEDS_CHROMIUM]

EPISODE = "val_0024"
MESSAGE = "I filled mug_6 <b>in the kitchen</b> & I'm done"
PLAYED = [
    "Explore[bedroom_1]",
    "Explore[laundry_room_1]",
    "Explore[kitchen_1]",
    "Navigate[mug_6]",
    "Fill[mug_6]",
    f"SendMessageTool[{MESSAGE}]",
    "Done[]",
]
DOCS = ROOT / "docs" / "people"
XSS = '<img src=x onerror="window.__xss=1"><script>window.__xss=2</script>'


def scene_of(episode_id: str) -> Path:
    for line in (ROOT / "tasks" / "val" / "episodes.jsonl").read_text().splitlines():
        data = json.loads(line)
        if data["episode_id"] == episode_id:
            return ROOT / "tasks" / "val" / "scenes" / f"{data['scene_id']}.json"
    raise AssertionError(episode_id)


def shot(page: Any, tmp: Path, name: str) -> None:
    path = tmp / f"{name}.png"
    page.screenshot(path=str(path))
    if os.environ.get("CPARTNR_SCREENSHOTS") == "1":
        from PIL import Image  # matplotlib's dependency: a palette keeps the docs' PNGs small

        DOCS.mkdir(parents=True, exist_ok=True)
        image = Image.open(path).convert("RGB").quantize(colors=48)
        image.save(DOCS / path.name, optimize=True)


def seq(page: Any) -> str:
    return str(page.get_attribute("#app", "data-seq"))


def next_screen(page: Any, before: str) -> str:
    page.wait_for_function(
        "s => document.getElementById('app').dataset.seq !== s", arg=before, timeout=30000
    )
    return str(page.get_attribute("#app", "data-screen"))


def do(page: Any, action: str) -> str:
    """Play one action by clicking and typing; the screen that follows."""
    before = seq(page)
    tool = action.split("[")[0]
    if tool == "SendMessageTool":
        page.click("#message")
        page.keyboard.type(action[len(tool) + 1 : -1])
        page.click("#send")
    elif tool == "Done":
        page.keyboard.press("d")  # the shortcut
    elif action == f"{tool}[]":
        page.click(f"button[data-tool='{tool}']")  # no argument: the button acts
    else:
        page.click(f"button[data-tool='{tool}']")
        if page.locator("#filter").count():  # a long list: type the first argument to filter
            first = action[len(tool) + 1 : -1].split(",")[0]
            page.fill("#filter", first)
            assert page.locator("#call option").count() < 10
        page.select_option("#call", action)
        page.click("#go")
    return next_screen(page, before)


def actions(events: list[dict[str, Any]], agent: str) -> list[str]:
    return [e["action"] for e in events if e["kind"] == "action_started" and e["agent"] == agent]


def events_of(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines()]


def test_a_person_plays_an_episode_to_success_and_a_script_replays_it(tmp_path: Path) -> None:
    from playwright.sync_api import sync_playwright

    port = free_port()
    out = tmp_path / "run"
    args = ["run", "--robot", "scripted", "--human", "browser", "--human-option", f"port={port}"]
    args += ["--split", "val", "--episodes", EPISODE, "--condition", "traceable"]
    args += ["--save-events", "--out", str(out)]
    proc, urls = start(args, tmp_path / "cache", 1)
    try:
        with sync_playwright() as pw:
            browser = launch(pw)
            page = browser.new_page(viewport={"width": 1280, "height": 860})
            response = page.goto(urls["agent_1"])
            assert response is not None and response.status == 200
            page.wait_for_selector("#app[data-screen='decision']")
            assert page.text_content("#instruction") is not None
            for i, action in enumerate(PLAYED):
                if i == 4:
                    page.click("#toggle-llm")
                    llm = page.text_content("#llm-text") or ""
                    assert "Navigate[mug_6]" in llm and "mug_6" in llm
                    shot(page, tmp_path, "decision")
                    page.click("#toggle-llm")
                screen = do(page, action)
            while screen == "decision":  # woken by a message: Done again
                screen = do(page, "Done[]")
            assert "episode is over" in (page.text_content("#app") or "")
            browser.close()
        text = finish(proc)
        assert proc.returncode == 0, text
    finally:
        proc.kill()
    (line,) = (out / "results.jsonl").read_text().splitlines()
    assert json.loads(line)["success"] is True
    logged = events_of(out / "episodes" / "traceable" / f"{EPISODE}.jsonl")
    decisions = [e for e in logged if e["kind"] == "decision"]
    assert decisions and all(e["agent"] == "agent_1" and e["think_s"] > 0 for e in decisions)
    human = [
        e["action"] for e in logged if e["kind"] == "action_started" and e["agent"] == "agent_1"
    ]
    assert human[: len(PLAYED)] == PLAYED
    sent = [e for e in logged if e["kind"] == "message_sent" and e["sender"] == "agent_1"]
    assert sent[0]["text"] == MESSAGE
    # The same actions as action scripts: the same event log, think times aside.
    scripts = {}
    for agent in ("agent_0", "agent_1"):
        lines = [
            e["action"] for e in logged if e["kind"] == "action_started" and e["agent"] == agent
        ]
        scripts[agent] = tmp_path / f"{agent}.txt"
        scripts[agent].write_text("\n".join(lines) + "\n", encoding="utf-8")
    replay = tmp_path / "replay.jsonl"
    subprocess.run(
        [
            sys.executable, "-m", "cpartnr", "play", "--scene", str(scene_of(EPISODE)),
            "--episodes", str(ROOT / "tasks" / "val" / "episodes.jsonl"), "--episode-id", EPISODE,
            "--condition", "traceable", "--robot", str(scripts["agent_0"]),
            "--human", str(scripts["agent_1"]), "--save-events", str(replay), "--json",
        ],
        check=True, capture_output=True, env=env(tmp_path / "cache"), cwd=ROOT, timeout=120,
    )  # fmt: skip
    assert [e for e in logged if e["kind"] != "decision"] == events_of(replay)


def test_everything_typed_is_shown_as_text_and_the_token_is_required(tmp_path: Path) -> None:
    from playwright.sync_api import sync_playwright

    robot = tmp_path / "robot.txt"
    robot.write_text(f"SendMessageTool[{XSS}]\nWait[]\nWait[]\n", encoding="utf-8")
    port = free_port()
    args = ["play", "--scene", str(scene_of(EPISODE)), "--episodes"]
    args += [str(ROOT / "tasks" / "val" / "episodes.jsonl"), "--episode-id", EPISODE]
    args += ["--condition", "traceable", "--range", "inf", "--robot", str(robot)]
    args += ["--human", "browser", "--port", str(port), "--json"]
    proc, urls = start(args, tmp_path / "cache", 1)
    try:
        with sync_playwright() as pw:
            browser = launch(pw)
            page = browser.new_page()
            refused = page.goto(urls["agent_1"].split("?")[0])
            assert refused is not None and refused.status == 403
            wrong = page.goto(urls["agent_1"][:-4] + "abcd")
            assert wrong is not None and wrong.status == 403
            page.goto(urls["agent_1"])
            page.wait_for_selector("#app[data-screen='decision']")
            screen = do(page, "Wait[]")
            assert screen == "decision"
            received = page.locator("#messages .msg").all_text_contents()
            assert any(XSS in text for text in received), received
            shot(page, tmp_path, "messages")
            assert do(page, f"SendMessageTool[{XSS} {MESSAGE}]") == "decision"
            assert any(XSS in t for t in page.locator(".sent").all_text_contents())
            page.click("#toggle-llm")
            assert XSS in (page.text_content("#llm-text") or "")
            assert page.evaluate("window.__xss") is None
            assert page.locator("main img, main script").count() == 0
            while screen == "decision":
                screen = do(page, "Done[]")
            browser.close()
        text = finish(proc)
        assert proc.returncode == 0, text
    finally:
        proc.kill()


def test_the_questionnaire_shows_the_researchers_text_as_text_and_submits(tmp_path: Path) -> None:
    from playwright.sync_api import sync_playwright

    from cpartnr.web.plan import StudyTexts
    from cpartnr.web.server import Hub
    from cpartnr.web.session import Session

    default = (ROOT / "cpartnr" / "web" / "questionnaire.toml").read_text(encoding="utf-8")
    mine = tmp_path / "q.toml"
    mine.write_text(default.replace('"I could rely on my partner."', f"'{XSS}'"), encoding="utf-8")
    texts = StudyTexts.load(mine)
    hub = Hub("127.0.0.1", 0).start()
    try:
        session = hub.add(Session("Q1"))
        asked = hub.call(session.ask({**texts.screen(), "label": "After episode 1 of 2"}))
        with sync_playwright() as pw:
            browser = launch(pw)
            page = browser.new_page(viewport={"width": 900, "height": 820})
            page.goto(hub.url(session))
            page.wait_for_selector("#app[data-screen='questionnaire']")
            assert XSS in (page.text_content("fieldset[data-item='trust'] legend") or "")
            assert page.locator("main img, main script").count() == 0
            for item in texts.items:
                if item.kind == "likert":
                    page.check(f"input[name='{item.id}'][value='{item.points - 1}']")
            page.fill("textarea[name='comments']", XSS)
            shot(page, tmp_path, "questionnaire")
            page.click("#submit")
            answer, _ = asked.result(timeout=30)
            assert page.evaluate("window.__xss") is None
            browser.close()
    finally:
        hub.stop()
    answers = texts.check(answer["answers"])
    assert answers is not None
    assert answers["comments"] == XSS and answers["trust"] == 6
