"""Before a sweep's first episode: does every server answer, and serve the model named?

A sweep against a server that is down, or that serves another model, would otherwise
play every episode to an ``error`` line after all its retries. :func:`check_servers`
asks each server ``GET <base>/models`` once (the OpenAI-compatible list of models) and
raises one :class:`~cpartnr.errors.CpartnrError` sentence naming the URL when it does
not answer, answers with an error, or does not list the model. The embedded server
needs no check: it serves the model it was started with, and checks itself.
"""

from __future__ import annotations

import asyncio
import json
import os
from collections.abc import Iterable

import httpx

from cpartnr.errors import CpartnrError

CHECK_TIMEOUT_S = 10.0
"""How long one server may take to list its models (a connection refused fails at once)."""


class ServerCheckError(CpartnrError):
    """A server of the run does not answer, or does not serve the model named."""


def models_url(base: str) -> str:
    """``<base>/v1/models`` of a base URL given with or without ``/v1``."""
    base = base.rstrip("/")
    if not base.endswith("/v1"):
        base += "/v1"
    return base + "/models"


async def check_server(
    client: httpx.AsyncClient, base: str, model: str, headers: dict[str, str]
) -> None:
    """Check one server lists ``model``.

    Raises:
        ServerCheckError: it does not answer, answers with an error, or lacks the model.
    """
    url = models_url(base)
    try:
        reply = await client.get(url, headers=headers)
    except httpx.HTTPError as exc:
        detail = f"{type(exc).__name__}: {exc}".rstrip(": ")
        raise ServerCheckError(f"no LLM server answers at {url} ({detail})") from None
    if reply.status_code != 200:
        raise ServerCheckError(f"the LLM server at {url} answers HTTP {reply.status_code}")
    try:
        served = [str(entry["id"]) for entry in json.loads(reply.content)["data"]]
    except (ValueError, KeyError, TypeError) as exc:
        raise ServerCheckError(
            f"the LLM server at {url} does not list its models ({type(exc).__name__})"
        ) from None
    if model not in served:
        shown = ", ".join(repr(m) for m in served[:5]) or "none"
        raise ServerCheckError(
            f"the LLM server at {url} does not serve model {model!r} (it serves {shown})"
        )


async def check_servers(
    targets: Iterable[tuple[str, str]], api_key_env: str = "OPENAI_API_KEY"
) -> None:
    """Check every distinct (base URL, model) at once; the first failure in order is raised.

    Raises:
        ServerCheckError: a server does not answer or does not serve its model.
    """
    key = os.environ.get(api_key_env, "")
    headers = {"Authorization": f"Bearer {key}"} if key else {}
    unique = list(dict.fromkeys(targets))
    async with httpx.AsyncClient(timeout=httpx.Timeout(CHECK_TIMEOUT_S)) as client:
        results = await asyncio.gather(
            *(check_server(client, url, model, headers) for url, model in unique),
            return_exceptions=True,
        )
    for result in results:
        if isinstance(result, BaseException):
            raise result


def preflight(options: Iterable[object]) -> None:
    """Check the servers of each agent's :class:`~cpartnr.llm.options.LLMOptions` (not local).

    Raises:
        ServerCheckError: a server does not answer or does not serve its model.
    """
    from cpartnr.llm.options import LLMOptions

    chosen = [o for o in options if isinstance(o, LLMOptions) and not o.local]
    if not chosen:
        return
    targets = [(url, o.model) for o in chosen for url in o.urls]
    asyncio.run(check_servers(targets, chosen[0].api_key_env))
