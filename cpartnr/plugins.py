"""What every plugin registry shares: a ``module:attr`` factory loaded on demand, and options.

Agent kinds (:mod:`cpartnr.agents.registry`), channel models and feedback modes
(:mod:`cpartnr.sim.plugins`) are all named ``module:attr`` and configured with
``key=value`` options; this module loads the one and parses the other, so every registry
says the same sentence for the same mistake.
"""

from __future__ import annotations

import importlib
import json
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, Any

from cpartnr.errors import CpartnrError

if TYPE_CHECKING:
    from cpartnr.jsontypes import JSONObject, JSONValue


def load_factory(entry: str, what: str, expected: str) -> Callable[..., Any]:
    """The callable that ``entry`` (``module:attr``, ``attr`` may be dotted) names.

    What it makes is unknown here (``Any``): each registry checks it (an agent, a channel
    model) and types it.

    Args:
        entry: ``module:attr``.
        what: how the sentence names the thing loaded (``agent kind 'x'``).
        expected: what it must be, for the sentence (``a factory or a class``).

    Raises:
        CpartnrError: the module does not import, has no such attribute, or it is not
            callable.
    """
    module, _, attr = entry.partition(":")
    try:
        obj: object = importlib.import_module(module)
        for part in attr.split("."):
            obj = getattr(obj, part)
    except ImportError as exc:
        raise CpartnrError(f"{what}: module {module!r} cannot be imported ({exc})") from None
    except AttributeError:
        raise CpartnrError(f"{what}: module {module!r} has no {attr!r}") from None
    if not callable(obj):
        raise CpartnrError(f"{what}: {entry} is not {expected}")
    return obj


def parse_options(items: Iterable[str]) -> JSONObject:
    """``key=value`` items as a dict; a later key wins.

    A value is JSON if it parses (``3``, ``true``, ``[1, 2]``, ``"x"``), else the string
    as given.
    """
    out: JSONObject = {}
    for item in items:
        key, _, raw = item.partition("=")
        try:
            value: JSONValue = json.loads(raw)
        except json.JSONDecodeError:
            value = raw
        out[key.strip()] = value
    return out
