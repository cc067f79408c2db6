"""The browser agent without a browser: what the page receives, the token, the journal.

A tab is the page's websocket (tests/web/helpers.py); the server, the agent and the
engine are the real ones, in this process, on 127.0.0.1.
"""

from __future__ import annotations

import copy
import json
import random
import threading
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("starlette")
pytest.importorskip("uvicorn")

from cpartnr.agents import registry
from cpartnr.errors import CpartnrError
from cpartnr.protocol.agent import Observation
from cpartnr.sim.config import SimConfig
from cpartnr.sim.engine import play_episode
from cpartnr.tasks.dataset import load_dataset
from cpartnr.web.agent import BrowserAgent, journal_path
from tests.web.helpers import Tab

VAL = load_dataset("val")


class SpyAgent(BrowserAgent):
    """A browser agent that keeps a copy of each observation it was handed."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.seen: list[Observation] = []

    async def act(self, observation: Observation) -> Any:
        self.seen.append(copy.deepcopy(observation))
        return await super().act(observation)


def play_with(agent: BrowserAgent, policy: Any, episode_id: str, condition: str) -> Any:
    """Play an episode, the person being ``policy(screen) -> action`` in a tab (the other
    agent is the scripted one)."""
    episode = next(e for e in VAL.episodes if e.episode_id == episode_id)
    url = agent.hub.url(agent.session)
    screens: list[dict[str, Any]] = []
    done = threading.Event()

    def person() -> None:
        tab = Tab(url)
        try:
            while not done.is_set():
                try:
                    screen = tab.next()
                except TimeoutError:
                    continue
                if screen["screen"] == "decision":
                    screens.append(screen)
                    tab.act(screen, policy(screen))
        except Exception:
            pass
        finally:
            tab.close()

    thread = threading.Thread(target=person, daemon=True)
    thread.start()
    other = "agent_1" if agent.agent_id == "agent_0" else "agent_0"
    agents = {agent.agent_id: agent, other: registry.make("scripted", other)}
    config = SimConfig(condition=condition)
    try:
        outcome = play_episode(VAL.scene_of(episode), episode, agents, config)
    finally:
        done.set()
    return outcome, screens


def names_in(value: Any) -> set[str]:
    """Every string anywhere in a JSON value."""
    if isinstance(value, str):
        return {value}
    if isinstance(value, dict):
        return set().union(*(names_in(v) for v in value.values())) if value else set()
    if isinstance(value, list):
        return set().union(*(names_in(v) for v in value)) if value else set()
    return set()


@pytest.mark.parametrize(("episode_id", "seed"), [("val_0024", 1), ("val_0001", 2)])
def test_the_page_never_receives_a_fact_the_observation_lacks(episode_id: str, seed: int) -> None:
    rng = random.Random(seed)

    def clicks(screen: dict[str, Any]) -> str:
        # Any button with any argument the page offers; a message now and then.
        tools = [t for t in screen["tools"] if t["calls"] and t["name"] != "Done"]
        if rng.random() < 0.1:
            return "SendMessageTool[where are you?]"
        if screen["step"] > 2500 or not tools:
            return "Done[]"
        return rng.choice(rng.choice(tools)["calls"])

    agent = SpyAgent("agent_1", port=0, session=f"facts-{episode_id}")
    outcome, screens = play_with(agent, clicks, episode_id, "traceable")
    assert len(screens) == len(agent.seen) >= 3
    episode = next(e for e in VAL.episodes if e.episode_id == episode_id)
    all_objects = {o.id for o in episode.objects}
    told = [episode.instruction]
    for screen, obs in zip(screens, agent.seen, strict=True):
        world = obs.world
        told.append(obs.text)
        assert screen["step"] == obs.step
        assert screen["result"] == obs.result
        assert screen["messages"] == list(obs.messages)
        assert screen["room"] == obs.position_room
        # The objects are exactly the graph's, where the graph believes them.
        shown = {o["name"]: o for o in screen["world"]["objects"]}
        assert set(shown) == set(world.objects)
        for name, belief in world.objects.items():
            assert shown[name]["furniture"] == (
                belief.furniture if belief.held_by is None else None
            )
            assert shown[name]["states"] == dict(belief.states)
        drawn = {f[0] for f in screen["plan"]["furniture"]}
        assert drawn == set(world.furniture_room)
        # No object name the agent has not seen or been told of appears anywhere.
        unknown = all_objects - set(world.objects)
        texts = "\n".join(told)
        leaked = {
            name
            for name in unknown
            for text in names_in(screen)
            if name in text and name not in texts
        }
        assert leaked == set(), f"step {obs.step}: the page names {sorted(leaked)}"
        # Nothing of the partner's position: its room is only what the messages said.
        assert "agent_0" not in json.dumps(screen["plan"])
        for tool in screen["tools"]:
            for call in tool["calls"]:
                args = call[call.index("[") + 1 : -1].split(", ")
                for arg in args:
                    if arg in all_objects:
                        assert arg in world.objects, call
    assert outcome.metrics.planning_cycles["agent_1"] == len(screens)


def get(url: str) -> int:
    try:
        with urllib.request.urlopen(url, timeout=10) as response:
            return int(response.status)
    except urllib.error.HTTPError as exc:
        return exc.code


def test_every_request_without_the_sessions_token_gets_403() -> None:
    agent = BrowserAgent("agent_1", port=0, session="guarded")
    url = agent.hub.url(agent.session)
    base = url.split("?")[0]
    assert get(url) == 200
    assert get(base) == 403
    assert get(base + "?token=") == 403
    assert get(base + "?token=" + "x" * len(agent.session.token)) == 403
    other = f"http://127.0.0.1:{agent.hub.port}/s/nobody?token={agent.session.token}"
    assert get(other) == 403
    root = f"http://127.0.0.1:{agent.hub.port}"
    for path in ("/", "/assets/play.js", "/s/guarded/../../etc/passwd", "/s/guarded/ws"):
        assert get(root + path) in (403, 404), path
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect

    with pytest.raises(InvalidStatus) as caught:
        connect(f"ws://127.0.0.1:{agent.hub.port}/s/guarded/ws?token=nope", open_timeout=10)
    assert caught.value.response.status_code == 403
    tab = Tab(url)
    assert tab.next()["screen"] == "wait"
    tab.close()


def test_a_page_without_the_token_is_refused_on_every_address(tmp_path: Path) -> None:
    # Listening on all addresses, the URL still needs the token: the page is the same 403.
    agent = BrowserAgent("agent_1", host="0.0.0.0", port=0, session="wide")
    url = agent.hub.url(agent.session)
    assert url.startswith("http://127.0.0.1:")
    assert get(url) == 200
    assert get(url.split("?")[0]) == 403


def test_a_journal_answers_first_and_then_the_person(tmp_path: Path) -> None:
    journal = tmp_path / "decisions"
    answers = iter(["Explore[bedroom_1]", "Explore[laundry_room_1]", "Done[]"])
    first = BrowserAgent("agent_1", port=0, session="journal-1", journal=str(journal))
    outcome, _ = play_with(first, lambda s: next(answers, "Done[]"), "val_0024", "opaque")
    path = journal_path(journal, "opaque", "val_0024")
    lines = [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines()]
    assert [line["action"] for line in lines][:3] == [
        "Explore[bedroom_1]",
        "Explore[laundry_room_1]",
        "Done[]",
    ]
    # The same episode again: the journal answers every decision; nobody is asked.
    again = BrowserAgent("agent_1", port=0, session="journal-2", journal=str(journal))
    replayed, asked = play_with(again, lambda s: "Wait[]", "val_0024", "opaque")
    assert asked == []
    assert replayed.events.to_jsonl() == outcome.events.to_jsonl()
    # A journal answered to other observations is refused, naming the file.
    other = tmp_path / "other"
    other_path = journal_path(other, "opaque", "val_0024")
    other_path.parent.mkdir(parents=True)
    line = {"n": 1, "step": 0, "observation": "not this", "action": "Done[]", "think_s": 1.0}
    other_path.write_text(json.dumps(line) + "\n", encoding="utf-8")
    wrong = BrowserAgent("agent_1", port=0, session="journal-3", journal=str(other))
    with pytest.raises(CpartnrError, match="answered to another observation"):
        play_with(wrong, lambda s: "Done[]", "val_0024", "opaque")


def test_a_taken_port_is_one_sentence() -> None:
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(CpartnrError, match=f"cannot listen on 127.0.0.1:{port}"):
            BrowserAgent("agent_1", port=port)


def test_a_person_can_play_the_robot() -> None:
    robot = BrowserAgent("agent_0", port=0, session="robot-seat")
    outcome, screens = play_with(robot, lambda s: "Done[]", "val_0001", "traceable")
    assert screens and all(s["agent"] == "agent_0" and s["role"] == "robot" for s in screens)
    tools = {t["name"] for t in screens[0]["tools"]}
    assert "Navigate" in tools and not tools & {"Clean", "Fill", "PowerOn"}  # the robot's own
    decisions = [e for e in outcome.events if e.kind == "decision"]
    assert decisions and {e.agent for e in decisions} == {"agent_0"}
