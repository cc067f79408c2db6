"""A lean HTTP/1.1 keep-alive client over asyncio streams, for httpx and for the hot path.

An LLM sweep sends small JSON requests and reads small answers whole, thousands a minute
from one event loop. httpx's default transport (httpcore on anyio) costs about 1 ms of CPU
per request, and h11's state machine plus httpx's request and response models another
0.5 ms: with 64 episodes (128 calls) in flight that CPU, not the server, set the pace.
This module does the job for what an LLM sweep sends, in a tenth of that:

- :meth:`StreamTransport.post` is the hot path of :class:`~cpartnr.llm.client.LLMClient`:
  bytes in, an :class:`Answer` out, no httpx model built (about 60 us of CPU a request);
- :meth:`StreamTransport.handle_async_request` is the same exchange as an httpx transport,
  for everything else the client sends (token counts);
- one keep-alive pool: an idle connection to the request's origin is reused (unless its
  peer has closed it or it has been idle longer than ``keepalive_expiry``), else a new one
  is opened; at most ``max_connections`` requests are in flight, a request beyond that
  waits up to the pool timeout;
- answers are parsed by hand (RFC 9112): informational answers skipped, then the body by
  ``Transfer-Encoding: chunked``, ``Content-Length`` or the close of the connection; a
  connection whose exchange did not end cleanly, that was cancelled mid-way, or whose
  answer said ``Connection: close`` is closed, never reused;
- an answer's body may be bounded (``limit`` bytes, before and after decompression), checked
  while it is read: a ``Content-Length`` above it is refused before a byte of the body is
  read, a chunked or close-delimited body as soon as it passes it, and a gzip or deflate
  body is inflated at most to the limit (a small compressed bomb cannot fill the memory);
  over it, :class:`AnswerTooLarge` (a ``RemoteProtocolError``, retried like any fault);
- timeouts (``connect``, ``read``, ``write``, ``pool``) apply, and every fault is raised
  as the httpx exception httpx's own transport raises (``ConnectError``, ``ReadTimeout``,
  ``RemoteProtocolError``, ...), so retries see no difference.

It does not speak HTTP/2 or go through proxies; :func:`needs_default_transport` tells
when httpx's own transport must be used instead.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import ssl
import time
import urllib.request
import zlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import httpx

Origin = tuple[str, str, int]
"""Scheme, host, port."""
Headers = Sequence[tuple[bytes, bytes]]

HEAD_LIMIT = 65536
"""The longest answer head (status line and headers) read, in bytes."""
NO_BODY = frozenset({204, 304})
READ_SIZE = 65536
"""The largest piece of a close-delimited body read at once."""


class AnswerTooLarge(httpx.RemoteProtocolError):
    """An answer's body, as sent or once decompressed, is larger than the limit allowed."""

    def __init__(self, limit: int, what: str = "body") -> None:
        super().__init__(f"the answer's {what} is larger than {limit:,} bytes")
        self.limit = limit


@dataclass(frozen=True, slots=True)
class Timeouts:
    """Seconds for each phase (None: no limit), as httpx's ``Timeout``."""

    connect: float | None
    read: float | None
    write: float | None
    pool: float | None

    @classmethod
    def of(cls, seconds: float | None) -> Timeouts:
        """The same limit for every phase."""
        return cls(seconds, seconds, seconds, seconds)


@dataclass(frozen=True, slots=True)
class Answer:
    """One HTTP answer, its body read whole (and decoded, from :meth:`StreamTransport.post`)."""

    status_code: int
    reason: bytes
    headers: tuple[tuple[bytes, bytes], ...]
    content: bytes

    def header(self, name: str) -> str | None:
        """The last value of a header (case-insensitive), or None."""
        key = name.lower().encode()
        found = None
        for field_name, value in self.headers:
            if field_name.lower() == key:
                found = value
        return None if found is None else found.decode("latin-1")

    @property
    def text(self) -> str:
        """The body as UTF-8 text (undecodable bytes replaced)."""
        return self.content.decode("utf-8", errors="replace")


@dataclass(eq=False)
class _Connection:
    """One open connection."""

    origin: Origin
    reader: asyncio.StreamReader
    writer: asyncio.StreamWriter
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
    """HTTP/1.1 keep-alive connections over asyncio streams (also an httpx transport).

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

    async def post(
        self,
        url: str,
        body: bytes,
        headers: Headers,
        timeouts: Timeouts,
        limit: int | None = None,
    ) -> Answer:
        """POST ``body`` to ``url`` with ``headers`` (Host and Content-Length are added).

        The answer's body is decoded (gzip, deflate) when its ``Content-Encoding`` says so.

        Raises:
            AnswerTooLarge: the body is longer than ``limit`` bytes, as sent or decoded.
        """
        origin, target, host = _target(url)
        head = [(b"Host", host), *headers, (b"Content-Length", str(len(body)).encode())]
        answer = await self.exchange(origin, b"POST", target, head, body, timeouts, limit)
        return _decoded(answer, limit)

    async def handle_async_request(self, request: httpx.Request) -> httpx.Response:
        """Send one httpx request and read its whole answer (httpx decodes the body)."""
        body = await request.aread()
        ext = request.extensions.get("timeout", {})
        timeouts = Timeouts(ext.get("connect"), ext.get("read"), ext.get("write"), ext.get("pool"))
        method = request.method.encode()
        url = request.url
        try:
            answer = await self.exchange(
                _origin(url), method, url.raw_path, request.headers.raw, body, timeouts
            )
        except httpx.TransportError as exc:
            exc.request = request
            raise
        return httpx.Response(
            answer.status_code,
            headers=list(answer.headers),
            content=answer.content,
            request=request,
            extensions={"http_version": b"HTTP/1.1", "reason_phrase": answer.reason},
        )

    async def exchange(
        self,
        origin: Origin,
        method: bytes,
        target: bytes,
        headers: Headers,
        body: bytes,
        timeouts: Timeouts,
        limit: int | None = None,
    ) -> Answer:
        """One request on a pooled connection; httpx exceptions for every fault."""
        if self._closed:
            raise RuntimeError("the transport is closed")
        if self._slots.locked():
            try:
                async with asyncio.timeout(timeouts.pool):
                    await self._slots.acquire()
            except TimeoutError:
                raise httpx.PoolTimeout("no connection free in time") from None
        else:
            await self._slots.acquire()  # a free slot: no wait, so no timer
        try:
            conn = self._idle_connection(origin)
            if conn is None:
                conn = await self._connect(origin, timeouts.connect)
            try:
                await _write(conn, _request_head(method, target, headers) + body, timeouts.write)
                answer, keep = await _read_answer(conn.reader, method, timeouts.read, limit)
            except BaseException:
                conn.close()
                raise
            self._release(conn, keep)
            return answer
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

    async def _connect(self, origin: Origin, timeout: float | None) -> _Connection:
        scheme, host, port = origin
        tls = self._ssl if scheme == "https" else None
        try:
            async with asyncio.timeout(timeout):
                reader, writer = await asyncio.open_connection(
                    host, port, ssl=tls, server_hostname=host if tls else None, limit=HEAD_LIMIT
                )
        except TimeoutError:
            raise httpx.ConnectTimeout(f"connecting to {host}:{port} timed out") from None
        except OSError as exc:  # ssl.SSLError included
            raise httpx.ConnectError(str(exc) or type(exc).__name__) from exc
        self.opened += 1
        return _Connection(origin, reader, writer)

    def _release(self, conn: _Connection, keep: bool) -> None:
        """Keep a cleanly finished connection for the next request, or close it."""
        pool = self._idle.setdefault(conn.origin, [])
        if self._closed or not keep or len(pool) >= self._max_keepalive:
            conn.close()
            return
        conn.idle_since = time.monotonic()
        pool.append(conn)


def _request_head(method: bytes, target: bytes, headers: Headers) -> bytes:
    lines = [method + b" " + target + b" HTTP/1.1"]
    for name, value in headers:
        if b"\r" in value or b"\n" in value or b":" in name or not name:
            raise httpx.LocalProtocolError(f"illegal header {name!r}")
        lines.append(name + b": " + value)
    lines.append(b"\r\n")
    return b"\r\n".join(lines)


async def _write(conn: _Connection, data: bytes, timeout: float | None) -> None:
    try:
        conn.writer.write(data)
        if not conn.writer.transport.get_write_buffer_size():
            await conn.writer.drain()  # all sent at once (the usual case): no timer
            return
        async with asyncio.timeout(timeout):
            await conn.writer.drain()
    except TimeoutError:
        raise httpx.WriteTimeout("writing the request timed out") from None
    except OSError as exc:
        raise httpx.WriteError(str(exc) or type(exc).__name__) from exc


async def _read_answer(
    reader: asyncio.StreamReader, method: bytes, timeout: float | None, limit: int | None = None
) -> tuple[Answer, bool]:
    """The answer and whether its connection may carry another request."""
    try:
        async with asyncio.timeout(timeout):
            return await _read_parts(reader, method, limit)
    except TimeoutError:
        raise httpx.ReadTimeout("reading the answer timed out") from None
    except asyncio.IncompleteReadError:
        raise httpx.RemoteProtocolError("the server closed the connection mid-answer") from None
    except asyncio.LimitOverrunError:
        raise httpx.RemoteProtocolError("the answer's head or a chunk line is too long") from None
    except (ValueError, IndexError) as exc:
        raise httpx.RemoteProtocolError(f"malformed answer: {exc}") from None
    except OSError as exc:
        raise httpx.ReadError(str(exc) or type(exc).__name__) from exc


async def _read_parts(
    reader: asyncio.StreamReader, method: bytes, limit: int | None = None
) -> tuple[Answer, bool]:
    while True:
        version, status, reason, headers = _parse_head(await reader.readuntil(b"\r\n\r\n"))
        if not 100 <= status < 200 or status == 101:
            break  # 1xx answers come before the real one
    tokens = _connection_tokens(headers)
    keep = version == b"HTTP/1.1" and b"close" not in tokens
    if method == b"HEAD" or status in NO_BODY or 100 <= status < 200:
        return Answer(status, reason, headers, b""), keep
    codings = [v for n, v in headers if n.lower() == b"transfer-encoding"]
    lengths = {v.strip() for n, v in headers if n.lower() == b"content-length"}
    if codings:
        if codings[-1].split(b",")[-1].strip().lower() != b"chunked":
            return Answer(status, reason, headers, await _read_to_end(reader, limit)), False
        return Answer(status, reason, headers, await _read_chunked(reader, limit)), keep
    if lengths:
        if len(lengths) > 1:
            raise ValueError("conflicting Content-Length headers")
        length = int(lengths.pop())
        if length < 0:
            raise ValueError("negative Content-Length")
        if limit is not None and length > limit:
            raise AnswerTooLarge(limit)  # refused before a byte of it is read
        return Answer(status, reason, headers, await reader.readexactly(length)), keep
    return Answer(status, reason, headers, await _read_to_end(reader, limit)), False


async def _read_to_end(reader: asyncio.StreamReader, limit: int | None) -> bytes:
    """A close-delimited body, refused as soon as it passes ``limit``."""
    if limit is None:
        return await reader.read()
    parts: list[bytes] = []
    total = 0
    while piece := await reader.read(READ_SIZE):
        total += len(piece)
        if total > limit:
            raise AnswerTooLarge(limit)
        parts.append(piece)
    return b"".join(parts)


async def read_bounded(reply: httpx.Response, limit: int) -> bytes:
    """An httpx streamed answer's (decoded) body, refused as soon as it passes ``limit``."""
    parts: list[bytes] = []
    total = 0
    async for piece in reply.aiter_bytes():
        total += len(piece)
        if total > limit:
            raise AnswerTooLarge(limit)
        parts.append(piece)
    return b"".join(parts)


def _parse_head(head: bytes) -> tuple[bytes, int, bytes, tuple[tuple[bytes, bytes], ...]]:
    status_line, *lines = head[:-4].split(b"\r\n")
    version, status, *rest = status_line.split(b" ", 2)
    if not version.startswith(b"HTTP/1.") or len(status) != 3 or not status.isdigit():
        raise ValueError(f"not an HTTP/1 status line: {status_line[:60]!r}")
    headers = []
    for line in lines:
        name, sep, value = line.partition(b":")
        if not sep or not name or name != name.strip():
            raise ValueError(f"malformed header line {line[:60]!r}")
        headers.append((name, value.strip()))
    return version, int(status), rest[0] if rest else b"", tuple(headers)


def _connection_tokens(headers: Iterable[tuple[bytes, bytes]]) -> set[bytes]:
    return {
        token.strip().lower()
        for name, value in headers
        if name.lower() == b"connection"
        for token in value.split(b",")
    }


async def _read_chunked(reader: asyncio.StreamReader, limit: int | None = None) -> bytes:
    chunks: list[bytes] = []
    total = 0
    while True:
        size = int((await reader.readuntil(b"\r\n")).split(b";", 1)[0].strip(), 16)
        total += size
        if limit is not None and total > limit:
            raise AnswerTooLarge(limit)  # refused before the chunk is read
        if size == 0:
            while await reader.readuntil(b"\r\n") != b"\r\n":
                pass  # trailer fields
            return b"".join(chunks)
        chunks.append(await reader.readexactly(size))
        if await reader.readexactly(2) != b"\r\n":
            raise ValueError("a chunk does not end with CRLF")


def _decoded(answer: Answer, limit: int | None = None) -> Answer:
    coding = (answer.header("content-encoding") or "identity").strip().lower()
    if coding == "identity" or not answer.content:
        return answer
    try:
        if coding in ("gzip", "x-gzip"):
            content = _inflate(answer.content, 16 + zlib.MAX_WBITS, limit)
        elif coding == "deflate":
            try:
                content = _inflate(answer.content, zlib.MAX_WBITS, limit)
            except zlib.error:
                content = _inflate(answer.content, -zlib.MAX_WBITS, limit)
        else:
            raise httpx.DecodingError(f"the answer's Content-Encoding {coding!r} is not known")
    except zlib.error as exc:
        raise httpx.DecodingError(f"the answer's {coding} body is corrupt: {exc}") from None
    return Answer(answer.status_code, answer.reason, answer.headers, content)


def _inflate(data: bytes, wbits: int, limit: int | None) -> bytes:
    """Decompress, producing at most ``limit`` bytes (more: :class:`AnswerTooLarge`)."""
    if limit is None:
        return zlib.decompress(data, wbits)
    inflater = zlib.decompressobj(wbits)
    out = inflater.decompress(data, limit + 1)
    if len(out) > limit or inflater.unconsumed_tail:
        raise AnswerTooLarge(limit, "decompressed body")
    out += inflater.flush()
    if len(out) > limit:
        raise AnswerTooLarge(limit, "decompressed body")
    if not inflater.eof:
        raise zlib.error("incomplete or truncated stream")
    return out


@functools.lru_cache(maxsize=256)
def _target(url: str) -> tuple[Origin, bytes, bytes]:
    """Origin, request target and Host header of a URL (parsed once per URL)."""
    parsed = httpx.URL(url)
    return _origin(parsed), parsed.raw_path, parsed.netloc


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
