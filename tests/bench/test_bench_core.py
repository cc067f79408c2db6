"""The benchmark framework: statistics, targets, the suite's names, bench.json, the CLI."""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st
from typer.testing import CliRunner

from cpartnr.bench.core import Figure, Target, machine, percentile, repeat, summarize
from cpartnr.bench.suite import BENCHMARKS, resolve, write
from cpartnr.cli.main import app
from cpartnr.errors import UnknownNameError

floats = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)


@given(st.lists(floats, min_size=1, max_size=50))
def test_percentile_bounds_and_median(values: list[float]) -> None:
    assert percentile(values, 0) == min(values)
    assert percentile(values, 100) == max(values)
    assert percentile(values, 50) == pytest.approx(statistics.median(values), abs=1e-6)
    assert min(values) <= percentile(values, 99) <= max(values)


def test_percentile_interpolates() -> None:
    assert percentile([0.0, 10.0], 25) == 2.5
    assert percentile([1.0, 2.0, 3.0, 4.0, 5.0], 90) == pytest.approx(4.6)
    with pytest.raises(ValueError):
        percentile([], 50)


def test_target_ratio_and_verdict() -> None:
    at_most = Target(100.0, "max", "<= 100")
    assert at_most.ratio(50.0) == 0.5
    assert at_most.met(100.0) and not at_most.met(100.1)
    at_least = Target(0.9, "min", ">= 0.9")
    assert at_least.met(0.95) and not at_least.met(0.5)
    assert at_least.ratio(0.45) == pytest.approx(0.5)


def test_summarize_and_json_form() -> None:
    fig = summarize("b", "n", "s", [3.0, 1.0, 2.0], Target(2.5, "max", "t"), {"k": 1})
    assert (fig.median, fig.min, fig.max, fig.repeats) == (2.0, 1.0, 3.0, 3)
    doc = fig.as_dict()
    assert doc["ratio"] == pytest.approx(0.8) and doc["met"] is True
    assert doc["details"] == {"k": 1}
    untargeted = summarize("b", "n", "s", [1.0]).as_dict()
    assert untargeted["ratio"] is None and untargeted["met"] is None
    with pytest.raises(ValueError):
        summarize("b", "n", "s", [])


def test_repeat_warms_up_then_measures() -> None:
    calls: list[int] = []

    def fn() -> float:
        calls.append(1)
        return float(len(calls))

    assert repeat(fn, repeats=3, warmup=2) == [3.0, 4.0, 5.0]


def test_resolve_keeps_the_canonical_order() -> None:
    assert resolve([]) == list(BENCHMARKS)
    assert resolve(["startup", "sweep"]) == ["sweep", "startup"]
    with pytest.raises(UnknownNameError, match="unknown benchmark 'nope'"):
        resolve(["nope"])


def test_unknown_benchmark_is_a_one_line_error(tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    cmd = [sys.executable, "-m", "cpartnr", "bench", "startup", "nope", "--json", str(out)]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=60, check=False)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        "error: unknown benchmark 'nope'; known: " + ", ".join(BENCHMARKS)
    ]
    assert not out.exists()


def test_bench_help_lists_the_benchmarks() -> None:
    result = CliRunner().invoke(app, ["bench", "--help"])
    assert result.exit_code == 0
    assert "--quick" in result.output
    from cpartnr.bench.suite import BENCHMARKS

    words = " ".join(result.output.replace("│", " ").split())
    missing = [name for name in BENCHMARKS if f" {name}," not in words and f" {name} " not in words]
    assert not missing, f"bench --help does not name {missing}"


def test_write_is_stable_json(tmp_path: Path) -> None:
    fig: Figure = summarize("b", "n", "s", [1.0])
    facts = machine()
    assert facts["cores"] and facts["cpu"]
    doc: dict[str, object] = {"machine": facts, "quick": True, "figures": [fig.as_dict()]}
    path = tmp_path / "deep" / "bench.json"
    write(doc, path)
    text = path.read_text(encoding="utf-8")
    assert json.loads(text)["figures"][0]["name"] == "n"
    assert text.endswith("\n") and text == json.dumps(doc, indent=2, sort_keys=True) + "\n"
