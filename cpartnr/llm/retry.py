"""When to retry an LLM request, and how long to wait first.

A call is retried on faults of the machinery: a connection that fails, hangs past the
timeout or drops; a 5xx; a 429 or 408; a body that is not the JSON of a completion.
Any other 4xx is the request's own fault and fails at once. Waits grow exponentially with
full jitter (AWS's "exponential backoff and jitter"), from a seeded generator, and never
undercut a server's ``Retry-After``.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field
from datetime import UTC, datetime
from email.utils import parsedate_to_datetime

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
