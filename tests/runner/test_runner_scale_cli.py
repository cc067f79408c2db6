"""The scale-out flags end to end: --executor ray, --shard and merge, honest resumes, the lock.

Real processes throughout: the sweeps run as ``python -m cpartnr``, Ray as a local
instance that the sweep starts and stops, the LLM sweeps against the stub server.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from cpartnr.bench.stub_server import StubProcess
from cpartnr.runner.rundir import RESULTS_FILE, RUN_FILE
from tests.runner.helpers import comparable

LLM_RUN = ["run", "--agents", "llm", "--model", "stub", "--condition", "opaque"]
LLM_RUN += ["--max-planning-cycles", "3", "--limit", "12"]


def cpartnr(*args: str, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    """``python -m cpartnr ARGS`` in a new process."""
    command = [sys.executable, "-m", "cpartnr", *args]
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout)


def keys(path: Path) -> list[tuple[str, str]]:
    lines = (path / RESULTS_FILE).read_text().splitlines()
    return [(d["episode_id"], d["condition"]) for d in map(json.loads, lines)]


def ablate(out: Path, *extra: str) -> str:
    done = cpartnr(
        "ablate", "--agents", "scripted", "--no-oracle", "--no-report", "--out", str(out), *extra
    )
    assert done.returncode == 0, done.stderr
    return done.stdout


def ray_equals_default(tmp_path: Path, limit: int) -> None:
    fork = ablate(tmp_path / "fork", "--limit", str(limit), "--workers", "2")
    ray = ablate(tmp_path / "ray", "--limit", str(limit), "--workers", "2", "--executor", "ray")
    assert f"{limit * 5} episodes run" in fork and f"{limit * 5} episodes run" in ray
    assert comparable(tmp_path / "ray") == comparable(tmp_path / "fork")
    options = json.loads((tmp_path / "ray" / RUN_FILE).read_text())["options"]["run"]
    assert options["executor"] == "ray" and options["workers"] == 2


def test_ablate_on_ray_gives_the_default_executors_results(tmp_path: Path) -> None:
    # About 20 s here, most of it Ray's start-up: not slow enough to mark.
    ray_equals_default(tmp_path, 200)


def test_two_shards_merged_are_the_unsharded_run_and_it_reports_and_resumes(
    mini_split: Path, tmp_path: Path
) -> None:
    base = ["--split", str(mini_split), "--limit", "25", "--workers", "1"]
    ablate(tmp_path / "whole", *base)
    for k in (1, 2):
        ablate(tmp_path / f"x-{k}", *base, "--shard", f"{k}/2")
    assert [len(keys(tmp_path / f"x-{k}")) for k in (1, 2)] == [65, 60]  # 13 + 12 episodes
    meta = json.loads((tmp_path / "x-2" / RUN_FILE).read_text())
    assert meta["config"]["selection"]["shard"] == "2/2"
    merged = tmp_path / "merged"
    done = cpartnr("merge", str(tmp_path / "x-1"), str(tmp_path / "x-2"), "--out", str(merged))
    assert done.returncode == 0, done.stderr
    assert comparable(merged) == comparable(tmp_path / "whole")
    report = cpartnr("report", str(merged))
    assert report.returncode == 0, report.stderr
    assert "traceable" in (merged / "report" / "report.md").read_text()
    again = ablate(merged, *base, "--resume")
    assert "0 episodes run (125 already done)" in again
    bad = cpartnr("run", "--limit", "2", "--shard", "3/2", "--out", str(tmp_path / "bad"))
    assert bad.returncode == 2
    assert bad.stderr == "error: --shard: '3/2' needs 1 <= K <= N\n"


def test_a_second_writer_is_refused_and_a_killed_sweep_resumes_on_another_host(
    tmp_path: Path,
) -> None:
    out = tmp_path / "llm"
    results = out / RESULTS_FILE
    with StubProcess(delay_ms=250) as stub:
        first = [sys.executable, "-m", "cpartnr", *LLM_RUN, "--llm", stub.url, "--out", str(out)]
        first += ["--max-in-flight", "2"]
        proc = subprocess.Popen(
            first, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
        )
        try:
            deadline = time.monotonic() + 60
            while not results.exists() and time.monotonic() < deadline:
                time.sleep(0.01)
            second = cpartnr(*LLM_RUN, "--llm", stub.url, "--out", str(out), "--resume")
            assert proc.poll() is None, "the first sweep must still be running"
            assert second.returncode == 2
            assert second.stderr == (
                f"error: {out} is being written by another process (pid {proc.pid}) "
                "(a sweep, an oracle run or a merge); "
                "wait for it to finish or choose another --out\n"
            )
            while results.read_bytes().count(b"\n") < 3 and time.monotonic() < deadline:
                time.sleep(0.01)
            os.kill(proc.pid, signal.SIGKILL)  # the sweep only, mid-sweep
            proc.wait()
        finally:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
        written = len(keys(out))
        assert 3 <= written < 12, "the kill must land part-way through the sweep"
        other_host = stub.url.replace("127.0.0.1", "localhost")
        resumed = cpartnr(
            *LLM_RUN, "--llm", other_host, "--max-in-flight", "3", "--llm-timeout", "30",
            "--out", str(out), "--resume",
        )  # fmt: skip
        assert resumed.returncode == 0, resumed.stderr
        assert f"{12 - written} episodes run ({written} already done)" in resumed.stdout
        got = keys(out)
        assert len(got) == len(set(got)) == 12  # nothing lost, nothing doubled
        meta = json.loads((out / RUN_FILE).read_text())
        changed = meta["resumed"][-1]["changed"]
        assert changed["config.llm.urls"] == [other_host]
        assert changed["config.llm.max_in_flight"] == 3
        assert meta["config"]["llm"]["urls"] == [stub.url]  # what the run began with
        refused = cpartnr(
            *LLM_RUN, "--llm", stub.url, "--temperature", "0.5", "--out", str(out), "--resume"
        )
        assert refused.returncode == 2
        assert "llm.temperature: 0.0 then, 0.5 now" in refused.stderr


def test_a_grid_of_six_cells_runs_every_condition_and_reports_the_grid(tmp_path: Path) -> None:
    root = tmp_path / "grid"
    done = cpartnr(
        "grid", "--range", "3,7,15", "--loss-probability", "0,0.3", "--limit", "5",
        "--workers", "2", "--out", str(root),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    cells = sorted(p.name for p in root.iterdir() if (p / RUN_FILE).exists())
    assert len(cells) == 6 and "range=15,loss_probability=0.3" in cells
    for cell in cells:
        assert len(keys(root / cell)) == 25
    report = (root / "report" / "report.md").read_text()
    assert "6 cells (6 with results) over range: 3, 7, 15; loss_probability: 0, 0.3." in report
    assert (root / "report" / "tables" / "grid.csv").read_text().count("\n") == 1 + 6 * 5


def test_the_oracle_on_ray_gives_the_inline_oracles_comparable() -> None:
    from cpartnr.tasks.dataset import load_dataset

    ids = [e.episode_id for e in load_dataset("val").episodes[:4]]
    args = ["oracle", "val", "--json", "--no-cache", *(f"--episode-id={i}" for i in ids)]
    inline = cpartnr(*args)
    ray = cpartnr(*args, "--executor", "ray", "--workers", "2")
    assert ray.returncode == inline.returncode == 0, ray.stderr

    def same(text: str) -> list[dict[str, object]]:
        out = []
        for row in map(json.loads, text.splitlines()):
            for timing in ("wall_s", "solve_s"):
                del row[timing]
            out.append(row)
        return out

    got = same(ray.stdout)
    assert [r["episode_id"] for r in got] == ids  # in the given order
    assert got == same(inline.stdout)
