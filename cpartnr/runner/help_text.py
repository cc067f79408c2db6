"""A model field's help text, from its description or its class's ``Attributes:`` docstring.

The command line's flags are generated from the config models (:mod:`cpartnr.runner.config`);
this is where their help comes from, so a field documented once documents its flag.
"""

from __future__ import annotations

import re
from collections.abc import Mapping

from pydantic import BaseModel
from pydantic.fields import FieldInfo


def fields_of(model: type[BaseModel]) -> Mapping[str, FieldInfo]:
    """A config model's options by name: its fields, or SimConfig's by their flat names."""
    from cpartnr.sim.config import SimConfig

    if issubclass(model, SimConfig):
        return {name: flat.info for name, flat in SimConfig.flat_fields().items()}
    return model.model_fields


def groups_of(model: type[BaseModel]) -> Mapping[str, Mapping[str, str]]:
    """A config model's groups of options (``[sim.channel]``): field -> flat name, by group."""
    from cpartnr.sim.config import PARTS, SimConfig

    if not issubclass(model, SimConfig):
        return {}
    return {name: {f: p.FLAT.get(f, f) for f in p.model_fields} for name, p in PARTS.items()}


def error_name(model: type[BaseModel], loc: tuple[int | str, ...]) -> str:
    """The option a validation error is about (SimConfig's by its flat name)."""
    from cpartnr.sim.config import SimConfig

    if issubclass(model, SimConfig):
        return SimConfig.flat_name(loc)
    return str(loc[0]) if loc else ""


def description(model: type[BaseModel], name: str) -> str:
    """A field's description: its own, else its entry in the class's ``Attributes:``."""
    text = fields_of(model)[name].description
    if not text:
        text = _attributes(model.__doc__ or "").get(name, "")
    extra = getattr(model, "field_help", None)
    if callable(extra):
        text = f"{text} {extra(name)}"
    return " ".join(text.replace("``", "'").split())


def _attributes(doc: str) -> dict[str, str]:
    """The ``Attributes:`` section of a Google-style docstring, by name."""
    out: dict[str, str] = {}
    inside, current = False, None
    for line in doc.splitlines():
        stripped = line.strip()
        if stripped == "Attributes:":
            inside = True
            continue
        if not inside:
            continue
        if stripped and not line.startswith(" "):
            break
        match = re.match(r"\s{4,8}(\w+): (.*)", line)
        if match and len(line) - len(line.lstrip()) <= 8:
            current = match.group(1)
            out[current] = match.group(2)
        elif current and stripped:
            out[current] += " " + stripped
        elif not stripped and current:
            current = None
    return out
