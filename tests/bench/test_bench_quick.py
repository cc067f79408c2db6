"""``cpartnr bench --quick`` runs every benchmark and reports numbers (never a time check)."""

from __future__ import annotations

import json
import math
from pathlib import Path

from typer.testing import CliRunner

from cpartnr.bench.suite import BENCHMARKS
from cpartnr.cli.main import app


def test_quick_bench_runs_every_benchmark(tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    result = CliRunner().invoke(app, ["bench", "--quick", "--json", str(out)])
    assert result.exit_code == 0, result.output
    doc = json.loads(out.read_text(encoding="utf-8"))
    assert doc["quick"] is True
    assert doc["machine"]["cores"] >= 1 and doc["machine"]["cpu"]
    figures = doc["figures"]
    assert {f["bench"] for f in figures} == set(BENCHMARKS)
    for figure in figures:
        assert figure["repeats"] >= 1
        for key in ("median", "min", "max"):
            assert math.isfinite(figure[key]), figure
        assert figure["min"] <= figure["median"] <= figure["max"], figure
        if figure["target"] is not None:
            assert figure["ratio"] is not None and figure["met"] in (True, False)
    names = {(f["bench"], f["name"]) for f in figures}
    assert ("decision", "overhead_median") in names
    assert ("sweep", "wall_2_workers") in names
    for bench in BENCHMARKS:
        assert f"bench {bench}" in result.output
    # Quick mode's embedded run is one episode of at most 2 cycles per agent: each agent's
    # calls are its 2 and the capped third (SimConfig.capped).
    embedded = next(f for f in figures if f["name"] == "s_per_cycle")
    assert 1 <= embedded["details"]["calls"] <= 2 * 3, embedded["details"]
