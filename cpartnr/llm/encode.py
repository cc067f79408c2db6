"""A request body to the JSON text sent, without re-encoding what the last call sent.

:func:`encode_body` gives exactly ``json.dumps(body, ensure_ascii=False, separators=(",",
":"), allow_nan=False)``. An agent's prompt only grows between calls (the history is
append-only, as the server's prefix cache assumes), so most of a call's text was in the
previous one: chat message contents are encoded once each (a bounded memo by text), and
a raw prompt that starts with the previous one is encoded from where that one ended (a
JSON string's escapes are per character, so the prefix's encoding is the prefix of the
whole's).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass

_MEMO_LIMIT = 20_000
_strings: dict[str, str] = {}
_last: list[tuple[str, str]] = [("", '""')]
"""The last raw prompt encoded and its JSON text, one pair swapped whole (thread-safe)."""


_ENCODER = json.JSONEncoder(ensure_ascii=False, separators=(",", ":"), allow_nan=False)
"""What ``json.dumps`` with those arguments builds on every call, built once."""
_dumps = _ENCODER.encode
_messages: dict[tuple[str, str], str] = {}


@dataclass(frozen=True)
class Encoded:
    """A body value's JSON text, kept by its caller (an agent's append-only transcript).

    Attributes:
        key: the body's key it is the value of (``messages`` or ``prompt``).
        parts: the value's JSON text, as :func:`encode_json` would give it, in pieces
            (joined only into the body sent).
    """

    key: str
    parts: tuple[str, ...]

    @property
    def text(self) -> str:
        """The JSON text, its parts joined."""
        return "".join(self.parts)


def encode_json(value: object) -> str:
    """``value``'s compact JSON text, as :func:`encode_body` encodes each value."""
    return _dumps(value)


def _string(text: str) -> str:
    """A message content's JSON text, encoded once."""
    found = _strings.get(text)
    if found is None:
        if len(_strings) >= _MEMO_LIMIT:
            _strings.clear()
        found = _strings[text] = _dumps(text)
    return found


def _prompt(text: str) -> str:
    """A raw prompt's JSON text, only its new tail encoded when it extends the last one."""
    previous, encoded = _last[0]
    if previous and text.startswith(previous):
        out = encoded[:-1] + _dumps(text[len(previous) :])[1:]
    else:
        out = _dumps(text)
    _last[0] = (text, out)
    return out


def _message(message: object) -> str:
    """A chat message's JSON text; a ``{"role": ..., "content": ...}`` of strings once."""
    if type(message) is dict and len(message) == 2:
        role, content = message.get("role"), message.get("content")
        if type(role) is str and type(content) is str and next(iter(message)) == "role":
            key = (role, content)
            found = _messages.get(key)
            if found is None:
                if len(_messages) >= _MEMO_LIMIT:
                    _messages.clear()
                found = f'{{"role":{_dumps(role)},"content":{_string(content)}}}'
                _messages[key] = found
            return found
    return _dumps(message)


def encode_body(body: Mapping[str, object]) -> str:
    """``body`` as the compact JSON text the client sends (see the module docstring)."""
    parts = []
    for key, value in body.items():
        if type(key) is not str:
            return _dumps(body)
        if key == "messages" and type(value) is list:
            text = "[" + ",".join(_message(m) for m in value) + "]"
        elif key == "prompt" and type(value) is str:
            text = _prompt(value)
        else:
            text = _dumps(value)
        parts.append(f"{_dumps(key)}:{text}")
    return "{" + ",".join(parts) + "}"
