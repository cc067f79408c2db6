"""The LLM client against httpx's mock transport (every fault) and a small real HTTP server."""

from __future__ import annotations

import asyncio
import json
import threading
from collections.abc import AsyncIterator, Callable, Iterator
from datetime import UTC, datetime, timedelta
from email.utils import format_datetime
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

import httpx
import pytest

from cpartnr.errors import InfrastructureError, LLMError
from cpartnr.llm.cache import ResponseCache
from cpartnr.llm.client import LLMClient, LLMRequest
from cpartnr.llm.options import LLMOptions
from cpartnr.llm.retry import Backoff, parse_retry_after

CHAT = LLMRequest(messages=({"role": "user", "content": "hi"},), stop=("Assigned!",))
Handler = Callable[[httpx.Request], httpx.Response]


def completion(text: str = "Thought: go\nWait[]", prompt: int = 7, out: int = 3) -> dict[str, Any]:
    return {
        "choices": [
            {"index": 0, "message": {"role": "assistant", "content": text}, "finish_reason": "stop"}
        ],
        "usage": {"prompt_tokens": prompt, "completion_tokens": out},
    }


class Sleeps:
    """Records the waits instead of waiting."""

    def __init__(self) -> None:
        self.waits: list[float] = []

    async def __call__(self, seconds: float) -> None:
        self.waits.append(seconds)


def scripted(
    *steps: Callable[[httpx.Request], httpx.Response],
) -> tuple[Handler, list[httpx.Request]]:
    """A handler that plays the steps in order (the last one repeats) and keeps the requests."""
    seen: list[httpx.Request] = []

    def handler(request: httpx.Request) -> httpx.Response:
        seen.append(request)
        return steps[min(len(seen) - 1, len(steps) - 1)](request)

    return handler, seen


def ok(request: httpx.Request) -> httpx.Response:
    return httpx.Response(200, json=completion())


def refused(request: httpx.Request) -> httpx.Response:
    raise httpx.ConnectError("Connection refused", request=request)


def hang(request: httpx.Request) -> httpx.Response:
    raise httpx.ReadTimeout("timed out", request=request)


def status(code: int, **headers: str) -> Handler:
    return lambda request: httpx.Response(code, headers=headers, text="busy")


def not_json(request: httpx.Request) -> httpx.Response:
    return httpx.Response(200, text="<html>502 Bad Gateway</html>")


def cut_body(request: httpx.Request) -> httpx.Response:
    return httpx.Response(200, text='{"choices": [{"message": {"content": "Thou')


class _Truncated(httpx.AsyncByteStream):
    def __init__(self, request: httpx.Request) -> None:
        self.request = request

    async def __aiter__(self) -> AsyncIterator[bytes]:
        yield b'{"choices": [{"mes'
        raise httpx.RemoteProtocolError("peer closed connection", request=self.request)


def dropped(request: httpx.Request) -> httpx.Response:
    return httpx.Response(200, stream=_Truncated(request))


def client_for(handler: Handler, sleeps: Sleeps | None = None, **opts: Any) -> LLMClient:
    options = LLMOptions(model="m", max_retries=opts.pop("max_retries", 3), **opts)
    return LLMClient(options, transport=httpx.MockTransport(handler), sleep=sleeps or Sleeps())


async def test_a_plain_answer_is_parsed_with_its_tokens() -> None:
    handler, seen = scripted(ok)
    async with client_for(handler) as client:
        answer = await client.complete(CHAT)
    assert answer.text == "Thought: go\nWait[]"
    assert (answer.prompt_tokens, answer.completion_tokens, answer.attempts) == (7, 3, 1)
    assert not answer.cached
    body = json.loads(seen[0].content)
    assert seen[0].url.path == "/v1/chat/completions"
    assert body["stop"] == ["Assigned!"] and body["temperature"] == 0.0
    assert body["messages"] == [{"role": "user", "content": "hi"}] and body["model"] == "m"


@pytest.mark.parametrize(
    "fault",
    [refused, hang, status(500), status(503), status(429), not_json, cut_body, dropped],
    ids=["refused", "timeout", "500", "503", "429", "not-json", "cut-body", "dropped-stream"],
)
async def test_every_fault_is_retried_then_answered(fault: Handler) -> None:
    handler, seen = scripted(fault, fault, ok)
    sleeps = Sleeps()
    async with client_for(handler, sleeps) as client:
        answer = await client.complete(CHAT)
    assert answer.attempts == 3 and len(seen) == 3
    assert len(sleeps.waits) == 2
    assert answer.text.endswith("Wait[]")


@pytest.mark.parametrize("fault", [refused, hang, status(502), not_json, dropped])
async def test_a_spent_retry_limit_raises_llm_error_with_the_reason(fault: Handler) -> None:
    handler, seen = scripted(fault)
    async with client_for(handler, max_retries=2) as client:
        with pytest.raises(LLMError, match="no answer after 3 attempts; last: ") as info:
            await client.complete(CHAT)
    assert len(seen) == 3
    assert isinstance(info.value, InfrastructureError)


async def test_a_client_error_is_not_retried() -> None:
    handler, seen = scripted(status(400))
    async with client_for(handler) as client:
        with pytest.raises(LLMError, match="HTTP 400"):
            await client.complete(CHAT)
    assert len(seen) == 1


async def test_retry_after_seconds_is_honoured() -> None:
    handler, _ = scripted(status(429, **{"Retry-After": "7"}), ok)
    sleeps = Sleeps()
    async with client_for(handler, sleeps, backoff_s=0.01) as client:
        await client.complete(CHAT)
    assert sleeps.waits == [7.0]


async def test_retry_after_as_an_http_date_is_honoured() -> None:
    when = format_datetime(datetime.now(UTC) + timedelta(seconds=30), usegmt=True)
    handler, _ = scripted(status(429, **{"Retry-After": when}), ok)
    sleeps = Sleeps()
    async with client_for(handler, sleeps, backoff_s=0.01) as client:
        await client.complete(CHAT)
    assert 25.0 <= sleeps.waits[0] <= 30.0


def test_parse_retry_after_reads_both_forms_and_rejects_junk() -> None:
    now = datetime(2025, 1, 1, tzinfo=UTC)
    assert parse_retry_after("3", now) == 3.0
    assert parse_retry_after(format_datetime(now + timedelta(seconds=12), usegmt=True), now) == 12.0
    assert parse_retry_after(format_datetime(now - timedelta(seconds=12), usegmt=True), now) == 0.0
    assert parse_retry_after("soon", now) is None
    assert parse_retry_after(None, now) is None
    assert parse_retry_after("nan", now) is None
    assert parse_retry_after("999999", now) == 300.0


def test_backoff_grows_with_jitter_inside_its_ceiling_and_is_seeded() -> None:
    first = Backoff(base_s=1.0, cap_s=8.0, seed=3)
    waits = [first.delay(retry) for retry in range(6)]
    for retry, wait in enumerate(waits):
        assert 0.0 <= wait <= min(8.0, 2.0**retry)
    again = Backoff(base_s=1.0, cap_s=8.0, seed=3)
    assert [again.delay(retry) for retry in range(6)] == waits
    assert len(set(waits)) > 1
    assert Backoff(base_s=1.0, cap_s=8.0).delay(0, retry_after=20.0) == 20.0


async def test_urls_are_shared_round_robin_and_a_retry_moves_on() -> None:
    handler, seen = scripted(refused, ok, ok, ok)
    urls = ["http://a:1/v1", "http://b:2", "http://c:3/v1/"]
    async with client_for(handler, urls=urls) as client:
        for _ in range(3):
            await client.complete(CHAT)
    hosts = [r.url.host for r in seen]
    assert hosts == ["a", "b", "c", "a"]
    assert all(r.url.path == "/v1/chat/completions" for r in seen)


async def test_the_api_key_goes_only_into_the_header(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CPARTNR_TEST_KEY", "sk-secret-123")
    handler, seen = scripted(ok)
    async with client_for(handler, api_key_env="CPARTNR_TEST_KEY") as client:
        await client.complete(CHAT)
        key = client.key(CHAT)
        options_dump = client.options.model_dump_json()
    assert seen[0].headers["authorization"] == "Bearer sk-secret-123"
    assert b"sk-secret" not in seen[0].content
    assert "sk-secret" not in key and "sk-secret" not in options_dump


async def test_no_key_means_no_authorization_header(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("CPARTNR_TEST_KEY", raising=False)
    handler, seen = scripted(ok)
    async with client_for(handler, api_key_env="CPARTNR_TEST_KEY") as client:
        await client.complete(CHAT)
    assert "authorization" not in seen[0].headers


async def test_the_completions_endpoint_sends_a_raw_prompt() -> None:
    def handler(request: httpx.Request) -> httpx.Response:
        body = json.loads(request.content)
        assert request.url.path == "/v1/completions" and body["prompt"] == "Thought:"
        return httpx.Response(200, json={"choices": [{"text": " go\nDone[]"}], "usage": {}})

    async with client_for(handler, endpoint="completions") as client:
        answer = await client.complete(LLMRequest(prompt="Thought:"))
    assert answer.text == " go\nDone[]" and answer.prompt_tokens == 0


async def test_requests_in_flight_are_bounded() -> None:
    state = {"now": 0, "peak": 0}

    async def handler(request: httpx.Request) -> httpx.Response:
        state["now"] += 1
        state["peak"] = max(state["peak"], state["now"])
        await asyncio.sleep(0.01)
        state["now"] -= 1
        return httpx.Response(200, json=completion())

    options = LLMOptions(model="m", max_in_flight=3)
    async with LLMClient(options, transport=httpx.MockTransport(handler)) as client:
        await asyncio.gather(*(client.complete(CHAT) for _ in range(12)))
    assert state["peak"] == 3


async def test_a_cache_answers_the_second_identical_request(tmp_path: Path) -> None:
    handler, seen = scripted(ok)
    options = LLMOptions(model="m", cache_path=tmp_path / "c.sqlite")
    async with LLMClient(options, transport=httpx.MockTransport(handler)) as client:
        first = await client.complete(CHAT)
        second = await client.complete(CHAT)
        other = await client.complete(LLMRequest(messages=CHAT.messages, sample_index=1))
    assert len(seen) == 2
    assert (first.cached, second.cached, other.cached) == (False, True, False)
    assert second.text == first.text and second.latency_s == first.latency_s
    assert second.attempts == 0 and second.prompt_tokens == first.prompt_tokens


# A real local HTTP server that fails its first k calls, then answers.


class _Flaky(BaseHTTPRequestHandler):
    failures = 0
    calls = 0
    mode = "500"
    url = ""

    def do_POST(self) -> None:
        cls = type(self)
        cls.calls += 1
        self.rfile.read(int(self.headers.get("Content-Length", 0)))
        if cls.calls <= cls.failures:
            if cls.mode == "drop":
                self.connection.shutdown(2)
                return
            self.send_response(503 if cls.mode == "500" else 429)
            self.send_header("Retry-After", "0")
            self.send_header("Content-Length", "0")
            self.end_headers()
            return
        body = json.dumps(completion(f"Thought: call {cls.calls}\nWait[]")).encode()
        self.send_response(200)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, format: str, *args: Any) -> None:
        """Keep test output quiet."""


@pytest.fixture
def flaky() -> Iterator[type[_Flaky]]:
    handler: type[_Flaky] = type("Flaky", (_Flaky,), {"calls": 0, "failures": 0, "mode": "500"})
    server = ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    handler.url = f"http://127.0.0.1:{server.server_address[1]}"
    yield handler
    server.shutdown()
    server.server_close()
    thread.join()


@pytest.mark.parametrize("mode", ["500", "429", "drop"])
async def test_a_real_server_failing_k_times_is_outlasted(flaky: type[_Flaky], mode: str) -> None:
    flaky.failures, flaky.mode = 3, mode
    options = LLMOptions(
        urls=[flaky.url],
        model="m",
        max_retries=3,
        backoff_s=0.01,
        timeout_s=5.0,
    )
    async with LLMClient(options) as client:
        answer = await client.complete(CHAT)
    assert answer.text == "Thought: call 4\nWait[]" and answer.attempts == 4


async def test_a_real_server_failing_too_often_gives_llm_error(flaky: type[_Flaky]) -> None:
    flaky.failures = 10
    options = LLMOptions(
        urls=[flaky.url],
        model="m",
        max_retries=2,
        backoff_s=0.01,
        timeout_s=5.0,
    )
    async with LLMClient(options) as client:
        with pytest.raises(LLMError, match="HTTP 503"):
            await client.complete(CHAT)
    assert flaky.calls == 3


async def test_a_refused_port_gives_llm_error() -> None:
    options = LLMOptions(
        urls=["http://127.0.0.1:9"], model="m", max_retries=1, backoff_s=0.0, server_wait_s=0
    )
    async with LLMClient(options) as client:
        with pytest.raises(LLMError, match="ConnectError"):
            await client.complete(CHAT)


def test_options_reject_bad_urls_and_unknown_fields() -> None:
    with pytest.raises(ValueError, match="not an http"):
        LLMOptions(urls=["ftp://x"])
    with pytest.raises(ValueError, match="at least one"):
        LLMOptions(urls=[])
    with pytest.raises(ValueError, match="Extra inputs"):
        LLMOptions(api_key="sk-1")  # type: ignore[call-arg]


def test_the_cache_file_is_made_on_first_use(tmp_path: Path) -> None:
    path = tmp_path / "deep" / "c.sqlite"
    ResponseCache(path).close()
    assert path.exists()


async def test_identical_requests_in_flight_share_one_call(tmp_path: Path) -> None:
    seen: list[httpx.Request] = []

    async def slow(request: httpx.Request) -> httpx.Response:
        seen.append(request)
        await asyncio.sleep(0.05)
        return httpx.Response(200, json=completion())

    options = LLMOptions(model="m", cache_path=tmp_path / "c.sqlite")
    async with LLMClient(options, transport=httpx.MockTransport(slow)) as client:
        answers = await asyncio.gather(*(client.complete(CHAT) for _ in range(4)))
        other = await client.complete(LLMRequest(messages=CHAT.messages, sample_index=2))
    assert len(seen) == 2 and not other.cached
    assert [a.cached for a in answers] == [False, True, True, True]
    assert len({a.text for a in answers}) == 1 and client.totals.cache_hits == 3


async def test_without_a_cache_identical_requests_each_call() -> None:
    handler, seen = scripted(ok)
    async with client_for(handler) as client:
        await asyncio.gather(client.complete(CHAT), client.complete(CHAT))
    assert len(seen) == 2


async def test_a_shared_failure_reaches_every_waiter_once(tmp_path: Path) -> None:
    seen: list[httpx.Request] = []

    async def busy(request: httpx.Request) -> httpx.Response:
        seen.append(request)
        await asyncio.sleep(0.02)
        return httpx.Response(503)

    options = LLMOptions(model="m", cache_path=tmp_path / "c.sqlite", max_retries=1)
    async with LLMClient(options, transport=httpx.MockTransport(busy), sleep=Sleeps()) as client:
        results = await asyncio.gather(
            client.complete(CHAT), client.complete(CHAT), return_exceptions=True
        )
    assert all(isinstance(r, LLMError) for r in results) and len(seen) == 2


async def test_a_waiter_asks_again_when_the_owner_is_cancelled(tmp_path: Path) -> None:
    calls = {"n": 0}

    async def handler(request: httpx.Request) -> httpx.Response:
        calls["n"] += 1
        await asyncio.sleep(0.05 if calls["n"] == 1 else 0.0)
        return httpx.Response(200, json=completion(f"Thought: {calls['n']}\nWait[]"))

    options = LLMOptions(model="m", cache_path=tmp_path / "c.sqlite")
    async with LLMClient(options, transport=httpx.MockTransport(handler)) as client:
        owner = asyncio.create_task(client.complete(CHAT))
        await asyncio.sleep(0.01)
        waiter = asyncio.create_task(client.complete(CHAT))
        await asyncio.sleep(0.01)
        owner.cancel()
        answer = await waiter
    assert owner.cancelled() and answer.text == "Thought: 2\nWait[]" and not answer.cached
