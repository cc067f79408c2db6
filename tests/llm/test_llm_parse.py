"""The ReAct parser's rules (the original's, and ``lenient_parser``), and bad LLM output never
crashes: Hypothesis on the ReAct and constrained parsers (targets.md)."""

from __future__ import annotations

import json
import random

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cpartnr.agents.llm.constrained import parse_constrained
from cpartnr.protocol.actions import (
    END_EXPRESSION,
    MESSAGE_TOOL,
    STOP_TOKEN,
    SYNTAX_ERROR,
    Action,
    parse_react,
)

CHOICE = "SendMessageTool[<message>]"
ERROR = "bad json"
# Characters str.splitlines breaks on: a message is one line of output.
LINE_BREAKS = "\n\r\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029"
one_line = st.text(st.characters(blacklist_characters=LINE_BREAKS)).filter(
    lambda s: STOP_TOKEN not in s
)


def _sane(action: Action, raw: str, lenient: bool) -> None:
    assert isinstance(action, Action)
    assert action.raw == raw
    if action.error is None:
        # The original's tool name is whatever stands before the "[" (even nothing).
        assert action.tool or not lenient
        assert all(isinstance(a, str) for a in action.args)
    else:
        assert action.tool == "" and action.error == SYNTAX_ERROR


@settings(max_examples=5_000, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.text(), st.booleans())
def test_any_unicode_text_parses_to_an_action_or_a_syntax_error(text: str, lenient: bool) -> None:
    _sane(parse_react(text, lenient), text, lenient)


@settings(max_examples=1_000, deadline=None)
@given(one_line, one_line)
def test_lenient_brackets_inside_a_message_survive(thought: str, message: str) -> None:
    output = f"Thought: {thought}\nSendMessageTool[{message}]\n{STOP_TOKEN} trailing [junk"
    action = parse_react(output, lenient=True)
    assert action.error is None
    assert action.tool == MESSAGE_TOOL
    assert action.args == (message.strip(),)


plain_message = one_line.filter(lambda s: "[" not in s and END_EXPRESSION not in s)


@settings(max_examples=1_000, deadline=None)
@given(plain_message, plain_message)
def test_a_message_is_the_originals_text(thought: str, message: str) -> None:
    """The text after the "[", less trailing "]", stripped (O utils.py:507-508, tool :182)."""
    output = f"Thought: {thought}\nSendMessageTool[{message}]\n{STOP_TOKEN} trailing [junk"
    action = parse_react(output)
    assert action.error is None and action.tool == MESSAGE_TOOL
    assert action.args == (message.rstrip("]").strip(),)


@settings(max_examples=1_000, deadline=None)
@given(
    st.lists(st.text(alphabet="abcxyz_019 ", min_size=1).filter(str.strip), min_size=1, max_size=5),
    st.booleans(),
)
def test_arguments_split_on_commas(args: list[str], lenient: bool) -> None:
    action = parse_react(f"Thought: t\nPlace[{', '.join(args)}]", lenient)
    assert action.tool == "Place"
    # The original strips a list's parts (O oracle_place_skill.py:105), not a lone argument.
    alone = len(args) == 1 and not lenient
    assert action.args == ((args[0],) if alone else tuple(a.strip() for a in args))


def test_empty_and_blank_outputs_are_syntax_errors() -> None:
    for lenient in (False, True):
        for text in ("", "   ", "\n\n", STOP_TOKEN, f"\n{STOP_TOKEN}Navigate[x]"):
            action = parse_react(text, lenient)
            assert action.error == SYNTAX_ERROR and action.raw == text


def test_a_line_without_brackets_is_the_originals_syntax_error() -> None:
    for lenient in (False, True):
        action = parse_react("Thought: I will walk.\nNavigate kitchen_1", lenient)
        assert action.error == SYNTAX_ERROR


def test_the_tool_name_is_everything_before_the_first_bracket() -> None:
    """O llm/instruct/utils.py:507: ``Navigate [x]`` names the tool ``"Navigate "``."""
    cases = {
        "Thought: go\nNavigate [counter_0]": ("Navigate ", ("counter_0",)),
        "Thought: go\nI will Navigate[counter_0] now": ("I will Navigate", ("counter_0] now",)),
        "Navigate[ counter_0 ]": ("Navigate", (" counter_0 ",)),
        "Thought: send\nSendMessageTool[hello] please": (MESSAGE_TOOL, ("hello] please",)),
        "SendMessageTool[ hi ]]]": (MESSAGE_TOOL, ("hi",)),
        "]Wait[": ("]Wait", ()),
        "Wait[]": ("Wait", ()),
    }
    for text, (tool, args) in cases.items():
        action = parse_react(text)
        assert (action.tool, action.args, action.error) == (tool, args, None), text
        assert action.text == f"{tool}[{', '.join(args)}]"


def test_the_lenient_parser_changes_exactly_the_parsing() -> None:
    """Our rules: the identifier before a "[" anywhere on the last line, stripped."""
    cases = {
        "Thought: go\nNavigate [counter_0]": ("Navigate", ("counter_0",)),
        "Thought: go\nI will Navigate[counter_0] now": ("Navigate", ("counter_0",)),
        "Navigate[ counter_0 ]": ("Navigate", ("counter_0",)),
        "Thought: send\nSendMessageTool[hello] please": (MESSAGE_TOOL, ("hello",)),
        "Thought: I am not Done[] yet\nExplore[kitchen_1]": ("Explore", ("kitchen_1",)),
    }
    for text, (tool, args) in cases.items():
        lenient = parse_react(text, lenient=True)
        assert (lenient.tool, lenient.args) == (tool, args), text
        assert parse_react(text).tool != tool or parse_react(text).args != args, text
        assert lenient.thought == parse_react(text).thought
    # Well-formed answers read the same under both rules.
    for text in ("Thought: a\nPlace[cup_0, on, table_1, None, None]\nAssigned!", "Done[]"):
        assert parse_react(text) == parse_react(text, lenient=True)


def test_done_anywhere_ends_the_agent() -> None:
    """O planner/llm_planner.py:661, 753: ``"Done[]" in llm_response``, a thought included."""
    action = parse_react("Thought: I am not Done[] yet\nExplore[kitchen_1]")
    assert action.tool == "Done" and action.args == () and action.error is None
    assert action.thought == "I am not Done[] yet"
    assert parse_react("Thought: done\nDone[]\nAssigned!").tool == "Done"
    # After the stop string it is not part of the answer.
    assert parse_react(f"Explore[kitchen_1]\n{STOP_TOKEN} Done[]").tool == "Explore"


def test_a_second_bracket_does_not_crash() -> None:
    """The original crashes (``split("[")`` gives 3 parts, O utils.py:507); one "]" goes."""
    action = parse_react("SendMessageTool[I found [the cup]]")
    assert action.tool == MESSAGE_TOOL and action.args == ("I found [the cup]",)
    assert parse_react("Navigate[a[b]").args == ("a[b",)


def test_a_100_kb_output_parses_quickly() -> None:
    rng = random.Random(0)
    junk = "".join(rng.choice("ab[] ,\n\u00e9\u4e2d") for _ in range(100_000))
    for lenient in (False, True):
        for text in (junk, "Thought: " + "x" * 100_000 + "\nWait[]", "[" * 100_000):
            _sane(parse_react(text, lenient), text, lenient)
    message = "[" * 50_000 + "]" * 50_000
    assert parse_react(f"SendMessageTool[{message}]", lenient=True).args == (message,)
    assert parse_react(f"SendMessageTool[{message}]").args == (message,)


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
