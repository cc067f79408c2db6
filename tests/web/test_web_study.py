"""``cpartnr study``: two participants at once, closed tabs, a killed server, and the files.

The server is the real command in a subprocess on 127.0.0.1; each participant's tab is
the page's websocket (tests/web/helpers.py). The server is killed with SIGKILL in the
middle of an episode and started again with the same command: every answered decision
must be in the final event log, in order, and nothing answered is asked again.
"""

from __future__ import annotations

import csv
import itertools
import json
import signal
import subprocess
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

pytest.importorskip("starlette")

from cpartnr.web.plan import StudyTexts, latin_row, latin_square
from tests.runner.helpers import invoke
from tests.web.helpers import ROOT, Tab, env, finish, free_port, start

EPISODES = ("val_0024", "val_0021")
PEOPLE = ("P01", "P02")
PLAY = {
    "val_0024": ["Explore[bedroom_1]", "Explore[laundry_room_1]", "Explore[kitchen_1]"],
    "val_0021": ["Explore[hallway_1]", "Wait[]"],
}


@given(st.integers(min_value=1, max_value=7))
def test_the_square_is_latin_and_balanced(n: int) -> None:
    rows = latin_square(n)
    assert len(rows) == (n if n % 2 == 0 else 2 * n)
    for row in rows:
        assert sorted(row) == list(range(n))
    for column in range(n):
        counts = Counter(row[column] for row in rows)
        assert set(counts.values()) == {len(rows) // n}
    # Each ordered pair of different conditions is adjacent equally often (carry-over).
    pairs = Counter((a, b) for row in rows for a, b in itertools.pairwise(row))
    if n > 1:
        assert set(pairs.values()) == {len(rows) * (n - 1) // (n * (n - 1))}


def test_participants_numbered_in_turn_cover_the_square() -> None:
    rows = [latin_row(f"P{k:02d}", 4)[0] for k in range(1, 9)]
    assert rows == [0, 1, 2, 3, 0, 1, 2, 3]
    row, how = latin_row("alice", 4)
    assert 0 <= row < 4 and how == "sha256 of the id"


def command(out: Path, port: int) -> list[str]:
    args = ["study", "--participant", ",".join(PEOPLE), "--split", "val"]
    args += ["--episodes", ",".join(EPISODES), "--conditions", "opaque,traceable"]
    args += ["--robot", "scripted", "--practice", "val_0001", "--port", str(port)]
    return [*args, "--out", str(out)]


def answers(screen: dict[str, Any], pid: str, trial: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in screen["items"]:
        out[item["id"]] = 5 if item["kind"] == "likert" else f"{pid} on {trial}: <i>fine</i>"
    return out


class Person:
    """A participant who clicks through instructions and plays scripted moves."""

    def __init__(self, pid: str, url: str) -> None:
        self.pid = pid
        self.url = url
        self.tab = Tab(url)
        self.played: dict[str, list[str]] = {}
        self.step = 0

    def reopen(self) -> None:
        self.tab.close()
        self.tab = Tab(self.url)

    def until_decision(self, limit: int = 50) -> dict[str, Any]:
        """Answer every other screen until an episode asks for a decision."""
        for _ in range(limit):
            screen = self.tab.next()
            if screen["screen"] == "instructions":
                self.tab.answer(screen, type="continue")
            elif screen["screen"] == "questionnaire":
                label = screen["label"]
                self.tab.answer(screen, type="questionnaire", answers={"trust": 1})  # incomplete
                again = self.tab.next("questionnaire")
                assert again["notice"]
                self.tab.answer(
                    again, type="questionnaire", answers=answers(again, self.pid, label)
                )
            elif screen["screen"] == "decision" or screen.get("title") == "Thank you":
                return screen
        raise AssertionError("no decision came")

    def decide(self, screen: dict[str, Any]) -> None:
        if screen["label"] == "Practice":
            self.tab.act(screen, "Done[]")
            return
        moves = PLAY.get(screen["episode"], [])
        done = self.played.setdefault(f"{screen['episode']}/{screen['condition']}", [])
        action = moves[len(done)] if len(done) < len(moves) else "Done[]"
        done.append(action)
        self.tab.act(screen, action)


@pytest.mark.slow
def test_two_participants_closed_tabs_and_a_killed_server(tmp_path: Path) -> None:
    out = tmp_path / "study"
    port = free_port()
    proc, urls = start(command(out, port), tmp_path / "cache", 2)
    people = {pid: Person(pid, urls[pid]) for pid in PEOPLE}
    try:
        # Both people: instructions, the practice, then two decisions of the first episode;
        # each closes the tab between the two and reopens it.
        for person in people.values():
            screen = person.until_decision()
            while screen["label"] == "Practice":
                person.decide(screen)
                screen = person.until_decision()
            assert screen["label"] == "Episode 1 of 2"
            person.decide(screen)
            screen = person.tab.next("decision")
            person.reopen()
            again = person.tab.next("decision")
            assert again["seq"] == screen["seq"]  # the same decision, still open
            person.decide(again)
            person.tab.next("decision")  # the third decision is on the page: kill now
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        for person in people.values():
            person.tab.close()
        # The same command again: both resume in the middle of their first episode.
        proc, urls2 = start(command(out, port), tmp_path / "cache", 2)
        assert urls2 == urls  # the same tokens: the participants' links still work
        screens = {}
        for pid, person in people.items():
            person.tab = Tab(person.url)
            screens[pid] = person.until_decision()
            assert screens[pid]["label"] == "Episode 1 of 2"
        # Both at once: one decision each in turn, until both have been thanked.
        while any(s.get("title") != "Thank you" for s in screens.values()):
            for pid, person in people.items():
                if screens[pid].get("title") != "Thank you":
                    person.decide(screens[pid])
                    screens[pid] = person.until_decision()
        text = finish(proc)
        assert proc.returncode == 0, text
    finally:
        proc.kill()
        for person in people.values():
            person.tab.close()
    for pid, person in people.items():
        root = out / pid
        plan = json.loads((root / "study.json").read_text())
        assert [t["episode_id"] for t in plan["trials"]] == list(EPISODES)
        assert sorted(plan["order"]) == ["opaque", "traceable"]
        results = [json.loads(line) for line in (root / "results.jsonl").read_text().splitlines()]
        assert [(r["episode_id"], r["condition"]) for r in results] == [
            (t["episode_id"], t["condition"]) for t in plan["trials"]
        ]
        assert all(r["agents"] == "scripted+browser" for r in results)
        run = json.loads((root / "run.json").read_text())
        assert len(run["resumed"]) == 1  # the restart, not each episode
        lines = (root / "questionnaires.jsonl").read_text().splitlines()
        forms = [json.loads(line) for line in lines]
        assert [f["trial"] for f in forms] == [1, 2]
        assert all(f["answers"]["trust"] == 5 for f in forms)
        assert (root / "practice" / "results.jsonl").exists()
        for trial in plan["trials"]:
            key = f"{trial['episode_id']}/{trial['condition']}"
            log = root / "episodes" / trial["condition"] / f"{trial['episode_id']}.jsonl"
            events = [json.loads(line) for line in log.read_text().splitlines()]
            acted = [
                e["action"]
                for e in events
                if e["kind"] == "action_started" and e["agent"] == "agent_1"
            ]
            assert acted == person.played[key]  # every answer, before and after the kill
            thinks = [e for e in events if e["kind"] == "decision"]
            assert len(thinks) == len(acted)
        # The report and the viewer read a participant's folder like any run.
        view = subprocess.run(
            [sys.executable, "-m", "cpartnr", "view", str(root)],
            capture_output=True, text=True, env=env(tmp_path / "cache"), cwd=ROOT, timeout=120,
        )  # fmt: skip
        assert view.returncode == 0, view.stderr
        assert len(list((root / "view").glob("val_*.html"))) == 2
    # The study's report: the measures per participant, the LLM seat's run beside them.
    vs = tmp_path / "vs"
    other = ["run", "--agents", "scripted", "--split", "val", "--episodes", ",".join(EPISODES)]
    other += ["--condition", "traceable", "--save-events", "--out", str(vs), "--workers", "1"]
    for args in (other, ["report", str(out), "--vs", str(vs)]):
        done = subprocess.run(
            [sys.executable, "-m", "cpartnr", *args],
            capture_output=True, text=True, env=env(tmp_path / "cache"), cwd=ROOT, timeout=120,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
    report = (out / "report" / "report.md").read_text()
    assert "People in the loop" in report and "Questionnaires" in report
    per = list(csv.DictReader((out / "report" / "tables" / "people_by_participant.csv").open()))
    assert len(per) == 4
    for row in per:
        plays = people[row["participant"]].played
        key = next(k for k in plays if k.endswith("/" + row["condition"]))
        assert float(row["decisions"]) == len(plays[key])
        assert float(row["messages"]) == 0
    beside = list(csv.DictReader((out / "report" / "tables" / "people_vs_llm.csv").open()))
    assert {r["who"] for r in beside} == {"people", "scripted"}
    assert {r["condition"] for r in beside} == {"traceable"}


def test_study_refuses_bad_options_in_one_sentence(tmp_path: Path) -> None:
    bad = tmp_path / "q.toml"
    bad.write_text("[questionnaire]\nitems = []\n", encoding="utf-8")
    base = ["study", "--split", "val", "--episodes", "val_0024", "--out", str(tmp_path / "s")]
    cases = [
        (["--participant", "P1", "--conditions", "opaque,loud"], "unknown condition 'loud'"),
        (["--participant", "../x"], "participant id '../x'"),
        (["--participant", "P1", "--questionnaire", str(bad)], "needs at least one item"),
    ]
    for extra, expected in cases:
        code, text = invoke(*base, *extra)
        assert code == 2, text
        assert expected in text
        assert len(text.strip().splitlines()) == 1
    assert not (tmp_path / "s").exists()  # refused before anything is written


def test_the_packaged_questionnaire_loads_and_checks_answers() -> None:
    texts = StudyTexts.load()
    ids = [item.id for item in texts.items]
    assert len(ids) >= 4 and "comments" in ids
    full = {i.id: (3 if i.kind == "likert" else "") for i in texts.items}
    assert texts.check(full) == full
    assert texts.check({**full, "trust": 9}) is None
    assert texts.check({**full, "trust": True}) is None
    assert texts.check({**full, "comments": "x" * 5000})["comments"] == "x" * 4000  # type: ignore[index]


def test_the_measures_of_one_episode_known_answer() -> None:
    from cpartnr.report.people import episode_measures

    events = [
        {"kind": "decision", "step": 0, "agent": "agent_1", "think_s": 2.0},
        {"kind": "action_ended", "step": 5, "agent": "agent_1", "action": "Pick[cup_1]",
         "result": "", "success": True},
        {"kind": "decision", "step": 5, "agent": "agent_1", "think_s": 4.0},
        {"kind": "action_ended", "step": 9, "agent": "agent_1", "action": "Pick[shoe_2]",
         "result": "", "success": True},  # no proposition names shoe_2
        {"kind": "decision", "step": 9, "agent": "agent_1", "think_s": 9.0},
        {"kind": "action_ended", "step": 9, "agent": "agent_1", "action": "Navigate[x]",
         "result": "", "success": False},
        {"kind": "message_sent", "step": 9, "sender": "agent_1", "text": "hello",
         "feedback": "", "delivered_to": [], "reason": "delivered"},
        {"kind": "message_sent", "step": 9, "sender": "agent_0", "text": "not mine",
         "feedback": "", "delivered_to": [], "reason": "delivered"},
        {"kind": "proposition_satisfied", "step": 9, "index": 0, "actor": "agent_0"},
        {"kind": "proposition_satisfied", "step": 9, "index": 1, "actor": "agent_1"},
        {"kind": "proposition_satisfied", "step": 9, "index": 2, "actor": "agent_0"},
        {"kind": "action_ended", "step": 9, "agent": "agent_1", "action": "Done[]",
         "result": "", "success": True},
    ]  # fmt: skip
    m = episode_measures(events, {"cup_1"})
    assert m["decisions"] == 3 and m["decision_s_median"] == 4.0 and m["decision_s_total"] == 15.0
    assert m["actions"] == 3 and m["extraneous"] == 2
    assert m["messages"] == 1 and m["message_chars"] == 5.0
    assert (m["robot_done"], m["completed"]) == (2, 3)
    # An LLM in the seat: its calls' seconds are its decision time.
    llm = [{"kind": "llm_call", "step": 0, "agent": "agent_1", "latency_s": 0.5}]
    assert episode_measures(llm, None)["decision_s_mean"] == 0.5


@pytest.mark.slow
def test_an_llm_robot_plays_against_a_person(tmp_path: Path) -> None:
    from cpartnr.bench.stub_server import StubProcess

    out = tmp_path / "study"
    with StubProcess(delay_ms=1.0, lifetime_s=120.0) as stub:
        args = ["study", "--participant", "P03", "--split", "val", "--episodes", "val_0021"]
        args += ["--conditions", "opaque", "--robot", "llm", "--model", "stub", "--llm", stub.url]
        args += ["--practice", "", "--max-planning-cycles", "3", "--port", str(free_port())]
        proc, urls = start([*args, "--out", str(out)], tmp_path / "cache", 1)
        try:
            person = Person("P03", urls["P03"])
            screen = person.until_decision()
            while screen.get("title") != "Thank you":
                person.decide(screen)
                screen = person.until_decision()
            text = finish(proc)
            assert proc.returncode == 0, text
        finally:
            proc.kill()
            person.tab.close()
    (line,) = (out / "P03" / "results.jsonl").read_text().splitlines()
    result = json.loads(line)
    assert (result["agents"], result["status"]) == ("llm:stub+browser", "ok")
    assert result["llm"]["calls"] >= 1
    events = (out / "P03" / "episodes" / "opaque" / "val_0021.jsonl").read_text()
    assert '"kind":"llm_call","step":0,"agent":"agent_0"' in events
    assert '"kind":"decision","step":0,"agent":"agent_1"' in events
