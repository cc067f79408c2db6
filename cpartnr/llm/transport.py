"""A lean HTTP/1.1 keep-alive transport for httpx, over asyncio streams and h11.

httpx's default transport (httpcore's connection pool on anyio) costs about 1 ms of CPU
per request on the benchmark machine, and its pool re-scans every connection and every
waiting request on each call. With 64 episodes in flight that CPU sits between a server's
answer and the next request, so the client, not the server, set the pace. This transport
does the same job for what an LLM sweep sends (small JSON requests, answers read whole)
in a fraction of the time:

- one keep-alive pool per transport: an idle connection to the request's origin is
  reused (unless its peer has closed it or it has been idle longer than
  ``keepalive_expiry``), else a new one is opened; at most ``max_connections`` requests
  are in flight, a request beyond that waits up to the pool timeout;
- h11 writes the request and parses the answer (content length, chunked, close-delimited);
  a connection whose exchange did not end cleanly, or that was cancelled mid-way, is
  closed, never reused;
- httpx's timeouts (``connect``, ``read``, ``write``, ``pool``) apply, and every fault is
  raised as the httpx exception the default transport raises (``ConnectError``,
  ``ReadTimeout``, ``RemoteProtocolError``, ...), so retries see no difference.

It does not speak HTTP/2 or go through proxies; :func:`needs_default_transport` tells
when httpx's own transport must be used instead.
"""

from __future__ import annotations

import asyncio
import contextlib
import ssl
import time
import urllib.request
from collections.abc import Iterable
from dataclasses import dataclass, field

import h11
import httpx

Origin = tuple[str, str, int]
"""Scheme, host, port."""

_READ_SIZE = 65536


@dataclass(eq=False)
class _Connection:
    """One open connection and its HTTP/1.1 state machine."""

    origin: Origin
    reader: asyncio.StreamReader
    writer: asyncio.StreamWriter
    state: h11.Connection = field(default_factory=lambda: h11.Connection(our_role=h11.CLIENT))
    idle_since: float = 0.0

    def reusable(self, now: float, expiry: float) -> bool:
        """Whether an idle connection may carry another request."""
        return (
            now - self.idle_since < expiry
            and not self.reader.at_eof()
            and not self.writer.is_closing()
        )

    def close(self) -> None:
        """Close without waiting (the transport's own close waits)."""
        self.writer.close()


class StreamTransport(httpx.AsyncBaseTransport):
    """httpx transport: HTTP/1.1 keep-alive connections over asyncio streams.

    Args:
        ssl_context: for ``https`` origins.
        max_connections: requests in flight at once (each on its own connection).
        max_keepalive: idle connections kept open for reuse.
        keepalive_expiry: seconds an idle connection stays reusable.
    """

    def __init__(
        self,
        *,
        ssl_context: ssl.SSLContext,
        max_connections: int,
        max_keepalive: int | None = None,
        keepalive_expiry: float = 5.0,
    ) -> None:
        self._ssl = ssl_context
        self._slots = asyncio.Semaphore(max(1, max_connections))
        self._max_keepalive = max_connections if max_keepalive is None else max_keepalive
        self._expiry = keepalive_expiry
        self._idle: dict[Origin, list[_Connection]] = {}
        self._closed = False
        self.opened = 0
        """Connections opened so far (tests read it to see reuse)."""

    async def handle_async_request(self, request: httpx.Request) -> httpx.Response:
        """Send one request and read its whole answer."""
        if self._closed:
            raise RuntimeError("the transport is closed")
        timeouts = request.extensions.get("timeout", {})
        try:
            async with asyncio.timeout(timeouts.get("pool")):
                await self._slots.acquire()
        except TimeoutError:
            raise httpx.PoolTimeout("no connection free in time", request=request) from None
        try:
            conn = self._idle_connection(_origin(request.url))
            if conn is None:
                conn = await self._connect(request, timeouts.get("connect"))
            try:
                response = await _exchange(conn, request, timeouts)
            except BaseException:
                conn.close()
                raise
            self._release(conn)
            return response
        finally:
            self._slots.release()

    async def aclose(self) -> None:
        """Close every idle connection (those in use close when their request ends)."""
        self._closed = True
        conns = [c for pool in self._idle.values() for c in pool]
        self._idle.clear()
        for conn in conns:
            conn.close()
        for conn in conns:
            with contextlib.suppress(OSError):
                await conn.writer.wait_closed()

    def _idle_connection(self, origin: Origin) -> _Connection | None:
        pool = self._idle.get(origin)
        now = time.monotonic()
        while pool:
            conn = pool.pop()
            if conn.reusable(now, self._expiry):
                return conn
            conn.close()
        return None

    async def _connect(self, request: httpx.Request, timeout: float | None) -> _Connection:
        scheme, host, port = origin = _origin(request.url)
        tls = self._ssl if scheme == "https" else None
        try:
            async with asyncio.timeout(timeout):
                reader, writer = await asyncio.open_connection(
                    host, port, ssl=tls, server_hostname=host if tls else None, limit=_READ_SIZE
                )
        except TimeoutError:
            message = f"connecting to {host}:{port} timed out"
            raise httpx.ConnectTimeout(message, request=request) from None
        except OSError as exc:  # ssl.SSLError included
            raise httpx.ConnectError(str(exc) or type(exc).__name__, request=request) from exc
        self.opened += 1
        return _Connection(origin, reader, writer)

    def _release(self, conn: _Connection) -> None:
        """Keep a cleanly finished connection for the next request, or close it."""
        state = conn.state
        if self._closed or state.our_state is not h11.DONE or state.their_state is not h11.DONE:
            conn.close()
            return
        pool = self._idle.setdefault(conn.origin, [])
        if len(pool) >= self._max_keepalive:
            conn.close()
            return
        state.start_next_cycle()
        conn.idle_since = time.monotonic()
        pool.append(conn)


async def _exchange(
    conn: _Connection, request: httpx.Request, timeouts: dict[str, float | None]
) -> httpx.Response:
    """Write the request, read the answer; httpx exceptions for every fault."""
    body = await request.aread()
    state = conn.state
    try:
        head = h11.Request(
            method=request.method, target=request.url.raw_path, headers=request.headers.raw
        )
        data = state.send(head) or b""
        if body:
            data += state.send(h11.Data(data=body)) or b""
        data += state.send(h11.EndOfMessage()) or b""
    except h11.LocalProtocolError as exc:
        raise httpx.LocalProtocolError(str(exc), request=request) from exc
    try:
        conn.writer.write(data)
        async with asyncio.timeout(timeouts.get("write")):
            await conn.writer.drain()
    except TimeoutError:
        raise httpx.WriteTimeout("writing the request timed out", request=request) from None
    except OSError as exc:
        raise httpx.WriteError(str(exc) or type(exc).__name__, request=request) from exc
    return await _read_response(conn, request, timeouts.get("read"))


async def _read_response(
    conn: _Connection, request: httpx.Request, timeout: float | None
) -> httpx.Response:
    state = conn.state
    head: h11.Response | None = None
    chunks: list[bytes] = []
    try:
        while True:
            event = state.next_event()
            if event is h11.NEED_DATA:
                async with asyncio.timeout(timeout):
                    data = await conn.reader.read(_READ_SIZE)
                state.receive_data(data)
            elif isinstance(event, h11.Response):
                head = event
            elif isinstance(event, h11.Data):
                chunks.append(bytes(event.data))
            elif isinstance(event, h11.EndOfMessage):
                break
            elif isinstance(event, h11.ConnectionClosed):
                raise httpx.RemoteProtocolError(
                    "the server closed the connection mid-answer", request=request
                )
            # InformationalResponse (1xx): read on.
    except TimeoutError:
        raise httpx.ReadTimeout("reading the answer timed out", request=request) from None
    except OSError as exc:
        raise httpx.ReadError(str(exc) or type(exc).__name__, request=request) from exc
    except h11.RemoteProtocolError as exc:
        raise httpx.RemoteProtocolError(str(exc), request=request) from exc
    assert head is not None  # h11 yields the Response before any Data or EndOfMessage
    return httpx.Response(
        head.status_code,
        headers=list(head.headers),
        content=b"".join(chunks),
        request=request,
        extensions={"http_version": b"HTTP/" + head.http_version, "reason_phrase": head.reason},
    )


def _origin(url: httpx.URL) -> Origin:
    scheme = url.scheme
    return scheme, url.host, url.port or (443 if scheme == "https" else 80)


def needs_default_transport(urls: Iterable[str]) -> bool:
    """Whether a proxy from the environment applies to any of these URLs.

    This transport goes straight to the server; httpx's own transport honours the
    ``*_PROXY`` variables, so it is used whenever one of them would route a request.
    """
    proxies = urllib.request.getproxies()
    for url in urls:
        parsed = httpx.URL(url)
        if (parsed.scheme in proxies or "all" in proxies) and not urllib.request.proxy_bypass(
            parsed.host
        ):
            return True
    return False
