"""Reading an LLM server's answer: how large it may be, how it is parsed, what is complete.

The client (:mod:`cpartnr.llm.client`) bounds every completion's body by
:func:`answer_limit`, parses it with :func:`parse_completion`, and caches it only when
:func:`complete_answer` says so.
"""

from __future__ import annotations

import json

from cpartnr.llm.cache import CachedResponse
from cpartnr.llm.transport import Answer

ANSWER_BASE_BYTES = 65536
ANSWER_BYTES_PER_TOKEN = 128
"""An answer's body may hold ANSWER_BASE_BYTES plus this much per ``max_tokens`` (a
token is at most a few bytes, JSON escaping can make it six times that; the rest is the
envelope), before and after decompression; a larger one is a fault, retried."""


def answer_limit(max_tokens: int) -> int:
    """The largest answer body a completion of ``max_tokens`` may have, in bytes."""
    return ANSWER_BASE_BYTES + ANSWER_BYTES_PER_TOKEN * max_tokens


def complete_answer(answer: CachedResponse, keep_cut: bool = False) -> bool:
    """Whether the cache may keep an answer: well formed and complete.

    Not when its text is empty (null content, a tool call without text), nor when it was
    cut by ``max_tokens`` (``finish_reason: length``) unless ``keep_cut``
    (``--llm-keep-cut-answers``).
    """
    return bool(answer.text.strip()) and (keep_cut or answer.finish_reason != "length")


class BadBody(Exception):
    """A 200 whose body is not a completion (not JSON, or no choices)."""


def parse_completion(reply: Answer, endpoint: str, latency: float) -> CachedResponse:
    """The completion in a 200 answer's body (chat or completions endpoint).

    Raises:
        BadBody: the body is not JSON, or holds no choice.
    """
    try:
        data = json.loads(reply.content)
        choice = data["choices"][0]
        if endpoint == "chat":
            text = choice["message"].get("content") or ""
        else:
            text = choice.get("text") or ""
        usage = data.get("usage") or {}
        return CachedResponse(
            text=str(text),
            prompt_tokens=int(usage.get("prompt_tokens") or 0),
            completion_tokens=int(usage.get("completion_tokens") or 0),
            latency_s=round(latency, 6),
            finish_reason=str(choice.get("finish_reason") or ""),
        )
    except (ValueError, KeyError, IndexError, TypeError, AttributeError) as exc:
        raise BadBody(f"{type(exc).__name__}: {snippet(reply.text)}") from None


def snippet(text: str, limit: int = 200) -> str:
    """``text`` on one line, cut to ``limit`` characters."""
    flat = " ".join(text.split())
    return flat if len(flat) <= limit else flat[:limit] + "..."
