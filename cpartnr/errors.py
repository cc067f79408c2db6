"""The exceptions of cpartnr.

Every error a user can cause is a :class:`CpartnrError`; the command line turns it into
one sentence on stderr and exit code 2, never a traceback::

    CpartnrError            a user mistake: bad file, bad flag mix, bad config
    ├── InputFileError      a file that does not parse or validate (names file, field, reason)
    ├── ConfigMismatchError --resume with a configuration that differs from run.json
    ├── UnknownNameError    an agent kind, planner, provider or episode id that does not exist
    └── WriteError          a file that cannot be written (full disk, read-only folder) or
                            would land outside its run directory
    InfrastructureError     not the user's fault: LLM server gone, planner crashed
    └── LLMError            the LLM server could not give an answer within the retry limit
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, overload

if TYPE_CHECKING:
    from cpartnr.jsontypes import JSONObject, JSONValue


class CpartnrError(Exception):
    """A mistake in what the user handed in; shown as one sentence, exit code 2."""


class InputFileError(CpartnrError):
    """A file that does not parse or does not validate.

    Args:
        path: the file.
        field: the dotted field path inside the file (or a line number), "" if none.
        reason: what is wrong, one sentence without a final period.
    """

    def __init__(self, path: Path | str, field: str, reason: str) -> None:
        self.path = str(path)
        self.field = field
        self.reason = reason
        where = f"{self.path}: {field}: " if field else f"{self.path}: "
        super().__init__(f"{where}{reason}")


class FieldError(ValueError):
    """Raised inside a model validator: a check that knows the field it concerns (``doors.3``).

    :func:`cpartnr.io.validate` joins the field to the model's place in the file.
    """

    def __init__(self, field: str, message: str) -> None:
        super().__init__(message)
        self.field = field


class ConfigMismatchError(CpartnrError):
    """A resume whose configuration differs from the one the run directory was made with."""


class UnknownNameError(CpartnrError):
    """A name (agent kind, planner, episode id, ...) that is not registered or not present."""


class WriteError(CpartnrError):
    """A file the command cannot write, or must not (a path leaving its run directory).

    The message is one sentence naming the file and why; nothing half written is left.
    """


class InfrastructureError(Exception):
    """A failure of the machinery, not of the task: the episode ends with status 'error'."""


class LLMError(InfrastructureError):
    """The LLM server gave no usable answer within the retry limit."""


# --- secrets --------------------------------------------------------------------------

_BEARER = re.compile(r"(?i)\b(bearer|basic)\s+[A-Za-z0-9._~+/=:-]{4,}")
_SECRET_VALUE = re.compile(
    r"""(?ix)
    (["']?\b(?:api[_-]?key|apikey|x-api-key|authorization|access[_-]?token|auth[_-]?token
    |secret|client[_-]?secret|password|passwd)\b["']?)   # the name, maybe quoted
    (\s*[:=]\s*)                                          # its separator
    (?!\*\*\*)(["']?)(?:bearer\s+|basic\s+)?[^\s"',;&}]+\3?  # the value (not yet hidden)
    """
)
_USERINFO = re.compile(r"(https?://)[^/@\s]+@")
SECRET_KEY_NAMES = re.compile(
    r"(?i)^(?:.*(?:api[_-]?key|apikey|secret|password|passwd|authorization|bearer"
    r"|access[_-]?token|auth[_-]?token).*|key|token|auth)$"
)
"""Names of fields whose values are secrets (``api_key``, ``Authorization``, ``token``)."""
HIDDEN = "***"


def scrub(text: str, secrets: Iterable[str] = ()) -> str:
    """``text`` with every secret replaced by ``***`` before it is recorded or printed.

    The given secrets (the API key) wherever they appear, any ``Bearer``/``Basic``
    credential, the value of any ``api_key``/``Authorization``/``token``/``password``
    field (``name: value``, ``name=value``, JSON ``"name": "value"``), and the user
    part of a URL.
    """
    for secret in sorted({s for s in secrets if len(s) >= 4}, key=len, reverse=True):
        text = text.replace(secret, HIDDEN)
    text = _SECRET_VALUE.sub(
        lambda m: f"{m.group(1)}{m.group(2)}{m.group(3)}{HIDDEN}{m.group(3)}", text
    )
    text = _BEARER.sub(lambda m: f"{m.group(1)} {HIDDEN}", text)
    return _USERINFO.sub(rf"\1{HIDDEN}@", text)


@overload
def redact_tree(value: JSONObject) -> JSONObject: ...
@overload
def redact_tree(value: JSONValue) -> JSONValue: ...
def redact_tree(value: JSONValue) -> JSONValue:
    """A JSON-like value with its secrets hidden (``***``).

    The values of secret-named fields, the secret fields of a JSON object held in a
    string (``--llm-extra``), and whatever :func:`scrub` finds in the other strings.
    """
    if isinstance(value, dict):
        out: JSONObject = {}
        for key, item in value.items():
            secret = (
                isinstance(key, str) and SECRET_KEY_NAMES.match(key) and not key.endswith("_env")
            )
            out[key] = HIDDEN if secret and item not in (None, "") else redact_tree(item)
        return out
    if isinstance(value, list | tuple):
        return [redact_tree(v) for v in value]
    if isinstance(value, str):
        return redact_json_text(value)
    return value


def redact_json_text(text: str) -> str:
    """A string with its secrets hidden.

    One that holds a JSON object (``--llm-extra``) loses the values of its secret
    fields (re-dumped canonically; unchanged when there are none); any other is scrubbed.
    """
    import json

    stripped = text.strip()
    if stripped.startswith("{"):
        try:
            data = json.loads(stripped)
        except (ValueError, RecursionError):
            return scrub(text)
        if isinstance(data, dict):
            hidden = redact_tree(data)
            if hidden == data:
                return text  # nothing secret: the same bytes as before
            return json.dumps(hidden, sort_keys=True, separators=(",", ":"))
    return scrub(text)
