"""Parameter grids: one sweep per combination of channel and simulator options.

A grid is a set of axes, each a :class:`~cpartnr.sim.config.SimConfig` field with a list
of values (``range: 3, 7, 15``; ``loss_probability: 0, 0.3``). :func:`expand` takes their
cartesian product, in the order the axes were given; each combination is a :class:`Cell`
and runs as an ordinary run directory named after its values,
``ROOT/range=3,loss_probability=0.3/``, with every condition of the base sweep. The root
holds ``grid.json`` (the axes, the cells, the base configuration), which the grid report
reads. :func:`run_grid` skips a cell whose results are complete and resumes one that is
not, so a killed grid is finished by running the same command again.
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TypedDict

from pydantic import ValidationError

from cpartnr.errors import CpartnrError
from cpartnr.runner.lock import RunLock
from cpartnr.runner.merge import result_lines
from cpartnr.runner.rundir import RUN_FILE, write_atomic
from cpartnr.runner.sweep import Progress, SweepRequest, SweepStats, select_episodes, sweep
from cpartnr.sim.config import SimConfig

GRID_FILE = "grid.json"
NOT_AXES = ("condition", "full_observability", "quirks")
LLM_AXES = ("context", "list_states")
"""LLMOptions fields a grid sweeps when its agents are LLM agents (docs/llm.md)."""
"""SimConfig fields a grid cannot sweep: conditions run inside every cell; full
observability is not a run option; a quirk set is itself a comma-separated list."""


class AxisDocument(TypedDict):
    """An axis as ``grid.json`` holds it."""

    field: str
    values: list[object]


class CellDocument(TypedDict):
    """A cell as ``grid.json`` holds it."""

    name: str
    values: dict[str, object]


class GridDocument(TypedDict):
    """``grid.json``: the axes, the cells, and the base sweep's configuration."""

    axes: list[AxisDocument]
    cells: list[CellDocument]
    base: dict[str, object]


@dataclass(frozen=True)
class Axis:
    """One swept option and its values (validated, in the given order)."""

    field: str
    values: tuple[object, ...]


@dataclass(frozen=True)
class Cell:
    """One combination of axis values."""

    values: tuple[tuple[str, object], ...]

    @property
    def name(self) -> str:
        """The cell's directory name: ``range=3,loss_probability=0.3``."""
        return ",".join(f"{k}={format_value(v)}" for k, v in self.values)

    def as_dict(self) -> dict[str, object]:
        """The values by field."""
        return dict(self.values)


def format_value(value: object) -> str:
    """A value as a cell name shows it (``3.0`` -> ``3``, ``True`` -> ``true``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        text = repr(value)
        return text[:-2] if text.endswith(".0") else text
    if value is None:
        return "none"
    if isinstance(value, list | tuple):  # channel_option: its key=value items
        return "+".join(map(str, value))
    return str(value)


def axis_fields() -> list[str]:
    """The options a grid can sweep: every SimConfig field but :data:`NOT_AXES`."""
    return [f for f in SimConfig.flat_fields() if f not in NOT_AXES]


def parse_axis(name: str, text: str) -> Axis:
    """An axis from its comma-separated values (``"3,7,15"``), each validated.

    Raises:
        CpartnrError: an unknown option, an empty list, a repeated or an invalid value.
    """
    flag = "--" + name.replace("_", "-")
    if name not in axis_fields() and name not in LLM_AXES:
        raise CpartnrError(f"{flag}: not an option a grid can sweep")
    tokens = [t.strip() for t in text.split(",")]
    if not tokens or any(not t for t in tokens):
        raise CpartnrError(f"{flag}: {text!r} is not a comma-separated list of values")
    values: list[object] = []
    for token in tokens:
        raw: object = None if token.lower() == "none" else token
        try:
            values.append(_validated(name, raw))
        except ValidationError as exc:
            reason = exc.errors(include_url=False)[0]["msg"]
            raise CpartnrError(f"{flag}: {token!r}: {reason}") from None
    if len(set(map(format_value, values))) != len(values):
        raise CpartnrError(f"{flag}: {text!r} repeats a value")
    return Axis(name, tuple(values))


def _validated(name: str, raw: object) -> object:
    if name in LLM_AXES:
        from cpartnr.llm.options import LLMOptions

        value: object = getattr(LLMOptions.model_validate({name: raw}), name)
        return value
    # Alone, an axis value is checked for itself (a channel's options, by their syntax: the
    # channel is the cell's); every cell is checked whole before it runs.
    checked = SimConfig.model_validate({name: raw}, context={"axis": True})
    return checked.value(name)


def expand(axes: Sequence[Axis]) -> list[Cell]:
    """The cartesian product of the axes (the last axis varies fastest).

    Raises:
        CpartnrError: no axis, or one option given twice.
    """
    if not axes:
        raise CpartnrError("a grid needs at least one axis (e.g. --range 3,7,15)")
    names = [a.field for a in axes]
    if len(set(names)) != len(names):
        raise CpartnrError("a grid option is given twice")
    combos = itertools.product(*(a.values for a in axes))
    return [Cell(tuple(zip(names, combo, strict=True))) for combo in combos]


def cell_request(base: SweepRequest, cell: Cell) -> SweepRequest:
    """The base sweep with the cell's values (validated as a new SimConfig).

    Raises:
        CpartnrError: an LLM axis in a grid without LLM agents, or a cell whose values do
            not go together (a channel option its channel does not take).
    """
    own = cell.as_dict()
    llm = {k: own.pop(k) for k in LLM_AXES if k in own}
    updated = base.llm
    if llm:
        if updated is None:
            raise CpartnrError(f"--{next(iter(llm))}: an LLM option; the grid needs --agents llm")
        updated = updated.model_copy(update=llm)
    values = {**base.sim.model_dump(), **own}
    try:
        return replace(base, sim=SimConfig(**values), llm=updated)
    except ValidationError as exc:
        reason = str(exc.errors(include_url=False)[0]["msg"]).removeprefix("Value error, ")
        raise CpartnrError(f"grid cell {cell.name}: {reason}") from None


@dataclass(frozen=True)
class CellOutcome:
    """What happened to one cell: skipped (complete before), or its sweep's stats."""

    cell: Cell
    path: Path
    stats: SweepStats | None


@dataclass
class GridOutcome:
    """A finished grid call."""

    root: Path
    cells: list[CellOutcome] = field(default_factory=list)

    @property
    def skipped(self) -> int:
        """Cells that were complete before."""
        return sum(c.stats is None for c in self.cells)


def grid_document(axes: Sequence[Axis], cells: Sequence[Cell], base: SweepRequest) -> GridDocument:
    """The content of ``grid.json``."""
    return {
        "axes": [{"field": a.field, "values": [json_value(v) for v in a.values]} for a in axes],
        "cells": [
            {"name": c.name, "values": {k: json_value(v) for k, v in c.values}} for c in cells
        ],
        "base": {**base.config()},
    }


def json_value(value: object) -> object:
    """A value as JSON holds it (infinite floats as ``"inf"``)."""
    if isinstance(value, float) and math.isinf(value):
        return format_value(value)
    return value


def read_grid(root: Path | str) -> dict[str, object]:
    """A grid root's ``grid.json``.

    Raises:
        CpartnrError: no grid.json, or not a grid document.
    """
    path = Path(root) / GRID_FILE
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        raise CpartnrError(f"{path} cannot be read as a grid (run cpartnr grid first)") from None
    if not isinstance(data, dict) or not isinstance(data.get("cells"), list):
        raise CpartnrError(f"{path} is not a grid document")
    document: dict[str, object] = data
    return document


def cell_complete(path: Path, keys: Sequence[tuple[str, str, str]]) -> bool:
    """Whether a cell's run directory holds an ``ok`` line for every key."""
    if not (path / RUN_FILE).is_file():
        return False
    ok = {
        (str(r["episode_id"]), str(r["condition"]), str(r["agents"]))
        for r in result_lines(path)
        if r.get("status") == "ok"
    }
    return all(k in ok for k in keys)


def planned_keys(base: SweepRequest) -> list[tuple[str, str, str]]:
    """Every (episode, condition, agents) a cell of this base sweep must finish."""
    from cpartnr.tasks.dataset import load_dataset

    episodes = select_episodes(
        load_dataset(base.split).episodes, base.limit, base.episode_ids, base.categories
    )
    return [(e.episode_id, c, base.label) for e in episodes for c in base.conditions]


def run_grid(
    axes: Sequence[Axis],
    base: SweepRequest,
    root: Path | str,
    *,
    command: Sequence[str] = (),
    progress: Callable[[Cell], Progress] | None = None,
    on_cell: Callable[[CellOutcome], None] | None = None,
) -> GridOutcome:
    """Run (or finish) every cell of the grid under ``root``.

    Args:
        axes: the swept options.
        base: the sweep every cell runs, with the options that do not vary.
        root: the grid's folder (one run directory per cell).
        command: the command line, for each cell's run.json.
        progress: a progress display per cell.
        on_cell: called as each cell is done (or skipped).

    Raises:
        RunLockedError: another process is running this grid.
    """
    cells = expand(axes)
    for cell in cells:
        cell_request(base, cell)  # an impossible combination is refused before any runs
    top = Path(root)
    outcome = GridOutcome(top)
    with RunLock(top):
        document = json.dumps(grid_document(axes, cells, base), indent=2) + "\n"
        write_atomic(top / GRID_FILE, document)
        keys = planned_keys(base)
        for cell in cells:
            path = top / cell.name
            done: SweepStats | None = None
            if not cell_complete(path, keys):
                shown = progress(cell) if progress is not None else None
                resume = (path / RUN_FILE).is_file()
                request = cell_request(base, cell)
                done = sweep(request, path, resume=resume, command=command, progress=shown).stats
            item = CellOutcome(cell, path, done)
            outcome.cells.append(item)
            if on_cell is not None:
                on_cell(item)
    return outcome
