"""The options of the LLM side of a run: which server, which model, how to ask it.

One :class:`LLMOptions` is validated per run and shared by every LLM agent of the run;
:func:`cpartnr.llm.client.open_llm` turns it into the one client they share (and, for
``local``, the embedded server behind it). The API key is never an option: only
the *name* of the environment variable that holds it is, so no key reaches a run
directory, a log or a cache key.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from cpartnr.llm.local import LOCAL_MODEL, LOCAL_N_CTX

DEFAULT_URL = "http://127.0.0.1:8000/v1"
LOCAL_IN_FLIGHT = 4
"""Episodes in flight by default with the embedded server: it answers one request at a time,
and its prompt cache holds the recent prompts of only a few episodes' agents."""
LOCAL_MAX_TOKENS = 64
"""The completion budget by default with the embedded server: enough for a thought and an
action (a constrained answer takes about 40 tokens); a small model that rambles is cut
early instead of writing 256 tokens of nothing on every call."""


class LLMOptions(BaseModel):
    """How LLM agents reach their model.

    Attributes:
        urls: base URLs of OpenAI-compatible servers (``http://host:8000/v1``; a URL
            without ``/v1`` gets it appended); requests are shared round-robin, and a
            retry goes to the next URL. Ignored when ``local``.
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
        cache_path: the SQLite response cache (None: no cache).
        prompts_dir: a folder of prompt templates replacing the packaged ones.
        endpoint: ``chat`` (``/v1/chat/completions``) or ``completions`` (raw prompt).
        api_key_env: the environment variable that holds the API key (may be unset).
        seed: the base sampling seed (a request sends ``seed + sample_index``).
        schema_format: how constrained mode sends its schema: ``json_object`` (llama.cpp:
            ``{"type": "json_object", "schema": ...}``) or ``json_schema`` (OpenAI, vLLM).
        context_chars: prompt budget in characters; above it the oldest history is
            shortened (None: the whole history, the original's behaviour; ``local``
            uses a budget that fits ``LOCAL_N_CTX``).
        backoff_s: the first retry's mean back-off; it doubles per retry.
        max_backoff_s: the cap of one back-off (a longer Retry-After is still honoured).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    urls: list[str] = Field(default_factory=lambda: [DEFAULT_URL])
    model: str = LOCAL_MODEL
    local: bool = False
    action_mode: Literal["react", "constrained"] = "react"
    temperature: float = Field(default=0.0, ge=0.0, le=2.0)
    max_tokens: int = Field(default=256, ge=1)
    timeout_s: float = Field(default=120.0, gt=0.0)
    max_retries: int = Field(default=5, ge=0)
    max_in_flight: int = Field(default=64, ge=1)
    cache_path: Path | None = None
    prompts_dir: Path | None = None
    endpoint: Literal["chat", "completions"] = "chat"
    api_key_env: str = "OPENAI_API_KEY"
    seed: int = 0
    schema_format: Literal["json_object", "json_schema"] = "json_object"
    context_chars: int | None = Field(default=None, ge=1000)
    backoff_s: float = Field(default=0.5, ge=0.0)
    max_backoff_s: float = Field(default=30.0, ge=0.0)

    @model_validator(mode="before")
    @classmethod
    def _local_defaults(cls, data: Any) -> Any:
        if not isinstance(data, dict) or not data.get("local"):
            return data
        defaults = {"max_in_flight": LOCAL_IN_FLIGHT, "max_tokens": LOCAL_MAX_TOKENS}
        return {**data, **{k: v for k, v in defaults.items() if data.get(k) is None}}

    @field_validator("urls")
    @classmethod
    def _check_urls(cls, urls: list[str]) -> list[str]:
        if not urls:
            raise ValueError("at least one server URL is needed")
        for url in urls:
            if not url.startswith(("http://", "https://")):
                raise ValueError(f"{url!r} is not an http(s) URL")
        return urls

    @property
    def prompt_budget(self) -> int | None:
        """The prompt budget in characters (a default that fits the embedded model)."""
        if self.context_chars is not None:
            return self.context_chars
        if self.local:
            # About 3 characters per token for this text, leaving room for the answer.
            return (LOCAL_N_CTX - self.max_tokens - 256) * 3
        return None
