"""The headers and TLS context of the LLM client's requests (the API key read here only)."""

from __future__ import annotations

import functools
import os
import ssl

import httpx

from cpartnr.errors import LLMError
from cpartnr.llm.options import LLMOptions

USER_AGENT = "cpartnr"
"""What every request says it is."""


@functools.cache
def tls_context() -> ssl.SSLContext:
    """The default TLS context of httpx, built once per process and shared by every pool.

    Building it loads the CA bundle (about 25 ms); one per pool made a 64-wide client
    spend a tenth of a second before its first request.
    """
    return httpx.create_ssl_context()


def headers(options: LLMOptions) -> dict[str, str]:
    """The API key's header, read from the environment (none when the variable is unset)."""
    key = os.environ.get(options.api_key_env, "")
    return {"Authorization": f"Bearer {key}"} if key else {}


def post_headers(options: LLMOptions) -> tuple[tuple[bytes, bytes], ...]:
    """The headers of a completion on the lean path (Host and Content-Length aside).

    Raises:
        LLMError: the API key holds a line break (it would end the header).
    """
    fixed = [
        (b"Accept", b"application/json"),
        (b"Accept-Encoding", b"gzip, deflate"),
        (b"Content-Type", b"application/json"),
        (b"User-Agent", USER_AGENT.encode()),
    ]
    for name, value in headers(options).items():
        if "\r" in value or "\n" in value:
            raise LLMError(f"${options.api_key_env} holds a line break; it cannot be sent")
        fixed.append((name.encode(), value.encode("latin-1", errors="replace")))
    return tuple(fixed)
