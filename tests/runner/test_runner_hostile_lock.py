"""Every writer of a run directory holds its lock, the oracle included (issue 28, finding 2).

Two oracle writers and a resume on one directory used to lose rows: the resume's
rewrite-and-rename dropped what the others appended to the old file.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from cpartnr.errors import CpartnrError
from cpartnr.runner.lock import RunLockedError
from cpartnr.runner.oracle import OracleOptions, OracleRequest, load_pairs, run_oracle

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data"
CATALOGUE = ROOT / "tests" / "planning" / "data" / "catalogue.jsonl"
IDS = ("cat_move", "cat_next_to")
HOLD = (
    "import sys, time\n"
    "from cpartnr.runner.lock import RunLock\n"
    "RunLock(sys.argv[1]).acquire()\n"
    "print('held', flush=True)\n"
    "time.sleep(120)\n"
)


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT)}


def cli(*args: str) -> subprocess.CompletedProcess[str]:
    """The real command line in a child process."""
    return subprocess.run(
        [sys.executable, "-m", "cpartnr", *args],
        env=_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )


@pytest.fixture
def holder(tmp_path: Path) -> Iterator[Path]:
    """A run directory whose lock another process holds."""
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(out)], env=_env(), stdout=subprocess.PIPE, text=True
    )
    assert proc.stdout is not None and proc.stdout.readline().strip() == "held"
    try:
        yield out
    finally:
        proc.kill()
        proc.wait()


def test_the_oracle_is_refused_while_another_process_writes(holder: Path) -> None:
    (holder / "results.jsonl").write_text("")
    done = cli(
        "oracle", "--scene", str(DATA / "tiny_scene.json"), "--episodes", str(CATALOGUE),
        "--episode-id", IDS[0], "--out", str(holder), "--no-cache",
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and "is being written by another process" in done.stderr
    assert (holder / "results.jsonl").read_text() == ""  # nothing appended
    assert not (holder / "run.json").exists()


def test_a_sweep_is_refused_while_the_oracle_writes(tmp_path: Path, tiny_split: Path) -> None:
    """While the oracle appends its rows, a resume in another process may not rewrite them."""
    out = tmp_path / "run"
    pairs, checksum = load_pairs(None, DATA / "tiny_scene.json", CATALOGUE, IDS)
    refused: list[subprocess.CompletedProcess[str]] = []

    def during(row: dict[str, object]) -> None:
        if not refused:
            refused.append(
                cli(
                    "run", "--split", str(tiny_split), "--out", str(out), "--resume", "--limit", "1"
                )
            )

    request = OracleRequest(pairs, checksum, OracleOptions(cache=None, replay=False), out=out)
    rows = run_oracle(request, on_row=during)
    assert len(rows) == 2
    assert refused[0].returncode == 2, refused[0].stderr
    assert "is being written by another process" in refused[0].stderr
    lines = (out / "results.jsonl").read_text().splitlines()
    assert len(lines) == 2  # both rows kept, none rewritten away


def test_a_second_oracle_in_the_same_process_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "run"
    pairs, checksum = load_pairs(None, DATA / "tiny_scene.json", CATALOGUE, IDS)
    inner: list[BaseException] = []

    def during(row: dict[str, object]) -> None:
        request = OracleRequest(pairs, checksum, OracleOptions(cache=None, replay=False), out=out)
        try:
            run_oracle(request)
        except CpartnrError as exc:
            inner.append(exc)

    request = OracleRequest(pairs, checksum, OracleOptions(cache=None, replay=False), out=out)
    run_oracle(request, on_row=during)
    assert inner and all(isinstance(e, RunLockedError) for e in inner)
    assert len((out / "results.jsonl").read_text().splitlines()) == 2
