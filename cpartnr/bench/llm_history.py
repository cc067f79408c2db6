"""``llm-history``: the client's CPU per call against the length of the history.

One agent's calls are replayed without a server: the call before had one turn less, and
this one appends the latest (as after every decision: the history is append-only). The
call renders the prompt as the agent does (its
:class:`~cpartnr.agents.llm.transcript.Transcript`, one for the completions prompt and
one for the chat messages, the default pack) and encodes the request bodies as the
client sends them (:meth:`LLMClient.encode`). The figure is the CPU microseconds of one
such call at 5, 20 and 50 turns of history; a client whose per-call work does not grow
with the history keeps them flat (``flatness``: the 50-turn figure over the 5-turn one).
``cold`` is the same call with the transcripts started anew and every past turn rendered
anew (the memo emptied first): what a call costs after the history is cut, and what each
call cost before the transcript was kept.
"""

from __future__ import annotations

import time

from cpartnr.agents.llm.prompt import Cut, Opening, PromptSet, Turn
from cpartnr.agents.llm.transcript import Transcript
from cpartnr.bench.core import Figure, summarize
from cpartnr.llm.client import LLMClient, LLMRequest
from cpartnr.llm.options import LLMOptions

HISTORIES = (5, 20, 50)
SIZES = {True: (40, 3), False: (400, 7)}
"""quick -> (calls timed per history length and repeat, repeats)."""
_OBJECTS = "\n".join(f"cup_{i}: table_{i} in kitchen_1" for i in range(12))


def _turn(i: int) -> Turn:
    """A past turn of typical size (a thought and an action, a result, a dozen objects)."""
    output = f"Thought: the cup_{i} should go to the table.\nNavigate[table_{i}]\nAssigned!"
    return Turn(output, "Successful execution!", _OBJECTS, (f"Human: I took cup_{i}.",))


Clients = tuple[LLMClient, LLMClient]
"""The completions client and the chat client."""


def _transcripts(prompts: PromptSet) -> tuple[Transcript, Transcript]:
    """An agent's transcripts of both endpoints (ReAct mode), empty."""
    return Transcript(prompts, "completions", "react"), Transcript(prompts, "chat", "react")


def _call(
    pair: tuple[Transcript, Transcript], clients: Clients, opening: Opening, turns: list[Turn]
) -> int:
    """Render one call's prompt (both endpoints' forms) and encode its request bodies."""
    size = 0
    for transcript, client in zip(pair, clients, strict=True):
        messages, prompt, encoded = transcript.render(opening, turns, Cut())
        request = LLMRequest(messages, prompt, stop=("Assigned!",), encoded=encoded)
        size += len(client.encode(request).encode())
    return size


def cpu_per_call(history: int, calls: int, cold: bool) -> float:
    """CPU microseconds per call with ``history`` past turns (one timing of ``calls`` calls)."""
    prompts = PromptSet.load()
    clients = tuple(
        LLMClient(
            LLMOptions(urls=["http://127.0.0.1:9"], model="bench", cache_path=None, endpoint=e)
        )
        for e in ("completions", "chat")
    )
    opening = Opening(prompts.texts["system"], "Task: put the cups on the table.")
    before = [_turn(i) for i in range(history - 1)]
    extra = [_turn(history + k) for k in range(calls)]
    pair = _transcripts(prompts)
    spent = 0.0
    for k in range(calls):
        # The call before had one turn less; this one appends the latest (append-only).
        _call(pair, (clients[0], clients[1]), opening, before)
        now = [*before, extra[k]]
        if cold:
            prompts._rendered.clear()
            pair = _transcripts(prompts)
        start = time.process_time()
        _call(pair, (clients[0], clients[1]), opening, now)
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
