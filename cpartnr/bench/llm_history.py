"""``llm-history``: the client's CPU per call against the length of the history.

One agent's calls are replayed without a server: the call before had one turn less, and
this one appends the latest (as after every decision: the history is append-only). The
call renders the prompt (the completions prompt and the chat messages, the default
pack), builds the request bodies (:meth:`LLMClient.body`) and encodes them as the client
sends them (:func:`~cpartnr.llm.encode.encode_body`). The figure is the CPU microseconds
of one such call at 5, 20 and 50 turns of history; a client whose per-call work does not
grow with the history keeps them flat (``flatness``: the 50-turn figure over the 5-turn
one). ``cold`` is the same call with every past turn rendered anew (the memo emptied
first): the rendering part of the per-call work before turns were rendered once.
"""

from __future__ import annotations

import time

from cpartnr.agents.llm.prompt import Opening, PromptSet, Turn
from cpartnr.bench.core import Figure, summarize
from cpartnr.llm.client import LLMClient, LLMRequest
from cpartnr.llm.encode import encode_body
from cpartnr.llm.options import LLMOptions

HISTORIES = (5, 20, 50)
SIZES = {True: (40, 3), False: (400, 7)}
"""quick -> (calls timed per history length and repeat, repeats)."""
_OBJECTS = "\n".join(f"cup_{i}: table_{i} in kitchen_1" for i in range(12))


def _turn(i: int) -> Turn:
    """A past turn of typical size (a thought and an action, a result, a dozen objects)."""
    output = f"Thought: the cup_{i} should go to the table.\nNavigate[table_{i}]\nAssigned!"
    return Turn(output, "Successful execution!", _OBJECTS, (f"Human: I took cup_{i}.",))


def _call(prompts: PromptSet, client: LLMClient, opening: Opening, turns: list[Turn]) -> int:
    """Render one call's prompt (both endpoints' forms), build and encode its body."""
    prompt = prompts.completion(opening, turns)
    messages = tuple(prompts.chat(opening, turns))
    size = 0
    for request in (LLMRequest((), prompt), LLMRequest(messages, None)):
        body = client.body(request)
        size += len(encode_body(body).encode())
    return size


def cpu_per_call(history: int, calls: int, cold: bool) -> float:
    """CPU microseconds per call with ``history`` past turns (one timing of ``calls`` calls)."""
    prompts = PromptSet.load()
    client = LLMClient(LLMOptions(urls=["http://127.0.0.1:9"], model="bench", cache_path=None))
    opening = Opening(prompts.texts["system"], "Task: put the cups on the table.")
    turns = [_turn(i) for i in range(history)]
    extra = [_turn(history + k) for k in range(calls)]
    spent = 0.0
    for k in range(calls):
        # The call before had one turn less; this one appends the latest (append-only).
        _call(prompts, client, opening, turns[:-1])
        now = [*turns[:-1], extra[k]]
        if cold:
            prompts._rendered.clear()
        start = time.process_time()
        _call(prompts, client, opening, now)
        spent += time.process_time() - start
    return 1e6 * spent / calls


def run(quick: bool) -> list[Figure]:
    """CPU per call at each history length, incremental and cold, ``repeats`` times."""
    calls, repeats = SIZES[quick]
    figures: list[Figure] = []
    medians: dict[int, float] = {}
    for cold in (False, True):
        for history in HISTORIES:
            runs = [cpu_per_call(history, calls, cold) for _ in range(repeats)]
            name = f"cpu_per_call_h{history}" + ("_cold" if cold else "")
            figure = summarize("llm-history", name, "us", runs, details={"turns": history})
            figures.append(figure)
            if not cold:
                medians[history] = figure.median
    flat = medians[HISTORIES[-1]] / medians[HISTORIES[0]]
    figures.append(summarize("llm-history", "flatness_h50_over_h5", "x", [flat]))
    return figures
