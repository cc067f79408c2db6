"""The options of the LLM side of a run: which server, which model, how to ask it.

One :class:`LLMOptions` is validated per run and shared by every LLM agent of the run;
:func:`cpartnr.llm.client.open_llm` turns it into the one client they share (and, for
``local``, the embedded server behind it). The API key is never an option: only
the *name* of the environment variable that holds it is, so no key reaches a run
directory, a log or a cache key.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Literal, cast

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    field_serializer,
    field_validator,
    model_validator,
)

from cpartnr.llm.local import LOCAL_MODEL, LOCAL_N_CTX

DEFAULT_URL = "http://127.0.0.1:8000/v1"
BASE_URL_ENV = "OPENAI_BASE_URL"
"""The environment variable whose URL is the default server (as in OpenAI's own clients)."""
LOCAL_IN_FLIGHT = 2
"""Episodes in flight by default with the embedded server: it answers one request at a time
(more episodes in flight only queue), and its prompt cache (``CACHE_BYTES``) holds the
recent prompts of about two episodes' four agents."""
LOCAL_MAX_TOKENS = 64
"""The completion budget by default with the embedded server: enough for a thought and an
action (a constrained answer takes about 40 tokens); a small model that rambles is cut
early instead of writing 250 tokens of nothing on every call."""


def default_urls() -> list[str]:
    """``[$OPENAI_BASE_URL]`` when it is set and not empty, else ``[DEFAULT_URL]``."""
    url = os.environ.get(BASE_URL_ENV, "").strip()
    return [url or DEFAULT_URL]


class LLMOptions(BaseModel):
    """How LLM agents reach their model.

    Attributes:
        urls: base URLs of OpenAI-compatible servers (``http://host:8000/v1``; a URL
            without ``/v1`` gets it appended); requests are shared round-robin, and a
            retry goes to the next URL. Ignored when ``local``. By default
            ``$OPENAI_BASE_URL`` if it is set, else ``DEFAULT_URL``.
        model: the model name sent with every request (and shown as ``llm:<model>``).
        local: start the embedded llama.cpp server with SmolLM2-135M-Instruct.
        action_mode: ``react`` (free text) or ``constrained`` (JSON schema whose action
            is an enum of the calls well-formed now).
        temperature: sampling temperature (0 is greedy).
        max_tokens: the completion budget of one call (``LOCAL_MAX_TOKENS`` by default
            with ``local``).
        timeout_s: the timeout of one HTTP request.
        max_retries: retries after the first attempt before the call fails with LLMError.
        max_in_flight: requests in flight at once over the whole client (the runner also
            takes it as the number of episodes in flight); ``LOCAL_IN_FLIGHT`` by default
            with ``local``.
        cache_path: the SQLite response cache file (None: no cache here; the command
            line's sweeps use :func:`~cpartnr.llm.cache.default_cache_path` unless
            ``no_cache``).
        no_cache: ask the servers every time and keep no answer (a sweep's default is
            the response cache, so that a second run replays the first).
        prompts_dir: a prompt pack (a folder, docs/llm.md "Prompt packs") replacing the
            built-in one file by file.
        prompt_hints: the pack's named hints to put in the tool descriptions (none by
            default: the built-in pack gives no hint the original does not give).
        context: how an agent's history is shown (docs/llm.md, "Context strategies"):
            ``full`` (the original: every turn), ``window:K``, ``digest``, or
            ``module:attr`` (a plugin).
        endpoint: ``chat`` (``/v1/chat/completions``) or ``completions`` (raw prompt).
        api_key_env: the environment variable that holds the API key (may be unset;
            ``OPENAI_API_KEY`` by default, as in OpenAI's own clients). The key itself is
            read when the client opens and goes only into the ``Authorization`` header.
        seed: the base sampling seed (a request sends ``seed + sample_index``).
        schema_format: how constrained mode sends its schema: ``json_schema`` (OpenAI,
            vLLM), ``json_object`` (llama.cpp: ``{"type": "json_object", "schema": ...}``),
            or ``auto``: ``json_object`` for the embedded server, else ``json_schema``
            (:attr:`resolved_schema_format` says which).
        context_tokens: the server's context length in tokens; the history is shortened
            (oldest turns first) so that prompt plus ``max_tokens`` fit in it, counted
            with the server's tokenizer (None: ``LOCAL_N_CTX`` with ``local``, else no
            limit: the whole history, the original's behaviour).
        context_chars: a prompt budget in characters instead (for a server whose length
            is unknown); None: none.
        server_wait_s: how long to pause for a server that stopped accepting connections
            before its requests fail (0: do not wait).
        backoff_s: the first retry's mean back-off; it doubles per retry.
        max_backoff_s: the cap of one back-off (a longer Retry-After is still honoured).
        lenient_parser: read a ReAct answer by our lenient rules instead of the original's:
            the tool name is the identifier right before a ``[`` anywhere on the last line,
            arguments are stripped, and only a last line ``Done[]`` ends the agent
            (docs/semantics.md, "The ReAct prompt"). Off by default.
        extra: a JSON object of extra request fields, merged into every request body
            (and so into the cache key); kept as canonical JSON text.
        robot_urls, robot_model, robot_temperature: the robot's own servers, model and
            temperature (None or empty: the shared ones); likewise ``human_*``.
        list_states: list object states (is_clean, is_filled, ...) in the LLM agents'
            world texts (a ``[sim]`` key before: a file that puts it there still loads).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    urls: list[str] = Field(default_factory=lambda: default_urls())
    model: str = LOCAL_MODEL
    local: bool = False
    action_mode: Literal["react", "constrained"] = "react"
    temperature: float = Field(default=0.0, ge=0.0, le=2.0)
    max_tokens: int = Field(default=250, ge=1)
    timeout_s: float = Field(default=120.0, gt=0.0)
    max_retries: int = Field(default=5, ge=0)
    max_in_flight: int = Field(default=64, ge=1)
    cache_path: Path | None = Field(
        default=None,
        description="the SQLite response cache file (default: llm-cache.sqlite in "
        "$CPARTNR_CACHE_DIR, else $XDG_CACHE_HOME/cpartnr or ~/.cache/cpartnr); a second "
        "run replays its answers",
    )
    no_cache: bool = Field(
        default=False, description="ask the servers every time and keep no answer"
    )
    prompts_dir: Path | None = None
    prompt_hints: frozenset[str] = Field(
        default=frozenset(),
        description="the prompt pack's hints to give, comma-separated, or all (the built-in "
        "pack's: reach, faucet; none by default)",
    )
    context: str = Field(
        default="full",
        description="how the history is shown: full (the original), window:K, digest, "
        "or module:attr",
    )
    endpoint: Literal["chat", "completions"] = "chat"
    api_key_env: str = "OPENAI_API_KEY"
    seed: int = 0
    schema_format: Literal["auto", "json_object", "json_schema"] = Field(
        default="auto",
        description="constrained mode's schema dialect: json_schema (OpenAI, vLLM), "
        "json_object (llama.cpp), or auto (json_object for the embedded server)",
    )
    context_tokens: int | None = Field(
        default=None,
        ge=256,
        description="the server's context length in tokens (default: the embedded "
        "server's, else none); the oldest history is shortened so prompt and answer fit",
    )
    context_chars: int | None = Field(default=None, ge=1000)
    server_wait_s: float = Field(default=300.0, ge=0.0)
    backoff_s: float = Field(default=0.5, ge=0.0)
    max_backoff_s: float = Field(default=30.0, ge=0.0)
    lenient_parser: bool = False
    extra: str | None = Field(
        default=None,
        description="a JSON object of extra fields merged into every request body "
        "(part of the cache key and of the resume check), e.g. '{\"top_p\": 0.9}'",
    )
    robot_urls: list[str] = Field(
        default_factory=list, description="the robot's own server URL (default: --llm)"
    )
    robot_model: str | None = Field(default=None, description="the robot's own model")
    robot_temperature: float | None = Field(
        default=None, ge=0.0, le=2.0, description="the robot's own sampling temperature"
    )
    human_urls: list[str] = Field(
        default_factory=list, description="the human's own server URL (default: --llm)"
    )
    human_model: str | None = Field(default=None, description="the human's own model")
    human_temperature: float | None = Field(
        default=None, ge=0.0, le=2.0, description="the human's own sampling temperature"
    )
    keep_cut_answers: bool = Field(
        default=False,
        description="also cache answers cut by max_tokens (finish_reason length), under "
        "cache keys of their own; by default only complete answers are cached",
    )
    list_states: bool = Field(
        default=False,
        description="list object states (is_clean, is_filled, ...) in the LLM agents' world texts",
    )

    @model_validator(mode="before")
    @classmethod
    def _local_defaults(cls, data: object) -> object:
        if not isinstance(data, dict) or not data.get("local"):
            return data
        defaults = {"max_in_flight": LOCAL_IN_FLIGHT, "max_tokens": LOCAL_MAX_TOKENS}
        return {**data, **{k: v for k, v in defaults.items() if data.get(k) is None}}

    @field_validator("prompt_hints", mode="before")
    @classmethod
    def _hint_names(cls, value: object) -> frozenset[str]:
        if value is None:
            return frozenset()
        if isinstance(value, str):
            value = [part.strip() for part in value.split(",") if part.strip()]
        return frozenset(str(v) for v in cast(Iterable[object], value))  # pydantic checks

    @field_serializer("prompt_hints")
    def _hints_sorted(self, hints: frozenset[str]) -> list[str]:
        return sorted(hints)

    @field_validator("context")
    @classmethod
    def _check_context(cls, value: str) -> str:
        if value in ("full", "digest"):
            return value
        head, sep, rest = value.partition(":")
        if head == "window":
            if rest.isdigit() and int(rest) >= 1:
                return value
            raise ValueError(f"{value!r}: window:K needs a whole number K >= 1")
        if sep and head and rest:
            return value  # a plugin, module:attr, loaded by the agent
        raise ValueError(f"{value!r}: use full, window:K, digest or module:attr")

    @field_validator("urls")
    @classmethod
    def _check_urls(cls, urls: list[str]) -> list[str]:
        if not urls:
            raise ValueError("at least one server URL is needed")
        for url in urls:
            if not url.startswith(("http://", "https://")):
                raise ValueError(f"{url!r} is not an http(s) URL")
        return urls

    @field_validator("robot_urls", "human_urls")
    @classmethod
    def _check_agent_urls(cls, urls: list[str]) -> list[str]:
        if "local" in urls:
            raise ValueError("the embedded server is shared by both agents: use --llm local")
        return cls._check_urls(urls) if urls else urls

    @field_validator("extra")
    @classmethod
    def _check_extra(cls, text: str | None) -> str | None:
        if text is None:
            return None
        try:
            fields = json.loads(text)
        except ValueError as exc:
            raise ValueError(f"{text!r} is not JSON ({exc})") from None
        if not isinstance(fields, dict):
            raise ValueError(f"{text!r} is not a JSON object")
        return json.dumps(fields, sort_keys=True, separators=(",", ":"))

    @property
    def extra_fields(self) -> dict[str, object]:
        """``extra`` as a dict (empty when unset)."""
        fields: dict[str, object] = json.loads(self.extra) if self.extra else {}
        return fields

    def role_overrides(self, role: Literal["robot", "human"]) -> dict[str, object]:
        """What one agent changes of the shared options: its servers, model, temperature."""
        own = {
            "urls": getattr(self, f"{role}_urls") or None,
            "model": getattr(self, f"{role}_model"),
            "temperature": getattr(self, f"{role}_temperature"),
        }
        changes = {k: v for k, v in own.items() if v is not None}
        if "urls" in changes:
            changes["local"] = False
        return changes

    def for_role(self, role: Literal["robot", "human"]) -> LLMOptions:
        """The options one agent uses (the shared ones with its own overrides)."""
        changes = self.role_overrides(role)
        return self.model_copy(update=changes) if changes else self

    @property
    def resolved_schema_format(self) -> Literal["json_object", "json_schema"]:
        """The schema dialect requests use (``auto`` resolved: the run summary shows it)."""
        if self.schema_format != "auto":
            return self.schema_format
        return "json_object" if self.local else "json_schema"

    @property
    def context_limit(self) -> int | None:
        """The context length in tokens, when known from the options."""
        if self.context_tokens is not None:
            return self.context_tokens
        return LOCAL_N_CTX if self.local else None

    @property
    def prompt_budget(self) -> int | None:
        """The prompt budget in characters (``context_chars``; None: counted in tokens)."""
        return self.context_chars
