"""The committed figures: bench/results.json is a full run, and README.md's table shows it."""

from __future__ import annotations

import json
from pathlib import Path

from cpartnr.bench.suite import BENCHMARKS
from cpartnr.bench.table import markdown, section_table

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "bench" / "results.json"


def test_results_are_a_full_run_on_a_recorded_machine() -> None:
    doc = json.loads(RESULTS.read_text(encoding="utf-8"))
    assert doc["quick"] is False
    assert doc["machine"]["cpu"] and doc["machine"]["cores"] >= 1
    assert {f["bench"] for f in doc["figures"]} == set(BENCHMARKS)
    targeted = {(f["bench"], f["name"]) for f in doc["figures"] if f["target"] is not None}
    assert targeted >= {
        ("sweep", "wall_2_workers"),
        ("decision", "overhead_median"),
        ("llm-pipeline", "efficiency_C64"),
        ("embedded-llm", "peak_rss"),
        ("oracle", "solve_median"),
        ("oracle", "whole_split_extrapolated"),
        ("memory", "peak_rss_growth"),
        ("startup", "help_wall"),
    }


def test_readme_table_matches_the_results() -> None:
    doc = json.loads(RESULTS.read_text(encoding="utf-8"))
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert section_table(readme) == markdown(doc)


def test_table_marks_missed_targets() -> None:
    figure = {
        "bench": "b", "name": "n", "unit": "s", "median": 2.0, "min": 1.0, "max": 3.0,
        "repeats": 3, "target": {"text": "<= 1 s"}, "ratio": 2.0, "met": False,
    }  # fmt: skip
    doc = {"machine": {"cpu": "X", "cores": 2, "python": "3.11"}, "figures": [figure]}
    table = markdown(doc)
    assert "| b | n | 2 s | 1 - 3 | 3 | <= 1 s | 2.00 **missed** |" in table
    assert table.startswith("Measured on X (2 cores")
