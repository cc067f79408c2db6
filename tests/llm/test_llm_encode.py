"""The request body's encoding: json.dumps's text, whatever was encoded before."""

from __future__ import annotations

import json
from typing import Any

from hypothesis import given, settings
from hypothesis import strategies as st

from cpartnr.agents.llm.prompt import Opening, PromptSet, Turn
from cpartnr.llm.encode import encode_body


def _dumps(body: dict[str, Any]) -> str:
    return json.dumps(body, ensure_ascii=False, separators=(",", ":"), allow_nan=False)


TEXT = st.text(max_size=40)


@settings(max_examples=150, deadline=None)
@given(parts=st.lists(TEXT, min_size=1, max_size=6), temperature=st.floats(0, 2))
def test_a_growing_prompt_encodes_as_json_dumps(parts: list[str], temperature: float) -> None:
    prompt = ""
    for part in parts:
        prompt += part  # each call extends the last: only the tail is encoded anew
        body = {"model": "m", "prompt": prompt, "temperature": temperature, "stop": ["x"]}
        assert encode_body(body) == _dumps(body)
    shorter = {"model": "m", "prompt": parts[0][:1], "max_tokens": 3}
    assert encode_body(shorter) == _dumps(shorter)


@settings(max_examples=100, deadline=None)
@given(contents=st.lists(TEXT, max_size=6), extra=st.dictionaries(TEXT, st.integers(), max_size=2))
def test_chat_messages_encode_as_json_dumps(contents: list[str], extra: dict[str, int]) -> None:
    messages = [{"role": "user", "content": c} for c in contents]
    body: dict[str, Any] = {"model": "m", "messages": messages, **extra}
    assert encode_body(body) == _dumps(body)
    assert encode_body(body) == _dumps(body)  # the memoised contents again
    odd: dict[str, Any] = {"model": "m", "messages": [{"role": "user", "content": [1, "a"]}]}
    assert encode_body(odd) == _dumps(odd)


def test_rendered_turns_are_memoised_and_unchanged() -> None:
    prompts = PromptSet.load()
    opening = Opening("system text", "the task")
    turns = [Turn(f"Navigate[t_{i}]", "Successful execution!", f"cup_{i}: t_{i}") for i in range(4)]
    first = prompts.completion(opening, turns), prompts.chat(opening, turns)
    assert prompts._rendered  # the past turns were kept
    assert (prompts.completion(opening, turns), prompts.chat(opening, turns)) == first
    prompts._rendered.clear()
    assert (prompts.completion(opening, turns), prompts.chat(opening, turns)) == first
