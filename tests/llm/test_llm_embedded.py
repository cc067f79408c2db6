"""The real embedded server: a long history never overflows its context; the cache's bytes."""

from __future__ import annotations

import numpy as np
import pytest

from cpartnr.agents.llm.agent import LLMAgent
from cpartnr.llm.client import open_llm
from cpartnr.llm.local import LOCAL_N_CTX
from cpartnr.llm.options import LLMOptions
from cpartnr.llm.statecache import TrueSizeRAMCache, state_bytes
from cpartnr.protocol.agent import ROBOT
from tests.agents.test_agents_llm import obs, view

pytestmark = pytest.mark.integration
CALLS = 3


async def test_a_long_history_is_cut_and_never_gets_an_http_400() -> None:
    options = LLMOptions(local=True, max_retries=0, timeout_s=900.0)  # a busy machine is slow
    async with open_llm(options) as client:
        agent = LLMAgent(ROBOT, client=client)
        agent.reset(view())
        prompt_tokens = []
        # The first observation is short (it is in the opening, which is never cut); each
        # later one is about 1,800 tokens: the 4,096 of the context overflow on the third
        # call without a cut (the old failure was an HTTP 400 there). The fewest calls
        # that need a cut: half the prompt evaluation of six calls of 1,000 tokens.
        for step in range(CALLS):
            text = f"Successful execution! step {step}. "
            text += "The cup_1 is on table_2. " * (180 if step else 0)
            await agent.act(obs(text, step))
            prompt_tokens += [call.prompt_tokens for call in agent.drain_calls()]
        assert client.tokens.method == "/extras/tokenize/count"
    usage = agent.usage()
    assert usage.calls == CALLS and usage.history_cuts >= 1
    assert max(prompt_tokens) + options.max_tokens <= LOCAL_N_CTX
    assert max(prompt_tokens) > LOCAL_N_CTX // 2  # the history was long, not emptied


class _State:
    def __init__(self, kv: int, vocab: int) -> None:
        self.llama_state_size = kv
        self.scores = np.zeros((4, vocab), dtype=np.single)
        self.input_ids = np.zeros(10, dtype=np.intc)


def test_the_prompt_cache_counts_logits_and_tokens_too_and_evicts_by_them() -> None:
    state = _State(1000, 250)
    assert state_bytes(state) == 1000 + 4 * 250 * 4 + 10 * 4
    kept = 1000 + 1 * 250 * 4 + 10 * 4  # one row of logits is kept
    cache = TrueSizeRAMCache(capacity_bytes=3 * kept)
    for first in range(5):
        cache[(first, 1, 2)] = _State(1000, 250)
    # llama-cpp-python's own count (the KV part alone) would have kept all five.
    assert len(cache.cache_state) == 3 and cache.cache_size == 3 * kept
    assert (4, 1, 2, 3) in cache and (0, 1, 2) not in cache
    assert cache[(4, 1, 2, 3)].scores.shape == (1, 250)
