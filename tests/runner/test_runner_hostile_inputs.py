"""Bad input is one sentence, never a traceback (issue 28, findings 10 and 13).

Deeply nested JSON was a RecursionError in verify, run and play; a latin-1 byte in
episodes.jsonl a UnicodeDecodeError (verify too); a 5,000-deep TOML a RecursionError;
``temperature = -2`` in a config file was accepted when no LLM agent played.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from tests.child import ROOT, cli

DATA = ROOT / "tests" / "data"


def split_of(root: Path, episodes: bytes) -> Path:
    split = root / "split"
    (split / "scenes").mkdir(parents=True)
    shutil.copy(DATA / "tiny_scene.json", split / "scenes" / "tiny_house.json")
    (split / "episodes.jsonl").write_bytes(episodes)
    return split


DEEP = b'{"a":' * 5000 + b"1" + b"}" * 5000 + b"\n"
LATIN = (
    (DATA / "tiny_episodes.jsonl").read_bytes().replace(b"Move the cup", b"Move the caf\xe9 cup")
)


@pytest.mark.parametrize(
    ("episodes", "reason"),
    [(DEEP, "nested more than 200 levels deep"), (LATIN, "not UTF-8 text (byte 0xe9")],
    ids=["deep", "latin-1"],
)
@pytest.mark.parametrize("command", ["verify", "run", "play"])
def test_a_hostile_episodes_file_is_one_sentence(
    tmp_path: Path, episodes: bytes, reason: str, command: str
) -> None:
    split = split_of(tmp_path, episodes)
    args = {
        "verify": ("tasks", "verify", str(split)),
        "run": ("run", "--split", str(split), "--out", str(tmp_path / "out"), "--limit", "1"),
        "play": (
            "play",
            "--scene",
            str(split / "scenes" / "tiny_house.json"),
            "--episodes",
            str(split / "episodes.jsonl"),
            "--episode-id",
            "tiny_move",
        ),
    }[command]
    done = cli(*args, cwd=tmp_path)
    assert done.returncode == 2, done.stderr[-500:]
    text = (done.stdout + done.stderr).strip()
    assert "Traceback" not in text and reason in text, text[-500:]
    assert "episodes.jsonl: line 1" in text
    assert len(done.stderr.strip().splitlines()) == 1


def test_a_deeply_nested_config_file_is_one_sentence(tmp_path: Path, tiny_split: Path) -> None:
    config = tmp_path / "deep.toml"
    config.write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    done = cli("run", "--config", str(config), "--split", str(tiny_split), cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr == f"error: --config: {config} is nested too deeply to be read\n"


def test_an_unused_llm_value_is_still_checked(tmp_path: Path, tiny_split: Path) -> None:
    config = tmp_path / "bad.toml"
    config.write_text("[llm]\ntemperature = -2\n")
    out = tmp_path / "out"
    args = ("run", "--config", str(config), "--split", str(tiny_split), "--out", str(out))
    done = cli(*args, cwd=tmp_path)
    assert done.returncode == 2 and "llm.temperature" in done.stderr
    assert not out.exists()


def test_report_and_view_read_a_run_whose_last_line_is_torn(
    tmp_path: Path, tiny_split: Path
) -> None:
    """After a kill -9 mid-write, the run can be reported and viewed without resuming."""
    out = tmp_path / "run"
    args = ("run", "--split", str(tiny_split), "--out", str(out), "--save-events")
    assert cli(*args, cwd=tmp_path).returncode == 0
    results = out / "results.jsonl"
    whole = results.read_bytes()
    lines = whole.splitlines(keepends=True)
    results.write_bytes(whole + lines[0][: len(lines[0]) // 2])  # a line cut mid-write
    report = cli("report", str(out), cwd=tmp_path)
    assert report.returncode == 0, report.stderr
    note = f"note: {results}: line {len(lines) + 1} is cut off"
    assert report.stderr.count("\n") == 1 and report.stderr.startswith(note), report.stderr
    view = cli("view", str(out), cwd=tmp_path)
    assert view.returncode == 0, view.stderr
    assert view.stderr.startswith(note) and view.stderr.count("\n") == 1, view.stderr
    assert results.read_bytes().endswith(lines[0][: len(lines[0]) // 2])  # read, not repaired
    # A broken line that is not the last one is still refused in one sentence.
    results.write_bytes(lines[0][:10] + b"\n" + whole)
    broken = cli("report", str(out), cwd=tmp_path)
    assert broken.returncode == 2 and "line 1" in broken.stderr
