"""A study's plan: the researcher's texts, the counterbalanced order, each participant's trials.

The texts (instructions, questionnaire, thank-you page) come from a TOML file the
researcher edits (``questionnaire.toml`` beside this module is the default). The order
of the conditions is row ``r`` of a balanced Latin square (:func:`latin_square`) keyed by
the participant's id (:func:`latin_row`); episode ``k`` is played under the ``k``-th
condition of that order, cycling. :class:`Plan` is what ``study.json`` holds.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import time
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING

from cpartnr.errors import InputFileError
from cpartnr.protocol.conditions import Condition, as_condition
from cpartnr.web.session import new_token

if TYPE_CHECKING:
    from cpartnr.jsontypes import JSONArray, JSONLike, JSONLikeObject, JSONObject, JSONValue

DEFAULT_TEXTS = Path(__file__).resolve().parent / "questionnaire.toml"
ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,63}")
"""A participant's id or a questionnaire item's: a plain name (it names files and URLs)."""


@dataclass(frozen=True)
class Item:
    """One question: a Likert item (``points`` from ``low`` to ``high``) or free text."""

    id: str
    text: str
    kind: str = "likert"
    points: int = 7
    low: str = ""
    high: str = ""
    required: bool = True


@dataclass(frozen=True)
class StudyTexts:
    """What the researcher writes: instructions, the questionnaire, the thank-you page."""

    instructions_title: str
    instructions: str
    practice_intro: str
    title: str
    intro: str
    items: tuple[Item, ...]
    thanks: str

    @classmethod
    def load(cls, path: Path | None = None) -> StudyTexts:
        """Read a questionnaire file (TOML; docs/people.md shows its shape).

        Raises:
            InputFileError: the file is unreadable, not TOML, or an item is malformed.
        """
        p = path or DEFAULT_TEXTS
        try:
            data = tomllib.loads(p.read_text(encoding="utf-8"))
        except OSError as exc:
            raise InputFileError(p, "", f"cannot be read ({exc.strerror})") from None
        except tomllib.TOMLDecodeError as exc:
            raise InputFileError(p, "", f"not valid TOML ({exc})") from None
        q = data.get("questionnaire", {})
        raw_items = q.get("items", [])
        if not isinstance(raw_items, list) or not raw_items:
            raise InputFileError(p, "questionnaire.items", "needs at least one item")
        items = []
        seen: set[str] = set()
        for i, raw in enumerate(raw_items):
            where = f"questionnaire.items.{i}"
            if not isinstance(raw, dict) or not isinstance(raw.get("text"), str):
                raise InputFileError(p, where, "needs a text")
            item_id = str(raw.get("id", ""))
            if not ID.fullmatch(item_id) or item_id in seen:
                raise InputFileError(p, f"{where}.id", "must be a new name of letters and digits")
            seen.add(item_id)
            kind = raw.get("kind", "likert")
            if kind not in ("likert", "text"):
                raise InputFileError(p, f"{where}.kind", "must be 'likert' or 'text'")
            points = raw.get("points", 7)
            if not isinstance(points, int) or not 2 <= points <= 11:
                raise InputFileError(p, f"{where}.points", "must be a whole number from 2 to 11")
            items.append(
                Item(
                    item_id,
                    raw["text"],
                    kind,
                    points,
                    str(raw.get("low", "")),
                    str(raw.get("high", "")),
                    bool(raw.get("required", kind == "likert")),
                )
            )
        ins = data.get("instructions", {})
        return cls(
            instructions_title=str(ins.get("title", "Instructions")),
            instructions=str(ins.get("text", "")),
            practice_intro=str(ins.get("practice", "")),
            title=str(q.get("title", "A few questions")),
            intro=str(q.get("intro", "")),
            items=tuple(items),
            thanks=str(data.get("thanks", {}).get("text", "Thank you for taking part.")),
        )

    def screen(self) -> dict[str, JSONLike]:
        """The questionnaire screen."""
        return {
            "screen": "questionnaire",
            "title": self.title,
            "intro": self.intro,
            "items": [item.__dict__ for item in self.items],
        }

    def check(self, answers: JSONValue) -> JSONObject | None:
        """The answers cleaned (strings capped), or None when a required one is missing."""
        if not isinstance(answers, dict):
            return None
        out: JSONObject = {}
        for item in self.items:
            value = answers.get(item.id)
            if item.kind == "likert":
                fits = isinstance(value, int) and not isinstance(value, bool)
                value = (
                    value if isinstance(value, int) and fits and 1 <= value <= item.points else None
                )
            else:
                value = str(value or "")[:4000]
            if item.required and value in (None, ""):
                return None
            out[item.id] = value
        return out


def latin_square(n: int) -> list[list[int]]:
    """A balanced Latin square (Williams): each condition follows each other equally often.

    ``n`` rows for an even ``n``; for an odd one the ``n`` rows and their mirror images.
    """
    first = [0]
    low, high = 1, n - 1
    while len(first) < n:
        first.append(low)
        low += 1
        if len(first) < n:
            first.append(high)
            high -= 1
    rows = [[(c + r) % n for c in first] for r in range(n)]
    if n % 2 == 1:
        rows += [list(reversed(row)) for row in rows]
    return rows


def latin_row(participant: str, rows: int) -> tuple[int, str]:
    """The row of a participant and how it was chosen.

    An id that ends in a number (``P07``) takes row ``(number - 1) mod rows``, so that
    consecutive participants cover the square; any other id takes a row from its SHA-256.
    """
    match = re.search(r"(\d+)$", participant)
    if match is not None:
        number = int(match.group(1))
        return (number - 1) % rows, f"number {number}"
    digest = int(hashlib.sha256(participant.encode("utf-8")).hexdigest()[:12], 16)
    return digest % rows, "sha256 of the id"


@dataclass(frozen=True)
class Trial:
    """One episode of the study under one condition (``index`` from 1)."""

    index: int
    episode_id: str
    condition: Condition


@dataclass
class Plan:
    """A participant's plan, as ``study.json`` holds it."""

    participant: str
    token: str
    split: str
    conditions: list[Condition]
    episodes: list[str]
    row: int
    keyed_by: str
    order: list[Condition]
    trials: list[Trial]
    practice: Trial | None
    created_at: str = ""
    robot: Mapping[str, object] = field(default_factory=dict)

    def to_json(self) -> JSONObject:
        """The JSON of ``study.json``."""
        data = dict(self.__dict__)
        data["trials"] = [t.__dict__ for t in self.trials]
        data["practice"] = None if self.practice is None else self.practice.__dict__
        data["latin_square"] = latin_square(len(self.conditions))
        return data

    @classmethod
    def from_json(cls, data: JSONObject) -> Plan:
        """Read ``study.json`` back.

        Raises:
            KeyError: a field is missing.
            TypeError: a field is unknown or of another type.
            ValueError: a condition is not one.
        """
        unknown = sorted(set(data) - {f.name for f in fields(cls)} - {"latin_square"})
        if unknown:
            raise TypeError(f"unexpected field {unknown[0]!r}")
        practice = data["practice"]
        return cls(
            participant=_text(data["participant"]),
            token=_text(data["token"]),
            split=_text(data["split"]),
            conditions=[as_condition(_text(c)) for c in _items(data["conditions"])],
            episodes=[_text(e) for e in _items(data["episodes"])],
            row=_whole(data["row"]),
            keyed_by=_text(data["keyed_by"]),
            order=[as_condition(_text(c)) for c in _items(data["order"])],
            trials=[_trial(t) for t in _items(data["trials"])],
            practice=None if practice is None else _trial(practice),
            created_at=_text(data.get("created_at", "")),
            robot=_object(data.get("robot", {})),
        )


def _text(value: JSONValue) -> str:
    if not isinstance(value, str):
        raise TypeError(f"{value!r} is not a string")
    return value


def _whole(value: JSONValue) -> int:
    if not isinstance(value, int) or isinstance(value, bool):
        raise TypeError(f"{value!r} is not a whole number")
    return value


def _items(value: JSONValue) -> JSONArray:
    if not isinstance(value, list):
        raise TypeError(f"{value!r} is not a list")
    return value


def _object(value: JSONValue) -> JSONObject:
    if not isinstance(value, dict):
        raise TypeError(f"{value!r} is not an object")
    return value


def _trial(value: JSONValue) -> Trial:
    """A trial of ``study.json``, its condition checked."""
    data = _object(value)
    return Trial(
        _whole(data["index"]), _text(data["episode_id"]), as_condition(_text(data["condition"]))
    )


def make_plan(
    participant: str,
    split: str,
    conditions: Sequence[Condition],
    episodes: Sequence[str],
    practice: str | None,
    robot: Mapping[str, object],
) -> Plan:
    """A new participant's plan: their row of the square, the trials, a new token."""
    square = latin_square(len(conditions))
    row, keyed_by = latin_row(participant, len(square))
    order = [conditions[c] for c in square[row]]
    trials = [
        Trial(k + 1, episode_id, order[k % len(order)]) for k, episode_id in enumerate(episodes)
    ]
    first = None if practice is None else Trial(0, practice, order[0])
    return Plan(
        participant=participant,
        token=new_token(),
        split=split,
        conditions=list(conditions),
        episodes=list(episodes),
        row=row,
        keyed_by=keyed_by,
        order=order,
        trials=trials,
        practice=first,
        created_at=now(),
        robot=robot,
    )


def now() -> str:
    """The local time, to the second, with its offset."""
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


def append_line(path: Path, record: JSONLikeObject) -> None:
    """Append one JSON line and make it durable."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("a", encoding="utf-8") as f:
        f.write(json.dumps(record, ensure_ascii=False) + "\n")
        f.flush()
        os.fsync(f.fileno())


def read_lines(path: Path) -> list[JSONObject]:
    """The JSON lines of a file (a torn last line is dropped)."""
    if not path.exists():
        return []
    out: list[JSONObject] = []
    for line in path.read_text(encoding="utf-8").split("\n"):
        try:
            value = json.loads(line)
        except ValueError:
            continue
        if isinstance(value, dict):
            out.append(value)
    return out
