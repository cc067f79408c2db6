"""An async client for any OpenAI-compatible server (vLLM, llama.cpp, Ollama, OpenAI).

One :class:`LLMClient` serves every LLM agent of a run: it bounds the requests in
flight, shares them round-robin over the base URLs, retries transient faults with
exponential backoff and jitter (:mod:`cpartnr.llm.retry`), answers from the response
cache when it can (:mod:`cpartnr.llm.cache`), and raises
:class:`~cpartnr.errors.LLMError` when the retry limit is spent. The API key is read
from the environment into a request header and goes nowhere else. Requests go through
the lean keep-alive transport of :mod:`cpartnr.llm.transport`, completions by its bytes-in,
answer-out :meth:`~cpartnr.llm.transport.StreamTransport.post` (httpx's own transport when
a proxy from the environment applies, or a test hands one in).
"""

from __future__ import annotations

import asyncio
import copy
import os
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from contextlib import asynccontextmanager
from dataclasses import dataclass, field
from types import TracebackType

import httpx

from cpartnr.errors import LLMError, scrub
from cpartnr.llm.answers import BadBody, answer_limit, complete_answer, parse_completion, snippet
from cpartnr.llm.cache import CachedResponse, ResponseCache, cache_key
from cpartnr.llm.encode import Encoded, encode_body, encode_json
from cpartnr.llm.headers import USER_AGENT as USER_AGENT
from cpartnr.llm.headers import headers as _headers
from cpartnr.llm.headers import post_headers as _post_headers
from cpartnr.llm.headers import tls_context as _tls_context
from cpartnr.llm.options import LLMOptions
from cpartnr.llm.retry import Backoff, ServerWait, is_retryable_status, parse_retry_after
from cpartnr.llm.tokens import TokenCounter
from cpartnr.llm.transport import (
    Answer,
    StreamTransport,
    Timeouts,
    needs_default_transport,
    read_bounded,
)

ChatMessage = dict[str, str]
POOL_SIZE = 16
"""Connections of one pool; the client opens enough pools for max_in_flight requests."""


@dataclass(frozen=True)
class LLMRequest:
    """One completion to ask for: chat ``messages`` or a raw ``prompt``.

    Attributes:
        messages: the chat, ``{"role": ..., "content": ...}`` each (chat endpoint).
        prompt: the raw prompt (completions endpoint).
        response_format: sent as is (constrained decoding), or None.
        stop: stop strings (the ReAct agent sends its ``Assigned!``; none by default).
        sample_index: which sample of this prompt (part of the cache key and the seed).
        encoded: the JSON text of ``messages`` (chat) or ``prompt`` (completions) when the
            caller keeps it (an agent's append-only transcript); it must be what
            :func:`~cpartnr.llm.encode.encode_json` gives for that value.
    """

    messages: tuple[ChatMessage, ...] = ()
    prompt: str | None = None
    response_format: dict[str, object] | None = None
    stop: tuple[str, ...] = ()
    sample_index: int = 0
    encoded: Encoded | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class LLMResponse:
    """One answer.

    Attributes:
        text: the completion text.
        prompt_tokens: as the server counted them.
        completion_tokens: as the server counted them.
        latency_s: the generation's wall time (on a cache hit: the stored one, so a
            replay logs what the live run logged).
        wall_s: this call's own wall time (near 0 on a hit).
        cached: whether the cache answered.
        attempts: HTTP attempts made (0 on a hit).
        finish_reason: ``stop``, ``length``, ...
    """

    text: str
    prompt_tokens: int
    completion_tokens: int
    latency_s: float
    wall_s: float
    cached: bool
    attempts: int
    finish_reason: str = ""


@dataclass
class ClientTotals:
    """What a client did over its life."""

    requests: int = 0
    attempts: int = 0
    cache_hits: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    faults: dict[str, int] = field(default_factory=dict)


class LLMClient:
    """The shared, concurrency-bounded, retrying, caching client of a run.

    Args:
        options: the run's LLM options.
        transport: an httpx transport (tests pass ``httpx.MockTransport``).
        cache: a response cache; by default one at ``options.cache_path`` if it is set
            and ``options.no_cache`` is not.
        sleep: how to wait between attempts (tests pass a recorder).
        health: called before every attempt and after a connection fault; it raises when
            the server is known to be gone (the embedded server's
            :meth:`~cpartnr.llm.server.LocalServer.check`), so no request waits for the
            retries of a dead server.

    Only complete answers are cached (:func:`complete_answer`; cut ones too with
    ``options.keep_cut_answers``), and a stored answer that is not is not replayed.
    """

    def __init__(
        self,
        options: LLMOptions,
        *,
        transport: httpx.AsyncBaseTransport | None = None,
        cache: ResponseCache | None = None,
        sleep: Callable[[float], Awaitable[None]] | None = None,
        health: Callable[[], None] | None = None,
    ) -> None:
        self.options = options
        self._health = health
        if cache is None and options.cache_path is not None and not options.no_cache:
            cache = ResponseCache(options.cache_path)
        self.cache = cache
        self.totals = ClientTotals()
        transports: list[httpx.AsyncBaseTransport | None]
        self._lean: StreamTransport | None = None
        if transport is None and not needs_default_transport(options.urls):
            # One lean pool for every request in flight (cpartnr.llm.transport).
            self._lean = StreamTransport(
                ssl_context=_tls_context(), max_connections=options.max_in_flight
            )
            transports = [self._lean]
        else:
            # httpx's own transport, in small pools each used by at most POOL_SIZE requests
            # at once: one big httpcore pool costs O(connections x queued requests) per
            # request, and by default keeps only 20 connections alive.
            transports = [transport] * max(1, -(-options.max_in_flight // POOL_SIZE))
        self._pools = [
            httpx.AsyncClient(
                transport=pool_transport,
                timeout=httpx.Timeout(options.timeout_s),
                headers={**_headers(options), "User-Agent": USER_AGENT},
                verify=_tls_context(),
                limits=httpx.Limits(max_connections=POOL_SIZE, max_keepalive_connections=POOL_SIZE),
            )
            for pool_transport in transports
        ]
        self._busy = [0] * len(self._pools)
        self._post_headers = _post_headers(options)
        self._timeouts = Timeouts.of(options.timeout_s)
        self._limit = asyncio.Semaphore(options.max_in_flight)
        self._backoff = Backoff(options.backoff_s, options.max_backoff_s, options.seed)
        self._sleep = sleep or asyncio.sleep
        # Only over the network: the embedded server's health check says when it is gone,
        # and a test's transport fails on purpose.
        wait = options.server_wait_s if health is None and transport is None else 0.0
        self._outage = ServerWait(wait, self._sleep)
        self._turn = 0
        self._ends: dict[tuple[tuple[str, ...], int], tuple[str, str]] = {}
        """A body's JSON text before and after its messages or prompt, by stop and sample
        (one client's model and sampling options are fixed; a view starts its own)."""
        self._inflight: dict[str, asyncio.Future[CachedResponse]] = {}
        self.tokens = TokenCounter(options.urls[0], options.model, self._pools[0], health)
        """The server's token counts (the agents' context budget)."""

    async def __aenter__(self) -> LLMClient:
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        await self.aclose()

    async def aclose(self) -> None:
        """Close the connections and the cache file."""
        for pool in self._pools:
            await pool.aclose()
        if self.cache is not None:
            self.cache.close()

    def body(self, request: LLMRequest) -> dict[str, object]:
        """The JSON body of a request (what is sent, less the API key header)."""
        opts = self.options
        body: dict[str, object] = {"model": opts.model}
        if opts.endpoint == "chat":
            body["messages"] = [dict(m) for m in request.messages]
        else:
            body["prompt"] = request.prompt or ""
        body.update(self.sampling(request))
        return body

    def encode(self, request: LLMRequest) -> str:
        """:meth:`body` as the compact JSON text sent (``json.dumps``'s, exactly).

        A request that carries its messages' or prompt's JSON text (``encoded``) is not
        encoded again: the call's work does not grow with the history.
        """
        known = request.encoded
        big = "messages" if self.options.endpoint == "chat" else "prompt"
        if known is None or known.key != big:
            return encode_body(self.body(request))
        memo = request.response_format is None
        ends = self._ends.get((request.stop, request.sample_index)) if memo else None
        if ends is None:
            sampling = self.sampling(request)
            if "model" in sampling or big in sampling:  # an extra field replaces one
                return encode_body(self.body(request))
            head = f'{{"model":{encode_json(self.options.model)},"{big}":'
            ends = head, "," + encode_body(sampling)[1:] if sampling else "}"
            if memo:
                self._ends[(request.stop, request.sample_index)] = ends
        return "".join((ends[0], *known.parts, ends[1]))

    def sampling(self, request: LLMRequest) -> dict[str, object]:
        """The sampling parameters of a request (part of its cache key)."""
        params: dict[str, object] = {
            "temperature": self.options.temperature,
            "max_tokens": self.options.max_tokens,
            "seed": self.options.seed + request.sample_index,
        }
        if request.stop:
            params["stop"] = list(request.stop)
        if request.response_format is not None:
            params["response_format"] = request.response_format
        params.update(self.options.extra_fields)
        return params

    def view(self, **changes: object) -> LLMClient:
        """This client with other options (one agent's model, servers, temperature).

        The view shares the connections, the bound on requests in flight, the cache and
        the totals: both agents of a run stay one client. Closing the view closes nothing.
        """
        if not changes:
            return self
        view = copy.copy(self)
        view.options = self.options.model_copy(update=changes)
        view._ends = {}
        view.aclose = _nothing  # type: ignore[method-assign]
        if {"urls", "model"} & set(changes):
            opts = view.options
            view.tokens = TokenCounter(opts.urls[0], opts.model, self._pools[0], self._health)
        return view

    def key(self, request: LLMRequest) -> str:
        """The cache key: model, messages or prompt, sampling parameters, sample index.

        A client that keeps cut answers keys them apart (``policy`` in the key), so a run
        that keeps them never hands them to one that does not.
        """
        chat = self.options.endpoint == "chat"
        return cache_key(
            self.options.model,
            messages=[dict(m) for m in request.messages] if chat else None,
            prompt=None if chat else (request.prompt or ""),
            sampling=self.sampling(request),
            sample_index=request.sample_index,
            policy="keep-cut-answers" if self.options.keep_cut_answers else None,
        )

    async def complete(self, request: LLMRequest) -> LLMResponse:
        """Answer one request, from the cache or the servers.

        With a cache, a request identical to one in flight waits for that one's answer
        instead of asking again (episodes of several conditions often send the same
        prompt at the same time); it counts as a cache hit.

        Raises:
            LLMError: the retry limit was spent, or a server refused the request (4xx).
        """
        started = time.perf_counter()
        self.totals.requests += 1
        if self.cache is None:
            answer, attempts = await self._generate(request)
            return _response(answer, time.perf_counter() - started, cached=False, attempts=attempts)
        key = self.key(request)
        hit = await self._stored(self.cache, key)
        if hit is not None:
            self.totals.cache_hits += 1
            return _response(hit, time.perf_counter() - started, cached=True, attempts=0)
        future: asyncio.Future[CachedResponse] = asyncio.get_running_loop().create_future()
        self._inflight[key] = future
        try:
            answer, attempts = await self._generate(request)
            if complete_answer(answer, self.options.keep_cut_answers):
                answer = self.cache.put(key, self.options.model, answer)
        except asyncio.CancelledError:
            future.cancel()
            raise
        except BaseException as exc:
            future.set_exception(exc)
            future.exception()  # marked as retrieved: only the waiters re-raise it
            raise
        finally:
            del self._inflight[key]
        future.set_result(answer)
        return _response(answer, time.perf_counter() - started, cached=False, attempts=attempts)

    async def _stored(self, cache: ResponseCache, key: str) -> CachedResponse | None:
        """The cached answer, waiting for an identical request in flight if there is one."""
        while True:
            hit = cache.get(key)
            if hit is not None and not complete_answer(hit, self.options.keep_cut_answers):
                cache.discard(key)  # stored by an older version: asked again, replaced
                hit = None
            pending = self._inflight.get(key)
            if hit is not None or pending is None:
                return hit
            try:
                return await asyncio.shield(pending)
            except asyncio.CancelledError:
                if not pending.cancelled():
                    raise
                # The request's owner was cancelled, not this caller: ask again.

    async def _generate(self, request: LLMRequest) -> tuple[CachedResponse, int]:
        payload = self.encode(request).encode() if self._lean is not None else self.body(request)
        answer, attempts = await self._post(payload)
        self.totals.prompt_tokens += answer.prompt_tokens
        self.totals.completion_tokens += answer.completion_tokens
        return answer, attempts

    async def _send(self, url: str, body: bytes | dict[str, object]) -> Answer:
        """POST the body: its JSON text by the lean transport, else by the least busy pool."""
        limit = answer_limit(self.options.max_tokens)
        if isinstance(body, bytes) and self._lean is not None:
            return await self._lean.post(url, body, self._post_headers, self._timeouts, limit)
        shard = min(range(len(self._pools)), key=self._busy.__getitem__)
        self._busy[shard] += 1
        try:
            async with self._pools[shard].stream("POST", url, json=body) as reply:
                content = await read_bounded(reply, limit)
        finally:
            self._busy[shard] -= 1
        reason = reply.reason_phrase.encode()
        return Answer(reply.status_code, reason, tuple(reply.headers.raw), content)

    async def _post(self, body: bytes | dict[str, object]) -> tuple[CachedResponse, int]:
        fault = ""
        tries = self.options.max_retries + 1
        attempt = -1
        while attempt + 1 < tries:
            attempt += 1
            url = self._next_url()
            retry_after: float | None = None
            if self._health is not None:
                self._health()
            self.totals.attempts += 1
            try:
                async with self._limit:
                    t0 = time.perf_counter()
                    reply = await self._send(url, body)
                    latency = time.perf_counter() - t0
            except httpx.RequestError as exc:
                if self._health is not None:
                    await asyncio.sleep(0.05)  # the child's exit status arrives just after
                    self._health()
                fault = f"{type(exc).__name__} from {url}: {exc}".rstrip(": ")
                down = isinstance(exc, httpx.ConnectError | httpx.ConnectTimeout)
                if down and await self._outage.until_back(url):
                    attempt -= 1  # the server was down and is back: try again
                    continue
            else:
                if reply.status_code == 200:
                    try:
                        return parse_completion(reply, self.options.endpoint, latency), attempt + 1
                    except BadBody as exc:
                        fault = f"unreadable answer from {url}: {exc}"
                elif is_retryable_status(reply.status_code):
                    fault = f"HTTP {reply.status_code} from {url}"
                    retry_after = parse_retry_after(reply.header("retry-after"))
                else:
                    text = f"HTTP {reply.status_code} from {url}: {snippet(reply.text)}"
                    raise LLMError(self._scrub(text))
            kind = fault.split(" ", 1)[0]
            self.totals.faults[kind] = self.totals.faults.get(kind, 0) + 1
            if attempt + 1 < tries:
                await self._sleep(self._backoff.delay(attempt, retry_after))
        raise LLMError(self._scrub(f"no answer after {tries} attempts; last: {fault}"))

    def _scrub(self, text: str) -> str:
        """A server's words without the API key or any credential (before they are kept)."""
        key = os.environ.get(self.options.api_key_env, "")
        return scrub(text, [key] if key else [])

    def _next_url(self) -> str:
        urls = self.options.urls
        base = urls[self._turn % len(urls)].rstrip("/")
        self._turn += 1
        if not base.endswith("/v1"):
            base += "/v1"
        path = "/chat/completions" if self.options.endpoint == "chat" else "/completions"
        return base + path


def _response(answer: CachedResponse, wall: float, *, cached: bool, attempts: int) -> LLMResponse:
    return LLMResponse(
        text=answer.text,
        prompt_tokens=answer.prompt_tokens,
        completion_tokens=answer.completion_tokens,
        latency_s=answer.latency_s,
        wall_s=wall,
        cached=cached,
        attempts=attempts,
        finish_reason=answer.finish_reason,
    )


async def _nothing() -> None:
    """A view's close: the client it views owns the connections."""


@asynccontextmanager
async def open_llm(
    options: LLMOptions, *, command: Callable[[int], list[str]] | None = None
) -> AsyncIterator[LLMClient]:
    """The shared client of a run, as an async context manager.

    With ``options.local`` it starts the embedded server first, waits until it answers,
    and stops it on exit. If the server dies meanwhile, the task that opened the client
    (the sweep) is cancelled and this raises the one
    :class:`~cpartnr.llm.server.ServerCrashed` sentence in its place: the sweep stops,
    instead of every later episode failing on a connection error. Use as
    ``async with open_llm(options) as client: ...``; ``command`` gives the embedded
    server's command line for a port instead of the real one (tests).
    """
    if not options.local:
        async with LLMClient(options) as client:
            yield client
        return
    from cpartnr.llm.server import LocalServer, free_port

    owner = asyncio.current_task()

    def stop_owner(_crash: Exception) -> None:
        if owner is not None:
            owner.cancel()

    port = free_port()
    server = LocalServer(
        port=port,
        model_alias=options.model,
        seed=options.seed,
        command=command(port) if command is not None else None,
        on_crash=stop_owner,
    )
    async with server:
        # The server answers one request at a time: the others wait here, where no HTTP
        # timeout runs, rather than in its queue.
        local = options.model_copy(update={"urls": [server.url], "max_in_flight": 1})
        try:
            async with LLMClient(local, health=server.check) as client:
                yield client
        except asyncio.CancelledError:
            if server.failure is None:
                raise
            if owner is not None:
                owner.uncancel()
            raise server.failure from None
