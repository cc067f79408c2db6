"""The lean transport against real local servers that misbehave on purpose.

Every exchange test runs twice: through the httpx interface (``handle_async_request``, as
token counts go) and through the hot path (``post``, as completions go).
"""

from __future__ import annotations

import asyncio
import gzip
import json
from collections.abc import AsyncIterator, Awaitable, Callable
from dataclasses import dataclass, field
from typing import Any

import httpx
import pytest

from cpartnr.llm.client import LLMClient, LLMRequest, _tls_context
from cpartnr.llm.options import LLMOptions
from cpartnr.llm.transport import StreamTransport, Timeouts, needs_default_transport

Reply = Callable[[asyncio.StreamReader, asyncio.StreamWriter, bytes], Awaitable[bool]]
"""Answers one request (its body given); returns whether to keep the connection."""


@dataclass
class Server:
    """A raw asyncio HTTP/1.1 server with a pluggable way of answering."""

    reply: Reply
    url: str = ""
    connections: int = 0
    open_now: int = 0
    most_open: int = 0
    requests: list[bytes] = field(default_factory=list)

    async def handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self.connections += 1
        self.open_now += 1
        self.most_open = max(self.most_open, self.open_now)
        try:
            while True:
                head = await reader.readuntil(b"\r\n\r\n")
                length = 0
                for line in head.decode("latin-1").split("\r\n")[1:]:
                    name, _, value = line.partition(":")
                    if name.strip().lower() == "content-length":
                        length = int(value)
                body = await reader.readexactly(length) if length else b""
                self.requests.append(head + body)
                if not await self.reply(reader, writer, body):
                    break
        except (asyncio.IncompleteReadError, ConnectionError):
            pass
        finally:
            self.open_now -= 1
            writer.close()


Serve = Callable[[Reply], Awaitable["Server"]]
"""Starts a server that answers with the given reply."""


@pytest.fixture
async def serve() -> AsyncIterator[Serve]:
    servers: list[asyncio.Server] = []

    async def start(reply: Reply) -> Server:
        server = Server(reply)
        listener = await asyncio.start_server(server.handle, "127.0.0.1", 0)
        servers.append(listener)
        server.url = f"http://127.0.0.1:{listener.sockets[0].getsockname()[1]}"
        return server

    yield start
    for listener in servers:
        listener.close()
        await listener.wait_closed()


def _ok(payload: bytes, *extra: str) -> bytes:
    head = ["HTTP/1.1 200 OK", "Content-Type: application/json", *extra]
    head.append(f"Content-Length: {len(payload)}")
    return ("\r\n".join(head) + "\r\n\r\n").encode() + payload


async def echo(reader: asyncio.StreamReader, writer: asyncio.StreamWriter, body: bytes) -> bool:
    writer.write(_ok(b'{"echo": ' + json.dumps(body.decode()).encode() + b"}"))
    await writer.drain()
    return True


def slow_echo(delay_s: float) -> Reply:
    """Echo after a delay."""

    async def slow(r: asyncio.StreamReader, w: asyncio.StreamWriter, body: bytes) -> bool:
        await asyncio.sleep(delay_s)
        return await echo(r, w, body)

    return slow


def _transport(max_connections: int = 4, keepalive_expiry: float = 5.0) -> StreamTransport:
    return StreamTransport(
        ssl_context=_tls_context(),
        max_connections=max_connections,
        keepalive_expiry=keepalive_expiry,
    )


Send = Callable[..., Awaitable[tuple[int, Any]]]
"""``send(transport, url, body, timeout=5.0, pool=None)``: the status and the JSON answer."""


@pytest.fixture(params=["httpx", "post"])
def send(request: pytest.FixtureRequest) -> Send:
    """Send by the httpx interface or by the hot path."""
    by_post = request.param == "post"

    async def one(
        transport: StreamTransport,
        url: str,
        body: bytes,
        timeout: float = 5.0,
        pool: float | None = None,
    ) -> tuple[int, Any]:
        if by_post:
            timeouts = Timeouts(timeout, timeout, timeout, pool or timeout)
            answer = await transport.post(url, body, [(b"Accept", b"*/*")], timeouts)
            return answer.status_code, json.loads(answer.content) if answer.content else None
        phases = {"connect": timeout, "read": timeout, "write": timeout, "pool": pool or timeout}
        request = httpx.Request("POST", url, content=body, extensions={"timeout": phases})
        reply = await transport.handle_async_request(request)
        await reply.aread()
        return reply.status_code, reply.json() if reply.content else None

    return one


async def test_sequential_requests_share_one_kept_alive_connection(
    serve: Serve, send: Send
) -> None:
    server = await serve(echo)
    transport = _transport()
    for i in range(5):
        assert await send(transport, server.url + "/v1/x", f"body {i}".encode()) == (
            200,
            {"echo": f"body {i}"},
        )
    await transport.aclose()
    assert transport.opened == 1 and server.connections == 1
    # The request line, the Host header and the body reached the server intact.
    first = server.requests[0].decode()
    assert first.startswith("POST /v1/x HTTP/1.1\r\n") and "host: 127.0.0.1:" in first.lower()
    assert "content-length: 6\r\n" in first.lower() and first.endswith("body 0")


async def test_a_connection_close_answer_is_not_reused(serve: Serve, send: Send) -> None:
    async def closing(r: asyncio.StreamReader, w: asyncio.StreamWriter, body: bytes) -> bool:
        w.write(_ok(b'{"n": 1}', "Connection: close"))
        await w.drain()
        return False

    server = await serve(closing)
    transport = _transport()
    for _ in range(3):
        assert await send(transport, server.url, b"x") == (200, {"n": 1})
    assert transport.opened == 3 == server.connections


async def test_a_chunked_answer_is_read_whole(serve: Serve, send: Send) -> None:
    async def chunked(r: asyncio.StreamReader, w: asyncio.StreamWriter, body: bytes) -> bool:
        w.write(b"HTTP/1.1 200 OK\r\nTransfer-Encoding: chunked\r\n\r\n")
        for part in (b'{"te', b'xt": "', b"chunks", b'"}'):
            w.write(f"{len(part):x};ext=1\r\n".encode() + part + b"\r\n")
            await w.drain()
            await asyncio.sleep(0.01)
        w.write(b"0\r\nX-Trailer: t\r\n\r\n")
        await w.drain()
        return True

    server = await serve(chunked)
    transport = _transport()
    for _ in range(2):
        assert await send(transport, server.url, b"x") == (200, {"text": "chunks"})
    assert transport.opened == 1


async def test_informational_answers_are_skipped_and_gzip_is_decoded(
    serve: Serve, send: Send
) -> None:
    payload = gzip.compress(b'{"z": 1}')

    async def zipped(r: asyncio.StreamReader, w: asyncio.StreamWriter, body: bytes) -> bool:
        w.write(b"HTTP/1.1 100 Continue\r\n\r\n")
        w.write(_ok(payload, "Content-Encoding: gzip"))
        await w.drain()
        return True

    server = await serve(zipped)
    transport = _transport()
    assert await send(transport, server.url, b"x") == (200, {"z": 1})
    assert await send(transport, server.url, b"x") == (200, {"z": 1})
    assert transport.opened == 1


async def test_an_http_1_0_answer_without_length_is_read_to_the_close(
    serve: Serve, send: Send
) -> None:
    async def old(r: asyncio.StreamReader, w: asyncio.StreamWriter, body: bytes) -> bool:
        w.write(b'HTTP/1.0 200 OK\r\nContent-Type: application/json\r\n\r\n{"old": true}')
        await w.drain()
        return False

    server = await serve(old)
    transport = _transport()
    assert await send(transport, server.url, b"x") == (200, {"old": True})
    assert await send(transport, server.url, b"x") == (200, {"old": True})
    assert transport.opened == 2


@pytest.mark.parametrize(
    "answer",
    [
        b"SMTP ready\r\n\r\n",
        b"HTTP/1.1 20 OK\r\n\r\n",
        b"HTTP/1.1 200 OK\r\nno colon here\r\n\r\n",
        b"HTTP/1.1 200 OK\r\nContent-Length: 2\r\nContent-Length: 3\r\n\r\nabc",
        b"HTTP/1.1 200 OK\r\nTransfer-Encoding: chunked\r\n\r\nzz\r\n",
    ],
)
async def test_a_malformed_answer_is_a_remote_protocol_error_and_never_reused(
    serve: Serve, send: Send, answer: bytes
) -> None:
    async def bad(r: asyncio.StreamReader, w: asyncio.StreamWriter, body: bytes) -> bool:
        w.write(answer)
        await w.drain()
        return True

    server = await serve(bad)
    transport = _transport()
    for _ in range(2):
        with pytest.raises(httpx.RemoteProtocolError):
            await send(transport, server.url, b"x")
    assert transport.opened == 2


async def test_a_header_with_a_line_break_is_refused_before_sending(serve: Serve) -> None:
    server = await serve(echo)
    transport = _transport()
    with pytest.raises(httpx.LocalProtocolError):
        await transport.post(server.url, b"x", [(b"X-Key", b"a\r\nEvil: 1")], Timeouts.of(5))
    assert server.requests == []


async def test_a_hung_server_gives_read_timeout_and_its_connection_is_dropped(
    serve: Serve, send: Send
) -> None:
    calls = 0

    async def hang_once(r: asyncio.StreamReader, w: asyncio.StreamWriter, body: bytes) -> bool:
        nonlocal calls
        calls += 1
        if calls == 1:
            await asyncio.sleep(5)
        return await echo(r, w, body)

    server = await serve(hang_once)
    transport = _transport()
    with pytest.raises(httpx.ReadTimeout):
        await send(transport, server.url, b"a", timeout=0.2)
    # The late answer to the first request must never be read as the second's.
    assert await send(transport, server.url, b"b", timeout=0.2) == (200, {"echo": "b"})
    assert transport.opened == 2


async def test_a_drop_mid_answer_is_a_remote_protocol_error(serve: Serve, send: Send) -> None:
    async def drop(r: asyncio.StreamReader, w: asyncio.StreamWriter, body: bytes) -> bool:
        w.write(b'HTTP/1.1 200 OK\r\nContent-Length: 100\r\n\r\n{"partial')
        await w.drain()
        return False

    server = await serve(drop)
    with pytest.raises(httpx.RemoteProtocolError):
        await send(_transport(), server.url, b"x")


async def test_a_drop_before_any_answer_is_a_remote_protocol_error(
    serve: Serve, send: Send
) -> None:
    async def silent(r: asyncio.StreamReader, w: asyncio.StreamWriter, body: bytes) -> bool:
        return False

    server = await serve(silent)
    with pytest.raises(httpx.RemoteProtocolError):
        await send(_transport(), server.url, b"x")


async def test_a_refused_port_is_a_connect_error(send: Send) -> None:
    with pytest.raises(httpx.ConnectError):
        await send(_transport(), "http://127.0.0.1:9/v1/x", b"x")


async def test_an_idle_connection_the_server_closed_is_not_reused(serve: Serve, send: Send) -> None:
    async def once(r: asyncio.StreamReader, w: asyncio.StreamWriter, body: bytes) -> bool:
        # Keep-alive answer, then the server closes anyway (as idle timeouts do).
        await echo(r, w, body)
        return False

    server = await serve(once)
    transport = _transport()
    assert await send(transport, server.url, b"1") == (200, {"echo": "1"})
    await asyncio.sleep(0.05)  # the close reaches the client's idle connection
    assert await send(transport, server.url, b"2") == (200, {"echo": "2"})
    assert transport.opened == 2


async def test_an_expired_idle_connection_is_replaced(serve: Serve, send: Send) -> None:
    server = await serve(echo)
    transport = _transport(keepalive_expiry=0.05)
    await send(transport, server.url, b"1")
    await asyncio.sleep(0.1)
    await send(transport, server.url, b"2")
    assert transport.opened == 2


async def test_requests_beyond_max_connections_wait_their_turn(serve: Serve, send: Send) -> None:
    server = await serve(slow_echo(0.05))
    transport = _transport(max_connections=3)
    replies = await asyncio.gather(
        *(send(transport, server.url, str(i).encode()) for i in range(12))
    )
    assert [r[1]["echo"] for r in replies] == [str(i) for i in range(12)]
    assert server.most_open <= 3 and transport.opened == 3


async def test_a_full_pool_past_its_timeout_is_a_pool_timeout(serve: Serve, send: Send) -> None:
    server = await serve(slow_echo(0.5))
    transport = _transport(max_connections=1)
    first = asyncio.ensure_future(send(transport, server.url, b"1"))
    await asyncio.sleep(0.01)
    with pytest.raises(httpx.PoolTimeout):
        await send(transport, server.url, b"2", pool=0.05)
    assert await first == (200, {"echo": "1"})


async def test_a_cancelled_request_closes_its_connection(serve: Serve, send: Send) -> None:
    server = await serve(slow_echo(0.3))
    transport = _transport(max_connections=1)
    pending = asyncio.ensure_future(send(transport, server.url, b"gone"))
    await asyncio.sleep(0.05)
    pending.cancel()
    with pytest.raises(asyncio.CancelledError):
        await pending
    # The slot is free again, and the answer meant for the cancelled call is not read.
    assert await send(transport, server.url, b"next") == (200, {"echo": "next"})
    # The cancelled call's socket was closed, not left open: only the live one remains.
    assert await _open_drops_to(server, 1)
    assert transport.opened == 2


async def test_a_closed_transport_refuses_requests(serve: Serve, send: Send) -> None:
    server = await serve(echo)
    transport = _transport()
    await send(transport, server.url, b"1")
    await transport.aclose()
    assert await _open_drops_to(server, 0)
    with pytest.raises(RuntimeError, match="closed"):
        await send(transport, server.url, b"2")


async def _open_drops_to(server: Server, n: int) -> bool:
    for _ in range(100):
        if server.open_now <= n:
            return True
        await asyncio.sleep(0.01)
    return False


async def test_the_llm_client_uses_the_lean_transport_end_to_end(serve: Serve) -> None:
    async def completion(r: asyncio.StreamReader, w: asyncio.StreamWriter, body: bytes) -> bool:
        sent = json.loads(body)
        text = f"Thought: {sent['messages'][0]['content']}\nWait[]"
        answer = {"choices": [{"message": {"content": text}, "finish_reason": "stop"}]}
        w.write(_ok(json.dumps(answer).encode()))
        await w.drain()
        return True

    server = await serve(completion)
    options = LLMOptions(urls=[server.url], model="m", max_in_flight=4, cache_path=None)
    async with LLMClient(options) as client:
        answers = await asyncio.gather(
            *(
                client.complete(LLMRequest(messages=({"role": "user", "content": f"q{i}"},)))
                for i in range(10)
            )
        )
    assert [a.text for a in answers] == [f"Thought: q{i}\nWait[]" for i in range(10)]
    assert server.connections <= 4


def test_a_proxy_from_the_environment_selects_httpx_own_transport(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    for name in ("http_proxy", "https_proxy", "all_proxy", "no_proxy"):
        monkeypatch.delenv(name, raising=False)
        monkeypatch.delenv(name.upper(), raising=False)
    assert not needs_default_transport(["http://10.0.0.5:8000"])
    monkeypatch.setenv("HTTP_PROXY", "http://proxy.example:3128")
    assert needs_default_transport(["http://10.0.0.5:8000"])
    assert not needs_default_transport(["https://api.example.com"])
    monkeypatch.setenv("NO_PROXY", "10.0.0.5")
    assert not needs_default_transport(["http://10.0.0.5:8000"])
