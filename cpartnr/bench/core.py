"""The benchmark framework: repeated measurements, targets, machine facts, bench.json.

A benchmark is a function ``(quick: bool) -> list[Figure]``; each figure is the median of
several repeats after a warm-up, with min and max, and its ratio to the target of
targets.md (a ratio <= 1 meets a "<=" target, >= 1 a ">=" target). Benchmarks are
measurements, never tests: the test suite only checks that ``--quick`` runs and reports.
"""

from __future__ import annotations

import os
import platform
import statistics
import subprocess
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Literal


@dataclass(frozen=True)
class Target:
    """A target of targets.md: ``value <= limit`` (kind "max") or ``value >= limit`` ("min")."""

    limit: float
    kind: Literal["max", "min"]
    text: str

    def ratio(self, value: float) -> float:
        """The value over the limit: a "max" target is met at <= 1, a "min" target at >= 1."""
        return value / self.limit if self.limit else float("inf")

    def met(self, value: float) -> bool:
        """Whether the value meets the target."""
        return value <= self.limit if self.kind == "max" else value >= self.limit


@dataclass
class Figure:
    """One measured figure: median, min and max over repeats, and its target if any."""

    bench: str
    name: str
    unit: str
    median: float
    min: float
    max: float
    repeats: int
    target: Target | None = None
    details: dict[str, float | int | str] = field(default_factory=dict)

    @property
    def ratio(self) -> float | None:
        """The ratio to the target (None without one)."""
        return None if self.target is None else self.target.ratio(self.median)

    def as_dict(self) -> dict[str, object]:
        """A JSON-ready dict (with the target's verdict)."""
        out = asdict(self)
        out["ratio"] = self.ratio
        out["met"] = None if self.target is None else self.target.met(self.median)
        return out


def summarize(
    bench: str,
    name: str,
    unit: str,
    samples: Sequence[float],
    target: Target | None = None,
    details: Mapping[str, float | int | str] | None = None,
) -> Figure:
    """A figure from repeated samples (``details``: what else it is worth knowing)."""
    if not samples:
        raise ValueError(f"{bench}/{name}: no samples")
    return Figure(
        bench,
        name,
        unit,
        statistics.median(samples),
        min(samples),
        max(samples),
        len(samples),
        target,
        dict(details or {}),
    )


def percentile(values: Sequence[float], q: float) -> float:
    """The ``q``-th percentile (0-100) of ``values``, by linear interpolation."""
    if not values:
        raise ValueError("percentile of no values")
    ordered = sorted(values)
    rank = (len(ordered) - 1) * q / 100.0
    low = int(rank)
    high = min(low + 1, len(ordered) - 1)
    return ordered[low] + (ordered[high] - ordered[low]) * (rank - low)


def repeat(fn: Callable[[], float], repeats: int, warmup: int = 1) -> list[float]:
    """Call ``fn`` (which returns its own measurement) ``warmup`` times, then ``repeats`` times."""
    for _ in range(warmup):
        fn()
    return [fn() for _ in range(repeats)]


def timed(fn: Callable[[], object]) -> Callable[[], float]:
    """Wrap ``fn`` so that calling it returns its wall time in seconds."""

    def run() -> float:
        start = time.perf_counter()
        fn()
        return time.perf_counter() - start

    return run


def machine() -> dict[str, object]:
    """What the figures were measured on: CPU model, cores, memory, Python, git commit."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    mem_gib: float | None = None
    try:
        import psutil

        mem_gib = round(psutil.virtual_memory().total / 2**30, 1)
    except ImportError:
        pass
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "memory_gib": mem_gib,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "git_commit": _git_commit(),
        "date": time.strftime("%Y-%m-%d", time.gmtime()),
    }


def _git_commit() -> str | None:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None
