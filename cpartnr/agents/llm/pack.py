"""A prompt pack's manifest, ``pack.toml``: its name, short texts, tool descriptions, hints.

A pack is one folder (docs/llm.md, "Prompt packs"): the text templates (``system.txt``,
``task.txt``, ...) and ``pack.toml``, whose form :class:`PackManifest` gives and
``prompts/pack.schema.json`` states as a JSON Schema (:func:`manifest_schema` writes it).
The built-in pack is ``prompts/``; ``cpartnr prompts import-partnr`` writes one from a
checkout of the original.
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from collections.abc import Mapping
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from cpartnr.errors import InputFileError

SCHEMA_FILE = "pack.schema.json"
REQUIRED_TEXTS = (
    "constrained_parse_error",
    "history_omitted",
    "message_choice",
    "react_cue",
    "tool_line",
)


class Generation(BaseModel):
    """The generation settings a pack asks for (a run's own option wins).

    Attributes:
        max_tokens: the completion budget of one call (the original's is 250); None:
            the run's ``max_tokens``.
        temperature: the sampling temperature (the original's is 0.0); None: the run's.
        trim_end: the raw prompt of the completions endpoint ends without white space
            (the built-in layout); false keeps what the templates end with (the
            original's ends with its assistant header and two newlines).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    max_tokens: int | None = Field(default=None, ge=1)
    temperature: float | None = Field(default=None, ge=0.0, le=2.0)
    trim_end: bool = True


class Hint(BaseModel):
    """A named hint: sentences added to some tools' descriptions when the hint is on.

    Attributes:
        about: what the hint tells the agent, for ``--help`` and the docs.
        tools: tool name -> the sentence added (after a space) to its description.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    about: str
    tools: dict[str, str]


class PackManifest(BaseModel):
    """``pack.toml``.

    Attributes:
        name: the pack's name (run.json records it with the pack's hash).
        about: one line on the pack.
        source: where the pack came from (an imported pack: the checkout and its commit).
        generation: generation settings.
        texts: the short texts: ``tool_line`` (``$name $description $usage``),
            ``constrained_parse_error``, ``history_omitted`` (``$count``),
            ``message_choice``, ``react_cue``.
        tools: tool name -> description (a tool not named here keeps its skill record's).
        hints: hint name -> :class:`Hint`; every hint is off unless ``--prompt-hints``
            names it.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(pattern=r"^[A-Za-z0-9_.~+-]+$")
    about: str = ""
    source: str = ""
    generation: Generation = Generation()
    texts: dict[str, str]
    tools: dict[str, str] = Field(default_factory=dict)
    hints: dict[str, Hint] = Field(default_factory=dict)


def manifest_schema() -> dict[str, object]:
    """The JSON Schema of ``pack.toml`` (as parsed from TOML), with the required texts."""
    schema = PackManifest.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "cpartnr prompt pack (pack.toml)"
    schema["properties"]["texts"]["required"] = list(REQUIRED_TEXTS)
    return schema


def schema_text() -> str:
    """:func:`manifest_schema` as the text of ``prompts/pack.schema.json``."""
    return json.dumps(manifest_schema(), indent=2, sort_keys=True) + "\n"


def read_text(path: Path) -> str:
    """A template file's text, exactly, less the one newline that ends the file."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(path, "", f"cannot read the prompt file: {exc}") from None
    return text.removesuffix("\n")


def read_manifest(path: Path) -> PackManifest:
    """A pack's ``pack.toml``, validated, with every required text named."""
    try:
        data = tomllib.loads(read_text(path))
    except tomllib.TOMLDecodeError as exc:
        raise InputFileError(path, "", f"not valid TOML: {exc}") from None
    try:
        manifest = PackManifest.model_validate(data)
    except ValidationError as exc:
        err = exc.errors(include_url=False)[0]
        where = ".".join(str(p) for p in err["loc"])
        raise InputFileError(path, where, str(err["msg"])) from None
    for name in REQUIRED_TEXTS:
        if name not in manifest.texts:
            raise InputFileError(path, f"texts.{name}", "is missing")
    return manifest


def pack_hash(content: Mapping[str, object]) -> str:
    """The SHA-256 of a pack's content as canonical JSON (the first 16 hex digits)."""
    text = json.dumps(content, sort_keys=True, ensure_ascii=False, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]
