"""Loading validated files: JSON and JSONL into pydantic models, errors as one sentence."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import TypeVar

from pydantic import BaseModel, ValidationError

from cpartnr.errors import FieldError, InputFileError

M = TypeVar("M", bound=BaseModel)


def _file_path(data: object, loc: tuple[int | str, ...]) -> str:
    """The dotted path of an error location as it reads in the file.

    pydantic puts union members in the location (``propositions.0.is_on_top.args``);
    a part that names nothing in the data, before the last, is such a tag and is dropped;
    so is the ``[key]`` it appends when a dict key (not its value) is wrong.
    """
    parts: list[str] = []
    node = data
    for k, part in enumerate(loc):
        if part == "[key]":
            continue
        in_dict = isinstance(node, dict) and part in node
        in_list = isinstance(node, list | tuple) and isinstance(part, int) and part < len(node)
        if in_dict or in_list:
            node = node[part]  # type: ignore[index]
        elif k < len(loc) - 1:
            continue
        parts.append(str(part))
    return ".".join(parts)


def _first_error(exc: ValidationError, data: object) -> tuple[str, str]:
    err = exc.errors(include_url=False)[0]
    field = _file_path(data, tuple(err["loc"]))
    reason = err["msg"]
    origin = (err.get("ctx") or {}).get("error")
    if isinstance(origin, FieldError):
        # A model-level check that knows its field: join it to where the model sits.
        return ".".join(p for p in (field, origin.field) if p), str(origin)
    if err["type"] == "missing":
        reason = "field required"
    elif err["type"] == "extra_forbidden":
        reason = "unknown field"
    if reason.startswith("Value error, "):
        reason = reason[len("Value error, ") :]
    return field, reason


def validate(model: type[M], data: object, path: Path | str, prefix: str = "") -> M:
    """Validate ``data`` as ``model``; a failure names the file, the field path and the reason."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        field, reason = _first_error(exc, data)
        full = ".".join(p for p in (prefix, field) if p)
        raise InputFileError(path, full, reason) from None


def read_text(path: Path | str) -> str:
    """A UTF-8 text file's contents, or :class:`InputFileError` saying why it cannot be read."""
    p = Path(path)
    try:
        return p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputFileError(p, "", "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(p, "", f"cannot be read ({exc.__class__.__name__})") from None


def read_json(path: Path | str) -> object:
    """Parse a JSON file, or raise :class:`InputFileError` saying where it is broken."""
    p = Path(path)
    text = read_text(p)
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputFileError(p, f"line {exc.lineno}", f"not valid JSON ({exc.msg})") from None


def load_json_model(model: type[M], path: Path | str) -> M:
    """Read one JSON file as one validated model."""
    return validate(model, read_json(path), path)


def iter_json_lines(path: Path | str) -> Iterator[tuple[int, object]]:
    """Parse a JSONL file line by line: (line number, value); blank lines are skipped."""
    p = Path(path)
    try:
        fh = p.open(encoding="utf-8")
    except FileNotFoundError:
        raise InputFileError(p, "", "no such file") from None
    with fh:
        for lineno, line in enumerate(fh, start=1):
            if not line.strip():
                continue
            try:
                yield lineno, json.loads(line)
            except json.JSONDecodeError as exc:
                raise InputFileError(p, f"line {lineno}", f"not valid JSON ({exc.msg})") from None


def iter_jsonl_models(model: type[M], path: Path | str) -> Iterator[M]:
    """Read a JSONL file line by line as validated models (blank lines are skipped)."""
    for lineno, data in iter_json_lines(path):
        yield validate(model, data, path, prefix=f"line {lineno}")
