"""A report does not depend on the order of results.jsonl's lines.

Workers finish in any order, so two runs of one configuration write the same lines in
different orders; every table (intervals included: they resample by position) must be
the same bytes either way. The figures too: the SVGs' ids come from a fixed hash salt.
"""

from __future__ import annotations

import random
import shutil
from pathlib import Path

import pytest

from cpartnr.report import build_report
from cpartnr.runner.rundir import RESULTS_FILE
from tests.report.synthetic import write_synthetic_run


@pytest.mark.parametrize("seed", [1, 2])
def test_shuffled_results_give_the_same_tables(tmp_path: Path, seed: int) -> None:
    first = write_synthetic_run(tmp_path / "a", n_episodes=16)
    second = tmp_path / "b"
    shutil.copytree(first, second)
    lines = (second / RESULTS_FILE).read_text().splitlines(keepends=True)
    random.Random(seed).shuffle(lines)
    (second / RESULTS_FILE).write_text("".join(lines))
    files = []
    for run in (first, second):
        out = build_report(run).parent
        files.append({p.name: p.read_bytes() for p in sorted(out.glob("*/*.*"))})
    assert files[0].keys() == files[1].keys()
    assert {"oracle_gap.csv", "oracle_gap.svg", "figure3.svg"} <= files[0].keys()
    for name, data in files[0].items():
        assert files[1][name] == data, f"{name} depends on the order of the results"
