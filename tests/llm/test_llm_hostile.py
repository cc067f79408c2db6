"""Hostile answers from a real server on 127.0.0.1 (issue 28, findings 5, 6 and 8).

A gzip bomb took the client to 8.5 GB; 10 MB answers for max_tokens 256 were accepted;
null, empty and cut answers were cached and replayed; a 401 quoting the key reached
results.jsonl and stderr.
"""

from __future__ import annotations

import resource
import time
from pathlib import Path

import pytest

from cpartnr.errors import LLMError
from cpartnr.llm.answers import answer_limit
from cpartnr.llm.cache import ResponseCache
from cpartnr.llm.client import LLMClient, LLMRequest
from cpartnr.llm.options import LLMOptions
from tests.llm.misbehaving import BOMB_BYTES, GOOD, Misbehaving

CHAT = LLMRequest(messages=({"role": "user", "content": "hi"},))
KEY = "sk-test-0123456789abcdefSECRET"


def options(server: Misbehaving, tmp_path: Path, **more: object) -> LLMOptions:
    fields: dict[str, object] = {
        "urls": [server.url],
        "model": "m",
        "max_retries": 1,
        "backoff_s": 0.0,
        "max_tokens": 256,
        "cache_path": tmp_path / "cache.sqlite",
        **more,
    }
    return LLMOptions.model_validate(fields)


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


@pytest.mark.parametrize("kind", ["big", "chunked", "close", "bomb"])
async def test_an_answer_over_the_bound_is_a_fault_retried_then_good(
    tmp_path: Path, kind: str
) -> None:
    with Misbehaving(answers=[kind, "good"]) as server:
        before = peak_rss_mb()
        started = time.monotonic()
        async with LLMClient(options(server, tmp_path)) as client:
            answer = await client.complete(CHAT)
            faults = dict(client.totals.faults)
        assert answer.text == GOOD and answer.attempts == 2  # retried like a server fault
        assert faults == {"AnswerTooLarge": 1}
        assert time.monotonic() - started < 30
        if kind == "bomb":  # it inflates to 256 MB; the client stopped at the bound
            assert peak_rss_mb() - before < BOMB_BYTES / (1 << 20) / 4


async def test_the_bound_is_a_small_multiple_of_max_tokens(tmp_path: Path) -> None:
    assert answer_limit(256) < 200_000 < 10 * 1024 * 1024
    with Misbehaving(answers=["big"]) as server:
        async with LLMClient(options(server, tmp_path)) as client:
            with pytest.raises(LLMError, match=r"larger than [\d,]+ bytes"):
                await client.complete(CHAT)


@pytest.mark.parametrize("kind", ["null", "empty", "length"])
async def test_an_incomplete_answer_is_not_cached(tmp_path: Path, kind: str) -> None:
    with Misbehaving(answers=[kind]) as bad:
        async with LLMClient(options(bad, tmp_path)) as client:
            first = await client.complete(CHAT)
        assert not first.cached
    assert ResponseCache(tmp_path / "cache.sqlite").stats().entries == 0
    with Misbehaving(answers=["good"]) as good:
        async with LLMClient(options(good, tmp_path)) as client:
            again = await client.complete(CHAT)
        assert not again.cached and again.text == GOOD and good.posts == 1
    with Misbehaving(answers=["good"]) as third:
        async with LLMClient(options(third, tmp_path)) as client:
            replay = await client.complete(CHAT)
        assert replay.cached and replay.text == GOOD and third.posts == 0


async def test_a_bad_answer_an_older_cache_holds_is_not_replayed(tmp_path: Path) -> None:
    from cpartnr.llm.cache import CachedResponse

    with Misbehaving(answers=["good"]) as good:
        async with LLMClient(options(good, tmp_path)) as client:
            stored = ResponseCache(tmp_path / "cache.sqlite")
            stored.put(client.key(CHAT), "m", CachedResponse("", 1, 0, 0.1, "stop"))
            answer = await client.complete(CHAT)
        assert not answer.cached and answer.text == GOOD and good.posts == 1
        assert stored.get(client.key(CHAT)) is not None
        assert stored.get(client.key(CHAT)).text == GOOD  # type: ignore[union-attr]


async def test_cut_answers_are_kept_only_when_asked_and_under_their_own_key(
    tmp_path: Path,
) -> None:
    with Misbehaving(answers=["length"]) as server:
        async with LLMClient(options(server, tmp_path, keep_cut_answers=True)) as keep:
            await keep.complete(CHAT)
            kept_key = keep.key(CHAT)
            again = await keep.complete(CHAT)
        assert again.cached and again.finish_reason == "length"
        async with LLMClient(options(server, tmp_path)) as plain:
            assert plain.key(CHAT) != kept_key
            fresh = await plain.complete(CHAT)
        assert not fresh.cached
