"""The README's first session, run as written: its commands in order, in a fresh folder.

The folder holds what the README says it needs: the checkout's ``tests/`` (the ``play``
line reads its tiny house) and the tutorial's ``explorer.py``.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from tests.test_docs import blocks

ROOT = Path(__file__).resolve().parents[2]


def first_session() -> list[list[str]]:
    """The commands of the README's "A first session" block, continuation lines joined."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    start = text.index("### A first session")
    block = text[start:].split("```", 2)[1]
    joined = re.sub(r"\\\n\s*", " ", block)
    commands = [shlex.split(line, comments=True) for line in joined.splitlines()]
    return [c for c in commands if c[:1] == ["cpartnr"]]


@pytest.mark.slow
def test_the_readme_first_session_works_as_written(tmp_path: Path) -> None:
    (tmp_path / "tests").symlink_to(ROOT / "tests", target_is_directory=True)
    explorer = next(b for b in blocks(ROOT / "docs" / "tutorial.md") if b.marks.get("file"))
    (tmp_path / "explorer.py").write_text(explorer.code, encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join((str(tmp_path), str(ROOT)))}
    commands = first_session()
    assert [c[1] for c in commands] == ["tasks", "play", "ablate", "report", "view", "run"]
    outputs = []
    for command in commands:
        args = command[1:]
        done = subprocess.run(
            [sys.executable, "-m", "cpartnr", *args],
            cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900,
        )  # fmt: skip
        assert done.returncode == 0, f"{command}\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}"
        outputs.append(done.stdout + done.stderr)
    report, view = outputs[3], outputs[4]
    assert "no event log" not in report
    timeline = (tmp_path / "runs" / "first" / "report" / "report.md").read_text()
    assert "val_0003" in timeline.split("Episode timeline", 1)[1]
    found = re.search(r"\((\d+) episode views", view)
    assert found is not None and int(found.group(1)) >= 100, view
    assert (tmp_path / "runs" / "mine" / "results.jsonl").read_text().count("\n") == 5
