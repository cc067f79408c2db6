"""``cpartnr play``: the documented JSON in every condition, tables, and one-line errors."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cpartnr.agents.script import ScriptAgent, load_script
from cpartnr.cli.main import app, main
from cpartnr.errors import InputFileError
from cpartnr.sim.config import CONDITIONS
from cpartnr.sim.events import EventLog

HERE = Path(__file__).resolve().parent
DATA = HERE.parent / "data"
SCRIPTS = HERE / "scripts"
BASE = [
    "play",
    "--scene",
    str(DATA / "tiny_scene.json"),
    "--episodes",
    str(DATA / "tiny_episodes.jsonl"),
    "--episode-id",
    "tiny_move",
]
FETCH = ["--robot", str(SCRIPTS / "robot_fetch.txt"), "--human", str(SCRIPTS / "human_idle.txt")]


def _run(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(app, list(args))
    return result.exit_code, result.stdout, result.stderr


def _fail(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, *args: str
) -> tuple[int, str]:
    """Run the real entry point (which maps CpartnrError to exit code 2)."""
    monkeypatch.setattr(sys, "argv", ["cpartnr", *args])
    with pytest.raises(SystemExit) as stop:
        main()
    return int(stop.value.code or 0), capsys.readouterr().err


@pytest.mark.parametrize("condition", CONDITIONS)
def test_play_json_in_every_condition(condition):
    code, out, _ = _run(*BASE, *FETCH, "--condition", condition, "--json")
    assert code == 0
    data = json.loads(out)
    assert list(data) == ["episode_id", "condition", "actions", "messages", "metrics"]
    assert (data["episode_id"], data["condition"]) == ("tiny_move", condition)
    for action in data["actions"]:
        assert list(action) == [
            "agent",
            "action",
            "start_step",
            "end_step",
            "result",
            "observation",
        ]
    for message in data["messages"]:
        assert list(message) == ["sender", "step", "text", "delivered_to", "feedback"]
    assert list(data["metrics"]) == ["success", "percent_complete", "sim_steps", "planning_cycles"]
    assert data["metrics"]["success"] is True
    if condition == "no_message":
        assert data["messages"] == []
        # Without a message nobody wakes the human: it stays Done from step 0.
        assert data["metrics"]["planning_cycles"] == {"agent_0": 7, "agent_1": 1}
    else:
        first, second = data["messages"]
        assert first["delivered_to"] == [] and second["delivered_to"] == ["agent_1"]
        woken = data["actions"][1]
        assert woken["observation"].startswith("Received a message. Waking up from Done state.")
        assert data["metrics"]["planning_cycles"] == {"agent_0": 7, "agent_1": 3}


def test_play_feedback_by_condition():
    texts = {}
    for condition in ("opaque", "binary", "causal", "traceable"):
        data = json.loads(_run(*BASE, *FETCH, "--condition", condition, "--json")[1])
        texts[condition] = [m["feedback"] for m in data["messages"]]
    assert texts["opaque"] == ["Message sent. Delivery status unknown."] * 2
    assert texts["binary"] == ["Message failed.", "Message delivered."]
    assert (
        texts["causal"][0] == "Message failed (partner not in the same room or beyond 7.0m range)."
    )
    assert texts["traceable"][0].startswith(
        texts["causal"][0] + " Partner is in 'living_room_1', approximately"
    )


def test_play_no_wake_up_and_range():
    data = json.loads(_run(*BASE, *FETCH, "--condition", "causal", "--no-wake-up", "--json")[1])
    assert [m["feedback"] for m in data["messages"]][1] == "Message failed (partner is done)."
    data = json.loads(_run(*BASE, *FETCH, "--condition", "binary", "--range", "inf", "--json")[1])
    assert [m["delivered_to"] for m in data["messages"]] == [["agent_1"], ["agent_1"]]


def test_play_agent_without_script_is_done():
    data = json.loads(_run(*BASE, "--json")[1])
    assert data["actions"] == []
    assert data["metrics"]["planning_cycles"] == {"agent_0": 0, "agent_1": 0}
    assert data["metrics"]["sim_steps"] == 0


def test_play_table_output():
    code, out, _ = _run(*BASE, *FETCH, "--condition", "traceable")
    assert code == 0
    assert "Navigate[counter_0]" in out and "sim_steps 198" in out


def test_play_saves_events(tmp_path):
    path = tmp_path / "events.jsonl"
    code, _, _ = _run(*BASE, *FETCH, "--save-events", str(path), "--json")
    assert code == 0
    log = EventLog.read_jsonl(path)
    assert [e.kind for e in log][-1] == "episode_ended"


def test_play_is_deterministic(tmp_path):
    a, b = tmp_path / "a.jsonl", tmp_path / "b.jsonl"
    opts = [
        "--loss-probability",
        "0.5",
        "--seed",
        "3",
        "--latency",
        "2",
        "--condition",
        "traceable",
    ]
    assert _run(*BASE, *FETCH, *opts, "--save-events", str(a), "--json")[0] == 0
    assert _run(*BASE, *FETCH, *opts, "--save-events", str(b), "--json")[0] == 0
    assert a.read_bytes() == b.read_bytes()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--robot", "missing.txt"], "missing.txt: no such file"),
        (["--range", "-1"], "--range: Input should be greater than or equal to 0"),
    ],
)
def test_play_bad_input_is_one_line(capsys, monkeypatch, args, message):
    code, err = _fail(capsys, monkeypatch, *BASE, *args)
    assert code == 2
    assert message in err and len(err.strip().splitlines()) == 1


def test_play_offers_the_choices_of_a_literal_option(capsys, monkeypatch):
    code, err = _fail(capsys, monkeypatch, *BASE, "--condition", "loud")
    assert code == 2
    assert "'loud' is not one of" in " ".join(err.split()) and "Traceback" not in err


def test_play_bad_script_line(capsys, monkeypatch, tmp_path):
    bad = tmp_path / "bad.txt"
    bad.write_text("Navigate[counter_0]\n\nwalk to the table\n", encoding="utf-8")
    code, err = _fail(capsys, monkeypatch, *BASE, "--robot", str(bad))
    assert code == 2
    assert f"{bad}: line 3: not an action call" in err


def test_play_unknown_episode_and_wrong_scene(capsys, monkeypatch, tmp_path):
    code, err = _fail(capsys, monkeypatch, *BASE[:-1], "nope")
    assert code == 2 and "episode 'nope'" in err
    other = tmp_path / "other.json"
    other.write_text(
        (DATA / "tiny_scene.json").read_text().replace('"tiny_house"', '"other_house"')
    )
    episodes = str(DATA / "tiny_episodes.jsonl")
    args = ["play", "--scene", str(other), "--episodes", episodes, "--episode-id", "tiny_move"]
    code, err = _fail(capsys, monkeypatch, *args)
    assert code == 2 and "scene_id" in err


def test_load_script_skips_blanks_and_comments(tmp_path):
    path = tmp_path / "s.txt"
    path.write_text(
        "# header\n\n  Navigate[kitchen_1]  \n#Pick[cup_0]\nSendMessageTool[a [b] c]\n",
        encoding="utf-8",
    )
    assert load_script(path) == ["Navigate[kitchen_1]", "SendMessageTool[a [b] c]"]
    agent = ScriptAgent("agent_0", path)
    assert agent.lines == load_script(path)
    with pytest.raises(InputFileError):
        load_script(tmp_path / "none.txt")
