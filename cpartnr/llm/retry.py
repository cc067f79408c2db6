"""When to retry an LLM request, and how long to wait first.

A call is retried on faults of the machinery: a connection that fails, hangs past the
timeout or drops; a 5xx; a 429 or 408; a body that is not the JSON of a completion.
Any other 4xx is the request's own fault and fails at once. Waits grow exponentially with
full jitter (AWS's "exponential backoff and jitter"), from a seeded generator, and never
undercut a server's ``Retry-After``.

A server that refuses connections is down, not faulty: :class:`ServerWait` pauses every
request to it (one probe, the others wait on it, a progress line says so) until it
accepts connections again or ``--server-wait`` seconds have passed; only then do the
requests go on failing their retries.
"""

from __future__ import annotations

import asyncio
import random
import sys
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from email.utils import parsedate_to_datetime
from urllib.parse import urlsplit

RETRYABLE_STATUS = frozenset({408, 429})
MAX_RETRY_AFTER_S = 300.0
"""A longer Retry-After is taken as this: a run should not sleep for hours on one header."""


def is_retryable_status(status: int) -> bool:
    """Whether an HTTP status is a transient fault worth another attempt."""
    return status >= 500 or status in RETRYABLE_STATUS


def parse_retry_after(value: str | None, now: datetime | None = None) -> float | None:
    """Seconds to wait from a ``Retry-After`` header (delta-seconds or an HTTP date).

    Returns None for a missing or unreadable header; never a negative number.
    """
    if value is None or not value.strip():
        return None
    text = value.strip()
    try:
        seconds = float(text)
    except ValueError:
        try:
            when = parsedate_to_datetime(text)
        except (TypeError, ValueError):
            return None
        if when.tzinfo is None:
            when = when.replace(tzinfo=UTC)
        seconds = (when - (now or datetime.now(UTC))).total_seconds()
    if seconds != seconds:  # NaN
        return None
    return min(max(seconds, 0.0), MAX_RETRY_AFTER_S)


@dataclass
class Backoff:
    """Waits between attempts: ``uniform(0, min(cap, base * 2**retry))``, at least Retry-After.

    Attributes:
        base_s: the mean scale of the first wait.
        cap_s: the largest jittered wait.
        seed: seeds the jitter, so a run's waits are reproducible.
    """

    base_s: float = 0.5
    cap_s: float = 30.0
    seed: int = 0
    _rng: random.Random = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self._rng = random.Random(self.seed)

    def delay(self, retry: int, retry_after: float | None = None) -> float:
        """The wait before retry number ``retry`` (0 for the first retry)."""
        ceiling = min(self.cap_s, self.base_s * (2.0 ** min(retry, 30)))
        wait = self._rng.uniform(0.0, ceiling) if ceiling > 0 else 0.0
        if retry_after is not None:
            wait = max(wait, retry_after)
        return wait


SERVER_WAIT_S = 300.0
"""How long a sweep waits by default for a server that stopped accepting connections."""


async def can_connect(url: str, timeout: float = 2.0) -> bool:
    """Whether the host and port of ``url`` accept a TCP connection now."""
    parts = urlsplit(url)
    port = parts.port or (443 if parts.scheme == "https" else 80)
    try:
        _, writer = await asyncio.wait_for(
            asyncio.open_connection(parts.hostname or "127.0.0.1", port), timeout
        )
    except (OSError, TimeoutError):
        return False
    writer.close()
    return True


class ServerWait:
    """Waits out a server that stopped accepting connections (shared by a client's requests).

    :meth:`until_back` returns True once the server accepts connections again (the
    request then tries again, the fault not counted), False when the wait is off or was
    already spent once (the request then fails its retries as before). The first request
    to find the server down probes it, with waits doubling from one second up to 30; the
    others wait for that probe. A line on stderr says when the pause starts and ends.

    Args:
        limit_s: the longest pause (0: no pause).
        sleep: how to wait between probes.
        probe: whether the server accepts connections (:func:`can_connect`).
        say: where the pause's lines go (stderr).
    """

    def __init__(
        self,
        limit_s: float = SERVER_WAIT_S,
        sleep: Callable[[float], Awaitable[None]] | None = None,
        probe: Callable[[str], Awaitable[bool]] | None = None,
        say: Callable[[str], None] | None = None,
    ) -> None:
        self.limit_s = limit_s
        self._sleep = sleep or asyncio.sleep
        self._probe = probe or can_connect
        self._say = say or (lambda line: print(line, file=sys.stderr, flush=True))
        self._waiting: asyncio.Future[bool] | None = None
        self.spent = False
        self.pauses = 0

    async def until_back(self, url: str) -> bool:
        """Wait until the server of ``url`` accepts connections; False if it did not in time."""
        if self.limit_s <= 0 or self.spent:
            return False
        if self._waiting is None or self._waiting.done():
            self._waiting = asyncio.ensure_future(self._wait(url))
        return await asyncio.shield(self._waiting)

    async def _wait(self, url: str) -> bool:
        host = urlsplit(url)._replace(path="", query="", fragment="").geturl()
        started = time.monotonic()
        self.pauses += 1
        self._say(
            f"progress: paused: the LLM server {host} does not accept connections; "
            f"waiting up to {self.limit_s:g} s for it (--server-wait)"
        )
        delay, waited = 1.0, 0.0
        while True:
            if await self._probe(url):
                took = time.monotonic() - started
                self._say(f"progress: the LLM server {host} is back after {took:.0f} s; going on")
                return True
            left = self.limit_s - waited  # the waits' sum: probes themselves take little
            if left <= 0:
                self.spent = True
                self._say(
                    f"progress: the LLM server {host} did not come back in {self.limit_s:g} s "
                    "(--server-wait); its requests now fail"
                )
                return False
            await self._sleep(min(delay, left))
            waited += min(delay, left)
            delay = min(delay * 2, 30.0)
