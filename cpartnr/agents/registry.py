"""Agent kinds by name, with lazy entry points (like Gymnasium's ``register``).

A kind is registered as ``"module:attr"``; the module is imported only when an agent of
that kind is made, so ``cpartnr --help`` stays fast. A factory is called as
``factory(agent_id, **options)`` and returns an :class:`~cpartnr.protocol.agent.Agent`.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

from cpartnr.errors import UnknownNameError
from cpartnr.protocol.agent import Agent

_REGISTRY: dict[str, str] = {}


def register(name: str, entry_point: str) -> None:
    """Register an agent kind; a duplicate name is an error."""
    if name in _REGISTRY:
        raise ValueError(f"agent kind {name!r} is already registered")
    if ":" not in entry_point:
        raise ValueError(f"entry point {entry_point!r} must be 'module:attr'")
    _REGISTRY[name] = entry_point


def kinds() -> tuple[str, ...]:
    """The registered agent kinds, sorted."""
    return tuple(sorted(_REGISTRY))


def factory(name: str) -> Callable[..., Agent]:
    """The factory of a kind (imports its module now)."""
    try:
        entry = _REGISTRY[name]
    except KeyError:
        raise UnknownNameError(
            f"unknown agent kind {name!r}; known kinds: {', '.join(kinds())}"
        ) from None
    module, attr = entry.split(":", 1)
    obj: Callable[..., Agent] = getattr(importlib.import_module(module), attr)
    return obj


def make(name: str, agent_id: str, **options: Any) -> Agent:
    """Make an agent of a registered kind."""
    return factory(name)(agent_id, **options)


# The built-in kinds. Their modules are imported only when used.
register("script", "cpartnr.agents.script:ScriptAgent")
register("scripted", "cpartnr.agents.scripted:make_scripted")
register("oracle", "cpartnr.agents.oracle:OracleAgent")
register("llm", "cpartnr.agents.llm.agent:make_llm_agent")
