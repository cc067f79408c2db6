"""Run options from the command line's plain values, with errors that name the flag.

The CLI hands over what the user typed (None for an option not given); these functions
build the validated :class:`~cpartnr.sim.config.SimConfig` and LLM options, and turn a
validation error into one sentence naming the flag, e.g. ``--range: Input should be
greater than or equal to 0``.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping, Sequence
from typing import Any

from pydantic import BaseModel, ValidationError

from cpartnr.errors import CpartnrError
from cpartnr.sim.config import SimConfig

LLM_FLAGS = {
    "urls": "--llm",
    "local": "--llm",
    "model": "--model",
    "action_mode": "--action-mode",
    "temperature": "--temperature",
    "max_tokens": "--max-tokens",
    "cache_path": "--cache",
    "max_in_flight": "--max-in-flight",
    "prompts_dir": "--prompts",
    "timeout_s": "--llm-timeout",
    "max_retries": "--llm-retries",
    "endpoint": "--endpoint",
    "schema_format": "--schema-format",
    "seed": "--seed",
}
"""LLMOptions field -> the flag that sets it."""


def flag_of(field: str) -> str:
    """The flag of a SimConfig field (``view_radius`` -> ``--view-radius``)."""
    return "--" + field.replace("_", "-")


def validated(model: type[BaseModel], given: Mapping[str, Any], flags: Mapping[str, str]) -> Any:
    """``model(**given)``; a failure becomes a CpartnrError naming the flag."""
    try:
        return model(**given)
    except ValidationError as exc:
        err = exc.errors(include_url=False)[0]
        field = str(err["loc"][0]) if err["loc"] else ""
        raise CpartnrError(f"{flags.get(field, field)}: {err['msg']}") from None


def sim_config(values: Mapping[str, Any]) -> SimConfig:
    """The episode options from SimConfig field values (None: keep the default)."""
    given = {k: v for k, v in values.items() if v is not None}
    config: SimConfig = validated(SimConfig, given, {k: flag_of(k) for k in values})
    return config


def llm_options(targets: Sequence[str], values: Mapping[str, Any]) -> Any:
    """The LLM options: ``targets`` are the ``--llm`` values (``local`` or URLs).

    Raises:
        CpartnrError: the LLM side is not installed, or a value is invalid.
    """
    try:
        module = importlib.import_module("cpartnr.llm.options")
    except ImportError as exc:
        raise CpartnrError(f"LLM agents are not available in this installation ({exc})") from None
    given: dict[str, Any] = {k: v for k, v in values.items() if v is not None}
    if "local" in targets:
        given["local"] = True
    urls = [t for t in targets if t != "local"]
    if urls:
        given["urls"] = urls
    return validated(module.LLMOptions, given, LLM_FLAGS)
