"""Bad LLM output never crashes: Hypothesis on the ReAct and constrained parsers (targets.md)."""

from __future__ import annotations

import json
import random

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cpartnr.agents.llm.constrained import parse_constrained
from cpartnr.protocol.actions import MESSAGE_TOOL, STOP_TOKEN, SYNTAX_ERROR, Action, parse_react

CHOICE = "SendMessageTool[<message>]"
ERROR = "bad json"
# Characters str.splitlines breaks on: a message is one line of output.
LINE_BREAKS = "\n\r\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029"
one_line = st.text(st.characters(blacklist_characters=LINE_BREAKS)).filter(
    lambda s: STOP_TOKEN not in s
)


def _sane(action: Action, raw: str) -> None:
    assert isinstance(action, Action)
    assert action.raw == raw
    if action.error is None:
        assert action.tool
        assert all(isinstance(a, str) for a in action.args)
    else:
        assert action.tool == "" and action.error == SYNTAX_ERROR


@settings(max_examples=10_000, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.text())
def test_any_unicode_text_parses_to_an_action_or_a_syntax_error(text: str) -> None:
    _sane(parse_react(text), text)


@settings(max_examples=1_000, deadline=None)
@given(one_line, one_line)
def test_brackets_inside_a_message_survive(thought: str, message: str) -> None:
    output = f"Thought: {thought}\nSendMessageTool[{message}]\n{STOP_TOKEN} trailing [junk"
    action = parse_react(output)
    assert action.error is None
    assert action.tool == MESSAGE_TOOL
    assert action.args == (message.strip(),)


@settings(max_examples=1_000, deadline=None)
@given(
    st.lists(st.text(alphabet="abcxyz_019 ", min_size=1).filter(str.strip), min_size=1, max_size=5)
)
def test_arguments_split_on_commas_and_strip(args: list[str]) -> None:
    action = parse_react(f"Thought: t\nPlace[{', '.join(args)}]")
    assert action.tool == "Place" and action.args == tuple(a.strip() for a in args)


def test_empty_and_blank_outputs_are_syntax_errors() -> None:
    for text in ("", "   ", "\n\n", STOP_TOKEN, f"\n{STOP_TOKEN}Navigate[x]"):
        action = parse_react(text)
        assert action.error == SYNTAX_ERROR and action.raw == text


def test_a_line_without_brackets_is_the_originals_syntax_error() -> None:
    action = parse_react("Thought: I will walk.\nNavigate kitchen_1")
    assert action.error == SYNTAX_ERROR


def test_a_100_kb_output_parses_quickly() -> None:
    rng = random.Random(0)
    junk = "".join(rng.choice("ab[] ,\n\u00e9\u4e2d") for _ in range(100_000))
    for text in (junk, "Thought: " + "x" * 100_000 + "\nWait[]", "[" * 100_000):
        _sane(parse_react(text), text)
    message = "[" * 50_000 + "]" * 50_000
    action = parse_react(f"SendMessageTool[{message}]")
    assert action.args == (message,)


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.text(),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(), inner, max_size=3),
    max_leaves=8,
)
answers = st.fixed_dictionaries(
    {},
    optional={
        "thought": json_values,
        "action": st.sampled_from([CHOICE, "Wait[]", "Navigate[x]", "junk"]) | json_values,
        "message": json_values,
    },
)


@settings(max_examples=2_000, deadline=None)
@given(st.text() | answers.map(json.dumps))
def test_the_constrained_parser_never_raises(text: str) -> None:
    action = parse_constrained(text, message_choice=CHOICE, error=ERROR)
    assert isinstance(action, Action) and action.raw == text
    assert action.error in (None, ERROR)
    if action.error is None:
        assert action.tool


@settings(max_examples=500, deadline=None)
@given(st.text(max_size=300), st.text(max_size=300))
def test_a_constrained_message_keeps_its_text(thought: str, message: str) -> None:
    text = json.dumps({"thought": thought, "action": CHOICE, "message": message})
    action = parse_constrained(text, message_choice=CHOICE, error=ERROR)
    assert action.tool == MESSAGE_TOOL and action.args == (message.strip(),)
    assert action.thought == thought.strip()


def test_constrained_answers_become_calls_or_errors() -> None:
    def parse(text: str) -> Action:
        return parse_constrained(text, message_choice=CHOICE, error=ERROR)

    good = parse('{"thought": "go", "action": "Place[cup_0, on, table_5, None, None]"}')
    assert good.tool == "Place" and good.args == ("cup_0", "on", "table_5", "None", "None")
    assert good.thought == "go"
    assert parse('{"thought": "x", "action": "no brackets"}').error == ERROR
    assert parse('{"thought": "x", "act').error == ERROR
    assert parse('["Wait[]"]').error == ERROR
    assert parse('{"action": 3}').error == ERROR
    assert parse("[" * 10_000 + "]" * 10_000).error == ERROR
