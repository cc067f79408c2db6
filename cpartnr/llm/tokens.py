"""Token counts as the server counts them, for an exact context budget.

A prompt budget in characters does not match the server's count (a run hit "maximum
context length is 4096 tokens" with a budget that looked safe), so the agent counts the
tokens of each piece of its prompt with the server's own tokenizer:

- llama-cpp-python: ``POST /extras/tokenize/count`` ``{"input": text}`` -> ``{"count"}``;
- vLLM: ``POST /tokenize`` ``{"model", "prompt"}`` -> ``{"count", ...}``;
- any other server: a conservative estimate of :data:`CHARS_PER_TOKEN` characters per
  token (fewer than English text has, so the estimate errs on the long side), recorded
  in :attr:`TokenCounter.method`.

The routes are tried once, in that order, on the first count; the one that answers is
kept. Counts are not cached here: the agent keeps the count of each text it sent.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable, Sequence

import httpx

CHARS_PER_TOKEN = 2.5
"""The fallback estimate: SmolLM2's and Llama's tokenizers give 3 to 4 characters per
token on the prompts here (names with underscores and digits split finely)."""
ROUTES = ("/extras/tokenize/count", "/tokenize")
ESTIMATE = f"estimate ({CHARS_PER_TOKEN} characters per token)"


def estimate(text: str) -> int:
    """The fallback count of ``text``: its length over :data:`CHARS_PER_TOKEN`, rounded up."""
    return math.ceil(len(text) / CHARS_PER_TOKEN)


class TokenCounter:
    """Counts tokens with a server's tokenizer route, or estimates them.

    Args:
        base_url: the server's base URL (``http://host:port/v1``; the routes live at its
            root).
        model: the model name sent with each count.
        http: the client to send with (the caller closes it).
        health: called before each request (raises when the server is known to be gone).
    """

    def __init__(
        self,
        base_url: str,
        model: str,
        http: httpx.AsyncClient,
        health: Callable[[], None] | None = None,
    ) -> None:
        self.root = base_url.rstrip("/").removesuffix("/v1")
        self.model = model
        self.method = ""
        """How counts are made: a route (``/extras/tokenize/count``) or :data:`ESTIMATE`."""
        self.requests = 0
        self._http = http
        self._health = health
        self._probe = asyncio.Lock()

    async def count(self, text: str) -> int:
        """The tokens of ``text`` (the server's count, or the estimate)."""
        if not self.method:
            async with self._probe:
                if not self.method:
                    return await self._first(text)
        if self.method == ESTIMATE:
            return estimate(text)
        count = await self._ask(self.method, text)
        return estimate(text) if count is None else count

    async def count_all(self, texts: Sequence[str]) -> list[int]:
        """The counts of several texts, one after the other."""
        return [await self.count(text) for text in texts]

    async def _first(self, text: str) -> int:
        for route in ROUTES:
            count = await self._ask(route, text)
            if count is not None:
                self.method = route
                return count
        self.method = ESTIMATE
        return estimate(text)

    async def _ask(self, route: str, text: str) -> int | None:
        body: dict[str, object] = {"model": self.model}
        if route == "/tokenize":
            body.update(prompt=text, add_special_tokens=False)
        else:
            body["input"] = text
        if self._health is not None:
            self._health()
        self.requests += 1
        try:
            reply = await self._http.post(self.root + route, json=body)
            data = reply.json() if reply.status_code == 200 else None
        except (httpx.RequestError, ValueError):
            return None
        if not isinstance(data, dict) or not isinstance(data.get("count"), int):
            return None
        return int(data["count"])
