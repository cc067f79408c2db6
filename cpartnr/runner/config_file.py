"""A ``--config FILE.toml`` read and checked: keys to fields, and the line of each key.

:func:`read_file` turns a file's tables into per-section values for the sections a command
takes (:mod:`cpartnr.runner.config`); an unknown table or key, or a switch written
``no_x = 3``, is one sentence naming the file, the line, the table and the key.
:func:`file_key_line` finds the line of a key whose value a model then refuses.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

from cpartnr.errors import CpartnrError

if TYPE_CHECKING:
    from cpartnr.runner.sections import Section

Tables = dict[str, dict[str, object]]
"""Per section (``run``, ``sim``...), field -> value."""


def read_file(path: Path, sections: Mapping[str, Section]) -> Tables:
    """A ``--config`` file's options per section (keys normalised to field names).

    A boolean option with a ``--x/--no-x`` flag may also be written ``no_x = true``.

    Raises:
        CpartnrError: the file cannot be read, or holds a key that is not an option here
            (one sentence naming the file, the line, the table and the key).
    """
    try:
        text = path.read_text(encoding="utf-8")
        data = tomllib.loads(text)
    except (OSError, UnicodeDecodeError) as exc:
        raise CpartnrError(f"--config: {path} cannot be read ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise CpartnrError(f"--config: {path} is not valid TOML ({exc})") from None
    except RecursionError:
        raise CpartnrError(f"--config: {path} is nested too deeply to be read") from None
    out: Tables = {}
    moved: list[tuple[str, str, str, object]] = []
    for key, table in data.items():
        if key not in KNOWN_SECTIONS or not isinstance(table, dict):
            where = _where(path, text, None, key)
            raise CpartnrError(
                f"{where}: unknown key {key!r}; use the tables {', '.join(KNOWN_SECTIONS)}"
            )
        section = sections.get(key)
        if section is None:
            continue
        names = section.fields()
        groups = section.groups()
        values: dict[str, object] = {}
        for raw, value in table.items():
            name = raw.replace("-", "_")
            if name in section.others:
                continue
            if name in groups and isinstance(value, dict):
                _read_group(path, text, key, raw, value, groups[name], names, values)
                continue
            if (key, name) in MOVED:
                moved.append((key, raw, MOVED[key, name], value))
                continue
            name = next((n for n in names if section.flag_name(n) == "--" + raw), name)
            negated = name.removeprefix("no_")
            if name not in names and negated in names and "/--no-" in section.flag(negated):
                if not isinstance(value, bool):
                    where = _where(path, text, key, raw)
                    raise CpartnrError(f"{where}: {key}.{raw}: must be true or false")
                name, value = negated, not value
            if name not in names:
                where = _where(path, text, key, raw)
                raise CpartnrError(f"{where}: unknown key {key}.{raw} (not an option here)")
            if name in values:
                where = _where(path, text, key, raw)
                raise CpartnrError(f"{where}: {key}.{raw} is given twice")
            values[name] = value
        out[key] = values
    for key, raw, target, value in moved:
        if target in sections:  # a command without that table does not use the option
            table_values = out.setdefault(target, {})
            if raw.replace("-", "_") in table_values:
                where = _where(path, text, key, raw)
                raise CpartnrError(f"{where}: {key}.{raw} is also set in [{target}]")
            table_values[raw.replace("-", "_")] = value
    return out


MOVED: dict[tuple[str, str], str] = {("sim", "list_states"): "llm"}
"""Keys that moved to another table, by (old table, key): the new table.

A file written for the old table still loads: the key is read as the new table's.
"""


def _read_group(
    path: Path,
    text: str,
    key: str,
    raw: str,
    table: Mapping[str, object],
    group: Mapping[str, str],
    names: list[str],
    values: dict[str, object],
) -> None:
    """The options of a group's table (``[sim.channel]``) into ``values``, by flat name."""
    for sub_raw, value in table.items():
        sub = sub_raw.replace("-", "_")
        flat = group.get(sub, sub if sub in group.values() else None)
        if flat is None or flat not in names:
            where = _where(path, text, f"{key}.{raw}", sub_raw)
            raise CpartnrError(f"{where}: unknown key {key}.{raw}.{sub_raw} (not an option here)")
        if flat in values:
            where = _where(path, text, f"{key}.{raw}", sub_raw)
            raise CpartnrError(f"{where}: {key}.{raw}.{sub_raw} is given twice")
        values[flat] = value


def _where(path: Path, text: str, table: str | None, key: str) -> str:
    """``FILE, line N`` of a key of a table (of a table header when ``table`` is None)."""
    line = key_line(text, table, key)
    return f"{path}, line {line}" if line is not None else str(path)


def key_line(text: str, table: str | None, key: str, aliases: tuple[str, ...] = ()) -> int | None:
    """The line (from 1) that sets ``key`` (or an alias) in ``[table]``; None if not found.

    ``table`` None: the line of the table header ``[key]`` (or of ``key = ...`` at the top).
    Dotted keys and inline tables are not followed (the file is then named without a line).
    """
    import re

    wanted = {key, *aliases}
    current: str | None = None
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        header = re.match(r"^\[\s*([^\]\s]+)\s*\]", stripped)
        if header:
            current = header.group(1).strip("\"'")
            if table is None and current == key:
                return number
            continue
        found = re.match(r"^(\"[^\"]*\"|'[^']*'|[A-Za-z0-9_-]+)\s*=", stripped)
        if found and current == table and found.group(1).strip("\"'") in wanted:
            return number
    return None


def file_key_line(file: Path, table: str, name: str, section: Section) -> str:
    """``FILE, line N`` of the key that set field ``name`` of ``[table]`` (any spelling)."""
    try:
        text = file.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return str(file)
    flag = section.flag_name(name)[2:] if name in section.field_infos() else name
    aliases = (name.replace("_", "-"), flag, "no_" + name, "no-" + name.replace("_", "-"))
    line = key_line(text, table, name, aliases)
    for part, fields in section.groups().items():  # or in a group's table ([sim.channel])
        for field, flat in fields.items():
            if line is None and flat == name:
                line = key_line(text, f"{table}.{part}", field, (*aliases, name))
    return f"{file}, line {line}" if line is not None else str(file)


KNOWN_SECTIONS = ("run", "sim", "llm", "oracle")
