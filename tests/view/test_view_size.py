"""Sizes: the index of a 5,000-line run under 5 MB, a 100-cycle LLM episode's view under 2 MB."""

from __future__ import annotations

import json
from pathlib import Path

from cpartnr.view import write_episode_view, write_index
from tests.report.synthetic import write_synthetic_run

from .conftest import LLM_CYCLES, invoke

MB = 1_000_000


def test_the_index_of_5000_result_lines_is_under_5_mb(tmp_path: Path) -> None:
    run = write_synthetic_run(tmp_path / "big", n_episodes=1000)
    lines = [json.loads(x) for x in (run / "results.jsonl").read_text().splitlines()]
    assert sum(1 for x in lines if x["agents"] != "oracle") == 5000
    index, pages = write_index(run)
    assert pages == 0
    size = index.stat().st_size
    assert size < 5 * MB, size
    text = index.read_text(encoding="utf-8")
    start = text.index('id="data">') + len('id="data">')
    data = json.loads(text[start : text.index("</script>", start)])
    assert len(data["rows"]) == 5000 and all(isinstance(r, list) for r in data["rows"])
    gaps = [r[data["columns"].index("oracle")] for r in data["rows"]]
    assert all(g is not None for g in gaps)


def test_a_100_cycle_llm_episode_view_is_under_2_mb(llm_run: Path) -> None:
    record = json.loads((llm_run / "results.jsonl").read_text().splitlines()[0])
    # Both reach the cap: LLM_CYCLES + 1 calls each, and one more per wake-up after it.
    cycles = record["planning_cycles"]
    assert min(cycles.values()) >= LLM_CYCLES + 1
    assert record["llm"]["calls"] == sum(cycles.values())
    log = llm_run / "episodes" / "traceable" / "val_0000.jsonl"
    view = write_episode_view(llm_run, "val_0000", ("traceable",))
    assert view.stat().st_size < 2 * MB, view.stat().st_size
    assert log.stat().st_size > 5 * view.stat().st_size  # the prompts' differences pay


def test_the_cli_writes_the_index_and_one_view_per_logged_episode(played: Path) -> None:
    out = invoke("view", str(played / "run_opaque"))
    assert "1 episode views" in out
    assert (played / "run_opaque" / "view" / "tiny_move.html").is_file()
