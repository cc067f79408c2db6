"""The typed event log: kinds, JSONL round trips, determinism, one-line errors."""

from __future__ import annotations

import inspect
import json
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydantic import ValidationError

from cpartnr.errors import InputFileError
from cpartnr.sim.events import (
    ActionEnded,
    ActionStarted,
    AgentDone,
    AgentWoken,
    EpisodeEnded,
    EventLog,
    LLMCall,
    MessageDelivered,
    MessageLost,
    MessageSent,
    NullEventLog,
    ObservationEvent,
    PropositionSatisfied,
    event_adapter,
)

PROMPT = [{"role": "system", "content": "You are…"}, {"role": "user", "content": 'Say "hi"'}]


def recorded_log() -> EventLog:
    """One event of every kind, through the typed recorders."""
    log = EventLog()
    log.action_started(step=0, agent="agent_0", action="Navigate[kitchen_1]", duration=88)
    log.observation(
        step=0, agent="agent_1", text='Successful execution!\nMessage from Agent_0: "ünïcode"'
    )
    log.llm_call(
        step=0,
        agent="agent_0",
        prompt=PROMPT,
        output="Thought: go\nNavigate[kitchen_1]",
        prompt_tokens=120,
        completion_tokens=9,
        latency_s=0.25,
    )
    log.llm_call(
        step=1,
        agent="agent_1",
        prompt="plain prompt",
        output="Wait[]",
        prompt_tokens=3,
        completion_tokens=2,
        latency_s=0.0,
    )
    log.message_sent(
        step=1,
        sender="agent_0",
        text="hi",
        feedback="Message delivered.",
        delivered_to=["agent_1"],
        reason="delivered",
    )
    log.message_delivered(step=1, recipient="agent_1", sender="agent_0", text="hi")
    log.message_sent(
        step=2,
        sender="agent_1",
        text="far",
        feedback="Message failed.",
        delivered_to=[],
        reason="out_of_range",
    )
    log.message_lost(step=2, sender="agent_1", recipient="agent_0", reason="out_of_range")
    log.action_ended(
        step=88,
        agent="agent_0",
        action="Navigate[kitchen_1]",
        result="Successful execution!",
        success=True,
    )
    log.proposition_satisfied(step=90, index=0, actor="agent_1")
    log.proposition_satisfied(step=91, index=1, actor=None)
    log.agent_done(step=92, agent="agent_1", reason="done")
    log.agent_woken(step=93, agent="agent_1")
    log.episode_ended(step=94, success=False, percent_complete=0.5, sim_steps=94, truncated=False)
    return log


def built_log() -> EventLog:
    """The same events as :func:`recorded_log`, as ready models through ``append``."""
    log = EventLog()
    for event in (
        ActionStarted(step=0, agent="agent_0", action="Navigate[kitchen_1]", duration=88),
        ObservationEvent(
            step=0, agent="agent_1", text='Successful execution!\nMessage from Agent_0: "ünïcode"'
        ),
        LLMCall(
            step=0,
            agent="agent_0",
            prompt=PROMPT,
            output="Thought: go\nNavigate[kitchen_1]",
            prompt_tokens=120,
            completion_tokens=9,
            latency_s=0.25,
        ),
        LLMCall(
            step=1,
            agent="agent_1",
            prompt="plain prompt",
            output="Wait[]",
            prompt_tokens=3,
            completion_tokens=2,
            latency_s=0.0,
        ),
        MessageSent(
            step=1,
            sender="agent_0",
            text="hi",
            feedback="Message delivered.",
            delivered_to=["agent_1"],
            reason="delivered",
        ),
        MessageDelivered(step=1, recipient="agent_1", sender="agent_0", text="hi"),
        MessageSent(
            step=2,
            sender="agent_1",
            text="far",
            feedback="Message failed.",
            delivered_to=[],
            reason="out_of_range",
        ),
        MessageLost(step=2, sender="agent_1", recipient="agent_0", reason="out_of_range"),
        ActionEnded(
            step=88,
            agent="agent_0",
            action="Navigate[kitchen_1]",
            result="Successful execution!",
            success=True,
        ),
        PropositionSatisfied(step=90, index=0, actor="agent_1"),
        PropositionSatisfied(step=91, index=1, actor=None),
        AgentDone(step=92, agent="agent_1", reason="done"),
        AgentWoken(step=93, agent="agent_1"),
        EpisodeEnded(step=94, success=False, percent_complete=0.5, sim_steps=94, truncated=False),
    ):
        log.append(event)
    return log


def test_every_kind_is_covered() -> None:
    kinds = {event.kind for event in recorded_log()}
    assert len(kinds) == 11


def test_recorders_and_models_give_the_same_log() -> None:
    assert recorded_log() == built_log()
    assert recorded_log().to_jsonl() == built_log().to_jsonl()
    assert len(recorded_log()) == 14


def test_round_trip_through_a_file(tmp_path: Path) -> None:
    path = tmp_path / "ep.jsonl"
    log = recorded_log()
    log.write_jsonl(path)
    back = EventLog.read_jsonl(path)
    assert back == log
    assert list(back) == list(built_log())
    assert path.read_bytes() == log.to_jsonl().encode("utf-8")


def test_jsonl_is_compact_with_kind_then_step_first() -> None:
    lines = recorded_log().to_jsonl().splitlines()
    assert len(lines) == 14
    for line in lines:
        assert line.startswith('{"kind":"')
        assert ', "' not in line and '": ' not in line
        assert list(json.loads(line))[:2] == ["kind", "step"]
    assert lines[0] == (
        '{"kind":"action_started","step":0,"agent":"agent_0",'
        '"action":"Navigate[kitchen_1]","duration":88}'
    )


def test_to_jsonl_is_deterministic_and_iteration_is_repeatable() -> None:
    log = recorded_log()
    first = log.to_jsonl()
    assert first == log.to_jsonl() == recorded_log().to_jsonl()
    assert list(log) == list(log)


def test_empty_log() -> None:
    log = EventLog()
    assert len(log) == 0
    assert log.to_jsonl() == ""


def test_recorded_values_are_validated_when_read() -> None:
    log = EventLog()
    log.agent_done(step=1, agent="agent_0", reason="exhausted")  # type: ignore[arg-type]
    with pytest.raises(ValidationError):
        log.to_jsonl()


def test_models_are_strict() -> None:
    with pytest.raises(ValidationError):
        AgentWoken(step=1, agent="agent_0", mood="happy")  # type: ignore[call-arg]
    with pytest.raises(ValidationError):
        event_adapter().validate_python({"kind": "agent_woken", "agent": "agent_0"})


def _read_error(tmp_path: Path, lines: list[str]) -> str:
    path = tmp_path / "bad.jsonl"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    with pytest.raises(InputFileError) as info:
        EventLog.read_jsonl(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(str(path))
    return message


def test_unknown_kind_is_a_one_line_error(tmp_path: Path) -> None:
    good = '{"kind":"agent_woken","step":3,"agent":"agent_1"}'
    message = _read_error(tmp_path, [good, '{"kind":"teleported","step":4,"agent":"agent_1"}'])
    assert ": line 2: " in message
    assert "teleported" in message


def test_missing_field_bad_json_and_missing_file_are_one_line_errors(tmp_path: Path) -> None:
    missing = _read_error(tmp_path, ['{"kind":"agent_woken","agent":"agent_1"}'])
    assert "line 1.agent_woken.step: field required" in missing
    assert "line 1" in _read_error(tmp_path, ["{not json"])
    with pytest.raises(InputFileError, match="no such file"):
        EventLog.read_jsonl(tmp_path / "absent.jsonl")


def test_blank_lines_are_skipped(tmp_path: Path) -> None:
    path = tmp_path / "ep.jsonl"
    path.write_text("\n" + recorded_log().to_jsonl() + "\n\n", encoding="utf-8")
    assert EventLog.read_jsonl(path) == recorded_log()


texts = st.text(alphabet=st.characters(blacklist_categories=["Cs"]))


@given(
    step=st.integers(min_value=0, max_value=10**9),
    text=texts,
    feedback=texts,
    latency=st.floats(min_value=0.0, max_value=1e6, allow_nan=False),
)
def test_any_text_survives_the_round_trip(
    step: int, text: str, feedback: str, latency: float
) -> None:
    log = EventLog()
    log.message_sent(
        step=step,
        sender="agent_0",
        text=text,
        feedback=feedback,
        delivered_to=["agent_1"],
        reason="delivered",
    )
    log.llm_call(
        step=step,
        agent="agent_1",
        prompt=[{"role": "user", "content": text}],
        output=text,
        prompt_tokens=1,
        completion_tokens=2,
        latency_s=latency,
    )
    log.observation(step=step, agent="agent_1", text=text)
    adapter = event_adapter()
    back = [adapter.validate_json(line) for line in log.to_jsonl().split("\n")[:-1]]
    assert back == list(log)


def test_line_separators_inside_texts_survive_a_file(tmp_path: Path) -> None:
    log = EventLog()
    log.observation(step=1, agent="agent_0", text="a\u2028b\x85c\rd\x1ce")
    log.write_jsonl(tmp_path / "ep.jsonl")
    assert EventLog.read_jsonl(tmp_path / "ep.jsonl") == log


RECORDERS = tuple(
    name
    for name, value in vars(EventLog).items()
    if callable(value) and not name.startswith("_") and name not in ("to_jsonl", "write_jsonl")
)


def test_the_null_log_overrides_every_recorder_and_keeps_nothing() -> None:
    assert "message_sent" in RECORDERS and "append" in RECORDERS
    missing = [name for name in RECORDERS if name not in vars(NullEventLog)]
    assert missing == []
    log = NullEventLog()
    log.action_started(step=0, agent="agent_0", action="Wait[]", duration=600)
    log.append(AgentWoken(step=1, agent="agent_0"))
    assert len(log) == 0 and log.to_jsonl() == "" and log == EventLog()
    assert NullEventLog.recording is False and EventLog.recording is True


SAMPLES: dict[str, dict[str, Any]] = {
    "action_started": {"step": 1, "agent": "agent_0", "action": "Wait[]", "duration": 600},
    "action_ended": {
        "step": 2,
        "agent": "agent_1",
        "action": "Wait[]",
        "result": "ok",
        "success": True,
    },
    "observation": {"step": 3, "agent": "agent_0", "text": "seen"},
    "message_sent": {
        "step": 4,
        "sender": "agent_1",
        "text": "hi",
        "feedback": "sent",
        "delivered_to": ["agent_0"],
        "reason": "delivered",
    },
    "message_delivered": {"step": 5, "recipient": "agent_0", "sender": "agent_1", "text": "hi"},
    "message_lost": {"step": 6, "sender": "agent_0", "recipient": "agent_1", "reason": "lost"},
    "agent_done": {"step": 7, "agent": "agent_1", "reason": "script_end"},
    "agent_woken": {"step": 8, "agent": "agent_0"},
    "proposition_satisfied": {"step": 9, "index": 4, "actor": "agent_1"},
    "llm_call": {
        "step": 10,
        "agent": "agent_1",
        "prompt": "p",
        "output": "o",
        "prompt_tokens": 11,
        "completion_tokens": 12,
        "latency_s": 0.5,
    },
    "decision": {"step": 11, "agent": "agent_1", "think_s": 2.5},
    "walk": {
        "step": 22,
        "agent": "agent_0",
        "times": [10.0, 20.0, 21.5, 22.0],
        "points": [(1.0, 2.0), (1.0, 2.0), (1.0, 3.5), (1.5, 3.5)],
        "rooms": ["kitchen_1", "kitchen_1", "hallway_1", "hallway_1"],
        "end": "cut",
    },
    "skill_phase": {
        "step": 12,
        "agent": "agent_0",
        "skill": "Place",
        "args": ("cup_0", "on", "table_5", "None", "None"),
        "end": 17,
        "success": True,
    },
    "episode_ended": {
        "step": 13,
        "success": True,
        "percent_complete": 0.25,
        "sim_steps": 14,
        "truncated": False,
    },
}


@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_every_recorder_takes_its_model_fields_by_keyword(name: str) -> None:
    # Senders and recipients are both strings: a positional mix-up would go unnoticed.
    method = getattr(EventLog, name)
    params = list(inspect.signature(method).parameters.values())[1:]
    assert all(p.kind is inspect.Parameter.KEYWORD_ONLY for p in params)
    log = EventLog()
    method(log, **SAMPLES[name])
    (event,) = list(log)
    assert [p.name for p in params] == [f for f in type(event).model_fields if f != "kind"]
    assert {f: getattr(event, f) for f in SAMPLES[name]} == SAMPLES[name]


def test_every_recorder_has_a_sample() -> None:
    assert set(RECORDERS) - {"append", "later"} == set(SAMPLES)
