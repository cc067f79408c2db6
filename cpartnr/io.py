"""Safe file reading and writing: JSON and JSONL into pydantic models, errors as one sentence.

Also the two guards of everything the testbed writes (docs/safety.md): ids are names,
never paths (:data:`SafeId`, :func:`check_id`), every file a run writes is checked to lie
inside its run directory (:func:`inside`), and files are replaced atomically
(:func:`write_atomic`).
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Annotated, TypeVar

from pydantic import AfterValidator, BaseModel, Field, Strict, ValidationError

from cpartnr.errors import FieldError, InputFileError, WriteError

M = TypeVar("M", bound=BaseModel)

SAFE_ID = re.compile(r"[A-Za-z0-9_][A-Za-z0-9._,=+@:-]{0,199}")
"""What a scene, episode, condition or run id may be: a plain file name (letters, digits
and ``. _ , = + @ : -``; not starting with ``.``; at most 200 characters; a grid's cells
are named ``range=3,loss_probability=0``, or ``channel=mypkg:Walls`` for a plugin's)."""

MAX_JSON_DEPTH = 200
"""Deeper nesting than this in an input file is refused (no scene or episode needs 10)."""


def id_problem(value: str) -> str | None:
    """Why ``value`` is not a safe id, or None if it is one."""
    if SAFE_ID.fullmatch(value):
        return None
    return (
        f"{value!r} is not a safe id (use letters, digits and . _ , = + @ : -, "
        "not starting with '.', at most 200 characters)"
    )


def check_id(value: str) -> str:
    """``value`` if it is a safe id; else ValueError (in a model: the field's error)."""
    problem = id_problem(value)
    if problem is not None:
        raise ValueError(problem)
    return value


SafeId = Annotated[str, AfterValidator(check_id)]
"""A string field that must be a safe id (:data:`SAFE_ID`)."""

Finite = Annotated[float, Strict(), Field(allow_inf_nan=False)]
"""A number of an input file: an int or a float, finite; never a string or a boolean."""

Int = Annotated[int, Strict()]
"""An integer of an input file: never a boolean, a float or a string."""

Bool = Annotated[bool, Strict()]
"""A boolean of an input file: ``true`` or ``false`` only (not ``"yes"``, not ``1``)."""


def inside(root: Path | str, *parts: str) -> Path:
    """``root / parts``, refused unless it stays inside ``root`` once resolved.

    Every part must be a plain name (no separator, no NUL, not ``.`` or ``..``), and the
    resolved path (symbolic links followed) must lie under the resolved ``root``: a link
    planted in a run directory cannot send a write elsewhere.

    Raises:
        WriteError: the path would leave ``root``.
    """
    base = Path(root)
    for part in parts:
        bad = not part or "\x00" in part or "/" in part or "\\" in part or part in (".", "..")
        if bad:
            raise WriteError(f"refusing to write {part!r} under {base}: not a plain file name")
    path = base.joinpath(*parts)
    real_root = base.resolve()
    real = path.resolve()
    if real != real_root and not real.is_relative_to(real_root):
        raise WriteError(f"refusing to write {path}: it resolves to {real}, outside {base}")
    return path


def write_error(path: Path | str, exc: OSError) -> WriteError:
    """The one sentence of a failed write (full disk, read-only folder, no permission)."""
    reason = exc.strerror or exc.__class__.__name__
    if exc.errno == errno.ENOSPC:
        reason = "the disk is full"
    elif exc.errno == errno.EROFS:
        reason = "the folder is read-only"
    return WriteError(f"cannot write {path}: {reason}; nothing was changed")


def write_atomic(path: Path | str, data: str | bytes, *, sync: bool = True) -> None:
    """Replace ``path`` with ``data``: a temporary file in the same folder, fsync, rename.

    A kill, a full disk or a read-only folder leaves the old file (or none) and no
    temporary file; a reader never sees half a file. Text is written as UTF-8 with
    newline line ends. ``sync=False`` skips the fsync (an event log per episode: a sync
    costs more than the episode; a kill still leaves the old file or the new one).

    Raises:
        WriteError: the file cannot be written (one sentence; the old file is kept).
    """
    target = Path(path)
    raw = data.encode("utf-8") if isinstance(data, str) else data
    tmp: str | None = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
        with os.fdopen(fd, "wb") as fh:
            fh.write(raw)
            fh.flush()
            if sync:
                os.fsync(fh.fileno())
        os.replace(tmp, target)
        tmp = None
    except OSError as exc:
        raise write_error(target, exc) from None
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)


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


_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')
_BRACKET = re.compile(r"[\[\]{}]")


def _depth_problem(text: str) -> str | None:
    """Why a JSON text is nested too deeply to read, or None (brackets outside strings)."""
    if text.count("[") + text.count("{") <= MAX_JSON_DEPTH:
        return None
    depth = 0
    for ch in _BRACKET.findall(_STRING.sub("", text)):
        depth += 1 if ch in "[{" else -1
        if depth > MAX_JSON_DEPTH:
            return f"nested more than {MAX_JSON_DEPTH} levels deep"
    return None


def parse_json(text: str, path: Path | str, where: str = "") -> object:
    """Parse one JSON text of ``path`` (``where``: its line), errors as one sentence."""
    deep = _depth_problem(text)
    if deep is not None:
        raise InputFileError(path, where, f"not valid JSON ({deep})")
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputFileError(
            path, where or f"line {exc.lineno}", f"not valid JSON ({exc.msg})"
        ) from None
    except RecursionError:
        raise InputFileError(path, where, "not valid JSON (nested too deeply)") from None


def read_json(path: Path | str) -> object:
    """Parse a JSON file, or raise :class:`InputFileError` saying where it is broken."""
    p = Path(path)
    return parse_json(read_text(p), p)


def load_json_model(model: type[M], path: Path | str) -> M:
    """Read one JSON file as one validated model."""
    return validate(model, read_json(path), path)


def iter_text_lines(path: Path | str, lenient_last: bool = False) -> Iterator[tuple[int, str]]:
    """A UTF-8 text file's non-blank lines: (line number, text).

    ``lenient_last``: a last line without its newline (cut off by a kill, maybe inside a
    character) is given as it is, undecodable bytes replaced, for the reader to judge.

    Raises:
        InputFileError: the file is missing or unreadable, or a line is not UTF-8.
    """
    p = Path(path)
    try:
        fh = p.open("rb")
    except FileNotFoundError:
        raise InputFileError(p, "", "no such file") from None
    except OSError as exc:
        raise InputFileError(p, "", f"cannot be read ({exc.__class__.__name__})") from None
    with fh:
        for lineno, raw in enumerate(fh, start=1):
            try:
                line = raw.decode("utf-8")
            except UnicodeDecodeError as exc:
                if lenient_last and not raw.endswith(b"\n"):
                    yield lineno, raw.decode("utf-8", errors="replace")
                    return
                reason = f"not UTF-8 text (byte 0x{raw[exc.start]:02x} at column {exc.start + 1})"
                raise InputFileError(p, f"line {lineno}", reason) from None
            if line.strip():
                yield lineno, line


def iter_json_lines(
    path: Path | str, on_torn: Callable[[int], None] | None = None
) -> Iterator[tuple[int, object]]:
    """Parse a JSONL file line by line: (line number, value); blank lines are skipped.

    ``on_torn``: a last line that is cut off (no newline, not valid JSON: a writer was
    killed mid-line) is left out and its number handed to ``on_torn`` instead of raising.
    """
    for lineno, line in iter_text_lines(path, lenient_last=on_torn is not None):
        try:
            yield lineno, parse_json(line, path, f"line {lineno}")
        except InputFileError:
            if on_torn is None or line.endswith("\n"):
                raise
            on_torn(lineno)


def iter_jsonl_models(
    model: type[M], path: Path | str, on_torn: Callable[[int], None] | None = None
) -> Iterator[M]:
    """Read a JSONL file line by line as validated models (blank lines are skipped).

    ``on_torn``: see :func:`iter_json_lines` (a cut-off last line is left out).
    """
    for lineno, data in iter_json_lines(path, on_torn):
        yield validate(model, data, path, prefix=f"line {lineno}")


_TOLD: set[tuple[str, int]] = set()
"""The cut-off lines already told of in this process (a report reads a file twice)."""


def torn_notice(path: Path | str) -> Callable[[int], None]:
    """An ``on_torn`` that says in one line on stderr that a cut-off last line is left out.

    Once per file and line in a process.
    """
    import sys

    def notice(lineno: int) -> None:
        told = (str(Path(path).resolve()), lineno)
        if told in _TOLD:
            return
        _TOLD.add(told)
        print(
            f"note: {path}: line {lineno} is cut off (the run was stopped mid-write); "
            "read without it (--resume repairs the file)",
            file=sys.stderr,
        )

    return notice
