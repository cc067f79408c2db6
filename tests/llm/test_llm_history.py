"""The exact context budget: token counts, the cutting order, append-only prompts, counts."""

from __future__ import annotations

import itertools
import json
from typing import Any

import httpx
import pytest

from cpartnr.agents.llm.agent import LLMAgent, common_prefix
from cpartnr.agents.llm.prompt import LOW_WATER, Budget, Cut, PromptSet, Turn, plan_cut
from cpartnr.llm.client import LLMClient
from cpartnr.llm.options import LLMOptions
from cpartnr.llm.tokens import ESTIMATE, TokenCounter, estimate
from cpartnr.protocol.agent import ROBOT
from tests.agents.test_agents_llm import obs, view

CONTEXT, ANSWER = 1500, 40


def tokens_of(text: str) -> int:
    """The mock server's tokenizer: one token per 3 characters, rounded up."""
    return -(-len(text) // 3)


def chat_tokens(messages: list[dict[str, str]]) -> int:
    """What the mock server counts for a chat: ChatML's 5 tokens per message, plus 3."""
    return sum(tokens_of(m["content"]) + 5 for m in messages) + 3


class TokenServer:
    """llama-cpp-python in miniature: counts tokens, refuses prompts above its context."""

    def __init__(
        self, finish: str = "stop", routes: tuple[str, ...] = ("/extras",), context: int = CONTEXT
    ) -> None:
        self.finish = finish
        self.context = context
        self.routes = routes
        self.chats: list[list[dict[str, str]]] = []
        self.counts = 0

    def __call__(self, request: httpx.Request) -> httpx.Response:
        body = json.loads(request.content)
        path = request.url.path
        if path in ("/extras/tokenize/count", "/tokenize"):
            if not path.startswith(self.routes):
                return httpx.Response(404, json={"detail": "Not Found"})
            self.counts += 1
            return httpx.Response(
                200, json={"count": tokens_of(body.get("input") or body["prompt"])}
            )
        asked = chat_tokens(body["messages"]) + body["max_tokens"]
        if asked > self.context:
            return httpx.Response(
                400, json={"error": f"maximum context length; you requested {asked}"}
            )
        self.chats.append(body["messages"])
        usage = {"prompt_tokens": chat_tokens(body["messages"]), "completion_tokens": 9}
        choice = {"message": {"content": "Thought: go\nWait[]"}, "finish_reason": self.finish}
        return httpx.Response(200, json={"choices": [choice], "usage": usage})


def agent_on(server: TokenServer, **opts: Any) -> LLMAgent:
    options = LLMOptions(model="m", context_tokens=CONTEXT, max_tokens=ANSWER, **opts)
    client = LLMClient(options, transport=httpx.MockTransport(server))
    return LLMAgent(ROBOT, client=client)


async def test_a_long_history_is_cut_so_no_request_exceeds_the_context() -> None:
    server = TokenServer(finish="length")
    agent = agent_on(server)
    agent.reset(view())
    cuts = []
    for step in range(40):
        await agent.act(obs(f"Successful execution! step {step} " + "detail " * 40, step))
        cuts += [c.history_cut for c in agent.drain_calls() if c.history_cut is not None]
    assert len(server.chats) == 40  # no 400: every prompt fitted
    usage = agent.usage()
    assert usage.history_cuts == len(cuts) >= 2
    assert usage.truncated_answers == 40
    # Each text is counted once per episode: a few counts per cycle, not one per piece.
    assert server.counts <= 3 * 40 + 3
    for before, after in itertools.pairwise(cuts):
        assert after.dropped > before.dropped


async def test_prompts_only_grow_between_cuts_and_the_reused_share_is_recorded() -> None:
    server = TokenServer()
    agent = agent_on(server)
    agent.reset(view())
    shares, cut_at = [], []
    for step in range(25):
        await agent.act(obs(f"Successful execution! {step} " + "word " * 30, step))
        call = agent.drain_calls()[0]
        shares.append(call.reused_share)
        if call.history_cut is not None:
            cut_at.append(step)
    assert cut_at and shares[0] == 0.0
    for step in range(1, 25):
        previous, current = server.chats[step - 1], server.chats[step]
        if step in cut_at:
            assert current[:2] != previous[:2] or len(current) <= len(previous)
        else:  # append-only: the previous prompt is the start of this one
            assert current[: len(previous)] == previous and shares[step] > 0.5
    reused = agent.usage().reused_prompt_tokens
    assert 0 < reused < agent.usage().prompt_tokens


def test_the_cut_takes_old_worlds_first_then_the_oldest_turns_never_the_task() -> None:
    prompts = PromptSet.load()
    opening = prompts.opening(view(), "react", "W", "")
    world = "Furniture:\n" + "f" * 300
    turns = [Turn(f"Thought: {i}\nWait[]", f"result {i}", world) for i in range(6)]

    def size(cut: Cut) -> int:
        return sum(len(t) for t in prompts.pieces(opening, turns, cut))

    # A budget that the bare history fits below the low-water mark: only worlds go.
    bare = size(Cut(0, 5))
    only_worlds = plan_cut(prompts, opening, turns, Cut(), Budget(int(bare / LOW_WATER) + 1), len)
    assert only_worlds == Cut(0, 5) and size(Cut()) > bare
    # A tighter one: the oldest turns go too, down to the low-water mark.
    budget = Budget(int((bare + size(Cut(5, 5))) / 2 / LOW_WATER))
    cut = plan_cut(prompts, opening, turns, Cut(), budget, len)
    assert cut.bare == 5 and 0 < cut.dropped < 5
    kept = prompts.pieces(opening, turns, cut)
    assert kept[:2] == [opening.system, opening.task]
    assert kept[-1] == prompts.observation(turns[-1]) and world in kept[-1]
    assert sum(len(t) for t in kept) <= budget.limit * LOW_WATER
    # The same cut while the prompt fits (append-only), a deeper one when it does not.
    grown = [*turns, Turn("Thought: 6\nWait[]", "result 6", world)]
    assert plan_cut(prompts, opening, turns, cut, budget, len) == cut
    deeper = plan_cut(prompts, opening, [*grown, *grown], cut, budget, len)
    assert deeper.dropped > cut.dropped and deeper.bare == 2 * len(grown) - 1


async def test_token_counts_use_vllm_s_route_or_else_a_conservative_estimate() -> None:
    vllm = TokenServer(routes=("/tokenize",))
    async with httpx.AsyncClient(transport=httpx.MockTransport(vllm)) as http:
        counter = TokenCounter("http://h:1/v1", "m", http)
        assert await counter.count("abcdef") == 2 and counter.method == "/tokenize"
        nothing = TokenServer(routes=())
        counter = TokenCounter(
            "http://h:1/v1", "m", httpx.AsyncClient(transport=httpx.MockTransport(nothing))
        )
        assert await counter.count_all(["a" * 10, "b" * 11]) == [4, 5]
        assert counter.method == ESTIMATE and counter.requests == 2  # the routes, tried once
    assert estimate("x" * 25) == 10 and tokens_of("x" * 25) < estimate("x" * 25)


async def test_without_a_known_context_the_whole_history_is_sent_without_counting() -> None:
    server = TokenServer()
    client = LLMClient(LLMOptions(model="m"), transport=httpx.MockTransport(server))
    agent = LLMAgent(ROBOT, client=client)
    agent.reset(view())
    for step in range(3):
        await agent.act(obs(f"result {step}", step))
    assert server.counts == 0 and len(server.chats[-1]) == 2 + 2 * 2


@pytest.mark.parametrize("chars", [4000, 6000])
async def test_a_character_budget_still_works_for_servers_of_unknown_length(chars: int) -> None:
    server = TokenServer(context=10**6)
    client = LLMClient(
        LLMOptions(model="m", context_chars=chars), transport=httpx.MockTransport(server)
    )
    agent = LLMAgent(ROBOT, client=client)
    agent.reset(view())
    for step in range(12):
        await agent.act(obs(f"result {step} " + "z" * 200, step))
    assert server.counts == 0 and agent.usage().history_cuts >= 1
    assert sum(len(m["content"]) for m in server.chats[-1]) <= chars


def test_the_common_prefix_is_found_by_halving() -> None:
    assert common_prefix("", "abc") == 0 and common_prefix("abc", "abcdef") == 3
    assert common_prefix("abXdef", "abcdef") == 2 and common_prefix("abc", "xbc") == 0
    assert common_prefix("abcdef", "abc") == 3
