"""Where the engine's time goes: a cProfile run split into the parts the targets name.

A part is a set of source files; its time is the cumulative time of every call that
enters one of its files from outside them (so the helpers a part calls count in it, and a
part calling itself is not counted twice). The parts are disjoint in practice: perception
does not score, scoring does not log. What is left is the engine itself, the skills,
SimPy and the agents.
"""

from __future__ import annotations

import cProfile
import pstats
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeAlias

PARTS: dict[str, tuple[str, ...]] = {
    "perception": ("cpartnr/sim/perception.py",),
    "evaluation": (
        "cpartnr/tasks/evaluation.py",
        "cpartnr/tasks/propositions.py",
        "cpartnr/tasks/constraints.py",
    ),
    "event_log": ("cpartnr/sim/events.py",),
}
"""Part name -> the files (path suffixes) whose entries it counts."""

FuncKey = tuple[str, int, str]
Timing: TypeAlias = tuple[int, int, float, float]
"""pstats' figures of a function or a call edge: calls, primitive calls, own and cumulative s."""
Entry: TypeAlias = tuple[int, int, float, float, dict[FuncKey, Timing]]
"""One function's row of ``pstats.Stats.stats``: its :data:`Timing` and its callers'."""


@dataclass(frozen=True)
class Breakdown:
    """Seconds per part of one profiled run, its total, and its costliest functions."""

    total_s: float
    parts_s: dict[str, float]
    top: list[tuple[str, float]]

    @property
    def rest_s(self) -> float:
        """Time outside the named parts (engine, skills, SimPy, agents)."""
        return max(0.0, self.total_s - sum(self.parts_s.values()))

    def shares(self) -> dict[str, float]:
        """Each part's share of the total, ``rest`` included (sums to 1)."""
        total = self.total_s or 1.0
        out = {name: t / total for name, t in self.parts_s.items()}
        out["rest"] = self.rest_s / total
        return out


def profile(fn: Callable[[], object], top: int = 8) -> Breakdown:
    """Run ``fn`` under cProfile and split its time into :data:`PARTS`."""
    profiler = cProfile.Profile()
    profiler.enable()
    try:
        fn()
    finally:
        profiler.disable()
    stats = pstats.Stats(profiler)
    table: dict[FuncKey, Entry] = stats.stats  # type: ignore[attr-defined]
    total = float(stats.total_tt)  # type: ignore[attr-defined]
    parts = {name: _entered(table, files) for name, files in PARTS.items()}
    return Breakdown(total, parts, _costliest(table, top))


def _in(key: FuncKey, files: tuple[str, ...]) -> bool:
    return key[0].replace("\\", "/").endswith(files)


def _entered(table: dict[FuncKey, Entry], files: tuple[str, ...]) -> float:
    """Cumulative seconds of calls into ``files`` from callers outside them."""
    seconds = 0.0
    for key, (_cc, _nc, _tt, _ct, callers) in table.items():
        if not _in(key, files):
            continue
        for caller, edge in callers.items():
            if not _in(caller, files):
                seconds += float(edge[3])
    return seconds


def _costliest(table: dict[FuncKey, Entry], top: int) -> list[tuple[str, float]]:
    """The functions with the most own time: ``file:line(name)`` and seconds."""
    rows = sorted(table.items(), key=lambda item: item[1][2], reverse=True)[:top]
    return [(f"{_short(k[0])}:{k[1]}({k[2]})", float(v[2])) for k, v in rows]


def _short(path: str) -> str:
    path = path.replace("\\", "/")
    if "site-packages/" in path:
        return path.rsplit("site-packages/", 1)[1]
    if "/cpartnr/" in path:
        return "cpartnr/" + path.rsplit("/cpartnr/", 1)[1]
    return path
