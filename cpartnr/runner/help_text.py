"""A model field's help text, from its description or its class's ``Attributes:`` docstring.

The command line's flags are generated from the config models (:mod:`cpartnr.runner.config`);
this is where their help comes from, so a field documented once documents its flag.
"""

from __future__ import annotations

import re

from pydantic import BaseModel


def description(model: type[BaseModel], name: str) -> str:
    """A field's description: its own, else its entry in the class's ``Attributes:``."""
    text = model.model_fields[name].description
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
