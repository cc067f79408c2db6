"""The append-only transcript: the pack's prompts exactly, and bodies as json.dumps gives them."""

from __future__ import annotations

import dataclasses
import json

from hypothesis import given, settings
from hypothesis import strategies as st

from cpartnr.agents.llm.prompt import Cut, Opening, PromptSet, Turn
from cpartnr.agents.llm.transcript import Transcript
from cpartnr.llm.client import LLMClient, LLMRequest
from cpartnr.llm.options import LLMOptions

BUILT_IN = PromptSet.load()
TEXT = st.text(st.characters(codec="utf-8"), max_size=12) | st.sampled_from([" ", "\n", "\t \n"])
TURN = st.builds(
    Turn,
    output=TEXT,
    result=TEXT,
    objects=TEXT,
    messages=st.lists(TEXT, max_size=2).map(tuple),
    woken=st.booleans(),
)
TEMPLATES = st.sampled_from(
    [
        BUILT_IN.texts["completion"],
        "$system\n\n$task\n$history\n\nAssistant: ",
        "$system $task",  # no history: rendered whole
        "$history$system",
        "$system $history $task $history",
    ]
)


def _dumps(value: object) -> str:
    return json.dumps(value, ensure_ascii=False, separators=(",", ":"), allow_nan=False)


def _pack(template: str, cue: str, trim: bool) -> PromptSet:
    return dataclasses.replace(
        BUILT_IN,
        texts={**BUILT_IN.texts, "completion": template},
        strings={**BUILT_IN.strings, "react_cue": cue},
        generation=BUILT_IN.generation.model_copy(update={"trim_end": trim}),
    )


def _client(endpoint: str, extra: str | None = None) -> LLMClient:
    options = LLMOptions(
        urls=["http://127.0.0.1:9"],
        model="m\u00e9",
        cache_path=None,
        endpoint=endpoint,
        extra=extra,
    )
    return LLMClient(options)


@settings(max_examples=120, deadline=None)
@given(
    turns=st.lists(TURN, max_size=6),
    cuts=st.lists(st.tuples(st.integers(0, 3), st.integers(0, 4)), min_size=1, max_size=6),
    system=TEXT,
    task=TEXT,
    template=TEMPLATES,
    cue=st.sampled_from(["", "Thought:", " \n"]),
    trim=st.booleans(),
    mode=st.sampled_from(["react", "constrained"]),
    extra=st.sampled_from([None, '{"top_p": 0.9}', '{"model": "x"}', '{"prompt": 1}']),
)
def test_each_call_is_the_packs_prompt_and_its_body_is_json_dumps(
    turns: list[Turn],
    cuts: list[tuple[int, int]],
    system: str,
    task: str,
    template: str,
    cue: str,
    trim: bool,
    mode: str,
    extra: str | None,
) -> None:
    prompts = _pack(template, cue, trim)
    opening = Opening(system, task)
    for endpoint in ("chat", "completions"):
        client = _client(endpoint, extra)
        transcript = Transcript(prompts, endpoint, mode)
        for count in range(len(turns) + 1):
            dropped, bare = cuts[min(count, len(cuts) - 1)]
            cut = Cut(min(dropped, max(0, count - 1)), bare)
            now = turns[:count]
            messages, prompt, encoded = transcript.render(opening, now, cut)
            if endpoint == "chat":
                assert list(messages) == prompts.chat(opening, now, cut, mode) and prompt is None
                assert encoded.text == _dumps(list(messages))
            else:
                assert prompt == prompts.completion(opening, now, cut, mode) and not messages
                assert encoded.text == _dumps(prompt)
            request = LLMRequest(messages, prompt, stop=("Assigned!",), encoded=encoded)
            assert client.encode(request) == _dumps(client.body(request))


def test_a_call_after_the_last_appends_and_a_new_cut_starts_again() -> None:
    turns = [Turn(f"Navigate[t_{i}]", "Successful execution!", f"cup_{i}: t_{i}") for i in range(5)]
    opening = Opening("system", "task")
    transcript = Transcript(BUILT_IN, "chat", "react")
    first, _, _ = transcript.render(opening, turns[:3], Cut())
    again, _, _ = transcript.render(opening, turns, Cut())
    assert transcript.extended and again[: len(first)] == first
    assert all(a is b for a, b in zip(first, again, strict=False))  # kept, not made anew
    cut, _, _ = transcript.render(opening, turns, Cut(2, 4))
    assert not transcript.extended and list(cut) == BUILT_IN.chat(opening, turns, Cut(2, 4))
    fewer, _, _ = transcript.render(opening, turns[:2], Cut(2, 4))  # a new episode's turns
    assert not transcript.extended and list(fewer) == BUILT_IN.chat(opening, turns[:2], Cut(2, 4))
