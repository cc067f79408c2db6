"""The benchmarks by name, run and written to bench.json."""

from __future__ import annotations

import importlib
import json
from collections.abc import Callable
from pathlib import Path

from cpartnr.bench.core import Figure, machine
from cpartnr.errors import UnknownNameError

BENCHMARKS: dict[str, str] = {
    "sweep": "cpartnr.bench.sweep",
    "decision": "cpartnr.bench.decision",
    "llm-pipeline": "cpartnr.bench.llm_pipeline",
    "llm-history": "cpartnr.bench.llm_history",
    "embedded-llm": "cpartnr.bench.embedded",
    "oracle": "cpartnr.bench.oracle",
    "memory": "cpartnr.bench.memory",
    "startup": "cpartnr.bench.startup",
    "ray-sweep": "cpartnr.bench.ray_sweep",
    "prompt-context": "cpartnr.bench.prompt_context",
    "people": "cpartnr.bench.people",
}
"""Name -> module with ``run(quick: bool) -> list[Figure]`` (imported only when run)."""


def resolve(names: list[str]) -> list[str]:
    """The benchmarks to run, in the canonical order; all when none are named."""
    unknown = [n for n in names if n not in BENCHMARKS]
    if unknown:
        raise UnknownNameError(f"unknown benchmark {unknown[0]!r}; known: {', '.join(BENCHMARKS)}")
    return [n for n in BENCHMARKS if not names or n in names]


def run_benchmarks(
    names: list[str], quick: bool, on_figures: Callable[[str, list[Figure]], None] | None = None
) -> dict[str, object]:
    """Run the named benchmarks; returns the bench.json document."""
    figures: list[Figure] = []
    for name in resolve(names):
        module = importlib.import_module(BENCHMARKS[name])
        got: list[Figure] = module.run(quick)
        figures.extend(got)
        if on_figures is not None:
            on_figures(name, got)
    return {"machine": machine(), "quick": quick, "figures": [f.as_dict() for f in figures]}


def write(doc: dict[str, object], path: Path) -> None:
    """Write bench.json (pretty, stable key order)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=2, sort_keys=True) + "\n", encoding="utf-8")
