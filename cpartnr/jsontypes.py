"""JSON values as types: what ``json.loads`` returns and ``json.dumps`` takes.

:data:`JSONValue` is the recursive alias (a scalar, a list of values, an object of
values), :data:`JSONObject` an object. Code that reads a value it did not build (a line
of ``results.jsonl``, ``run.json``, an event) narrows it with the helpers below instead
of trusting an ``Any``: each returns the value typed, or the default when it has another
shape, so a reader never needs a cast.

The lowest layer of the package: it imports nothing of ``cpartnr``, and every module may
use it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TypeAlias

JSONScalar: TypeAlias = str | int | float | bool | None
"""A JSON leaf (``bool`` is an ``int`` to Python: test it first where it matters)."""

JSONValue: TypeAlias = "JSONScalar | list[JSONValue] | dict[str, JSONValue]"
"""Any JSON document: a scalar, an array or an object, nested to any depth."""

JSONObject: TypeAlias = dict[str, JSONValue]
"""A JSON object (the top of a JSONL line, ``run.json``, an event)."""

JSONArray: TypeAlias = list[JSONValue]
"""A JSON array."""

JSONLike: TypeAlias = "JSONScalar | Sequence[JSONLike] | Mapping[str, JSONLike]"
"""What ``json.dumps`` writes, read-only: a ``list[str]`` or a ``dict[str, int]`` is one,
where it is not a :data:`JSONValue` (``list`` and ``dict`` are invariant). For code that
builds JSON; code that reads it gets a :data:`JSONValue`."""

JSONLikeObject: TypeAlias = Mapping[str, JSONLike]
"""A JSON object being built or passed on (:data:`JSONLike`)."""


def as_object(value: object) -> JSONObject:
    """``value`` if it is a JSON object (a ``dict``); else an empty object."""
    return value if isinstance(value, dict) else {}


def as_list(value: object) -> JSONArray:
    """``value`` if it is a JSON array (a ``list``); else an empty list."""
    return value if isinstance(value, list) else []


def as_str(value: object, default: str = "") -> str:
    """``value`` if it is a string; else ``default``."""
    return value if isinstance(value, str) else default


def as_int(value: object, default: int = 0) -> int:
    """``value`` if it is an integer (not a boolean); else ``default``."""
    if isinstance(value, int) and not isinstance(value, bool):
        return value
    return default


def as_float(value: object, default: float = 0.0) -> float:
    """``value`` as a float if it is a number (not a boolean); else ``default``."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    return default


def as_float_or_none(value: object) -> float | None:
    """``value`` as a float if it is a number (not a boolean); else None."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    return None
