"""docs/example.toml runs as its comments say, and each of its tables is checked."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "docs" / "example.toml"


def cpartnr(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, "-m", "cpartnr", *args],
        cwd=cwd, env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip


def test_the_example_config_runs_ablate_with_every_table(tmp_path: Path) -> None:
    done = cpartnr("ablate", "--config", str(EXAMPLE), "--limit", "2", "--no-report", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    run = tmp_path / "runs" / "example"
    meta = json.loads((run / "run.json").read_text())
    assert meta["config"]["sim"]["range"] == 7.0
    assert meta["options"]["run"]["workers"] == 2
    rows = [json.loads(x) for x in (run / "results.jsonl").read_text().splitlines()]
    assert len([r for r in rows if r["agents"] == "oracle"]) == 2  # [oracle] read, oracle on
    assert len(rows) == 2 * 5 + 2


def test_the_example_config_serves_run_play_and_oracle(tmp_path: Path) -> None:
    done = cpartnr(
        "run", "--config", str(EXAMPLE), "--limit", "1", "--out", "r", "--condition", "causal",
        cwd=tmp_path,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    done = cpartnr("oracle", "val", "--episode-id", "val_0000", "--config", str(EXAMPLE),
                   cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr


@pytest.mark.parametrize(
    ("old", "new", "needle"),
    [
        ('search = "lama-first"', 'search = "nonsense"', "line 44: oracle.search"),
        ("replay = true", "replay = true\nbogus_key = 1", "line 47: unknown key oracle.bogus_key"),
        ("no_oracle = false", "no_oracle = 3", "line 19: run.no_oracle: must be true or false"),
        ("temperature = 0.0", "temperature = -2", "line 36: llm.temperature"),
        ("latency = 0", "latency = -1", "line 26: sim.latency"),
        ("view_radius = 4.0", "view_radius = -1", "line 31: sim.view_radius"),
        ('executor = "auto"', 'executor = "slurm"', "line 47: oracle.executor"),
    ],
)
def test_every_table_of_the_example_is_checked_by_ablate(
    tmp_path: Path, old: str, new: str, needle: str
) -> None:
    text = EXAMPLE.read_text()
    assert old in text
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace(old, new))
    done = cpartnr("ablate", "--config", str(bad), "--limit", "1", "--out", "x", cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1, done.stderr
    assert f"{bad}, {needle}" in done.stderr, done.stderr
    assert not (tmp_path / "x").exists()
