"""Per-agent options, extra request fields, and the client's per-agent views."""

from __future__ import annotations

from pathlib import Path

import pytest
from pydantic import ValidationError

from cpartnr.llm.cache import ResponseCache
from cpartnr.llm.client import LLMClient, LLMRequest
from cpartnr.llm.options import LLMOptions

REQUEST = LLMRequest(messages=({"role": "user", "content": "hi"},))


def test_an_agent_overrides_only_what_it_names() -> None:
    options = LLMOptions(
        urls=["http://a:1/v1"], model="m", robot_model="r", human_urls=["http://h:2/v1"]
    )
    robot, human = options.for_role("robot"), options.for_role("human")
    assert (robot.model, robot.urls, robot.temperature) == ("r", ["http://a:1/v1"], 0.0)
    assert (human.model, human.urls) == ("m", ["http://h:2/v1"])
    assert LLMOptions(model="m").for_role("robot") == LLMOptions(model="m")
    local = LLMOptions(local=True, human_urls=["http://h:2/v1"])
    assert local.for_role("robot").local and not local.for_role("human").local


def test_the_embedded_server_cannot_be_one_agents_own() -> None:
    with pytest.raises(ValidationError, match="use --llm local"):
        LLMOptions(robot_urls=["local"])


async def test_extra_fields_go_into_every_body_and_the_cache_key() -> None:
    plain = LLMClient(LLMOptions(model="m"))
    extra = LLMClient(LLMOptions(model="m", extra='{"top_p": 0.9}'))
    try:
        assert extra.body(REQUEST)["top_p"] == 0.9 and "top_p" not in plain.body(REQUEST)
        assert extra.key(REQUEST) != plain.key(REQUEST)
        assert extra.options.extra == '{"top_p":0.9}'  # canonical: spacing does not matter
    finally:
        await plain.aclose()
        await extra.aclose()


async def test_a_view_shares_the_client_but_asks_with_its_own_model(tmp_path: Path) -> None:
    cache = ResponseCache(tmp_path / "c.sqlite")
    client = LLMClient(LLMOptions(model="m"), cache=cache)
    view = client.view(model="r", temperature=0.7)
    try:
        assert view.cache is client.cache and view.totals is client.totals
        assert view._limit is client._limit  # one bound on requests in flight
        assert view.body(REQUEST)["model"] == "r" and view.body(REQUEST)["temperature"] == 0.7
        assert view.key(REQUEST) != client.key(REQUEST)
        assert view.tokens.model == "r" and client.tokens.model == "m"
        assert client.view() is client
        await view.aclose()  # closes nothing: the client still owns the cache
        assert cache.get(client.key(REQUEST)) is None
    finally:
        await client.aclose()
