"""A full disk or a read-only folder: one sentence, nothing half written (issue 28, 9 and 10).

On a full disk report.html was cut at 28 KB (a traceback, exit 1) and a 0-byte
run.json.tmp was left; a read-only run directory was a traceback in the lock. These
tests use a real tmpfs, so they need root (mount); they are skipped otherwise.
"""

from __future__ import annotations

import errno
import os
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests import child

PAGE = 4096


def cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return child.cli(*args, cwd=cwd, timeout=180)


@pytest.fixture
def tmpfs(tmp_path: Path) -> Iterator[Path]:
    """A real 2 MB tmpfs mounted in a temporary folder."""
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    mount = tmp_path / "disk"
    mount.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mount)], capture_output=True
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode().strip()}")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=False)


def fill(disk: Path, leave_pages: int = 0) -> None:
    """Fill the disk, then free ``leave_pages`` pages."""
    filler = disk / "filler"
    with filler.open("wb") as fh:
        block = b"\0" * (64 * 1024)
        try:
            while True:
                fh.write(block)
                fh.flush()
        except OSError as exc:
            assert exc.errno == errno.ENOSPC
        with_pages = fh.tell()
    if leave_pages:
        os.truncate(filler, max(0, (with_pages // PAGE - leave_pages) * PAGE))


def one_sentence(done: subprocess.CompletedProcess[str]) -> str:
    assert done.returncode in (1, 2), done.stdout + done.stderr
    text = done.stderr.strip()
    assert "Traceback" not in text and text.startswith("error: "), text
    assert len(text.splitlines()) == 1, text
    return text


def leftovers(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*.tmp"))


def test_a_run_on_a_full_disk_is_one_sentence_and_leaves_no_tmp(
    tmpfs: Path, tiny_split: Path, tmp_path: Path
) -> None:
    fill(tmpfs, leave_pages=1)  # room for the lock's pid, not for run.json
    done = cli("run", "--split", str(tiny_split), "--out", str(tmpfs / "run"), cwd=tmp_path)
    text = one_sentence(done)
    assert "disk is full" in text or "No space left" in text
    assert leftovers(tmpfs) == []
    assert not (tmpfs / "run" / "run.json").exists()


def test_a_report_on_a_full_disk_keeps_the_old_one_whole(
    tmpfs: Path, tiny_split: Path, tmp_path: Path
) -> None:
    run = tmp_path / "run"
    assert cli("run", "--split", str(tiny_split), "--out", str(run), cwd=tmp_path).returncode == 0
    copy = tmpfs / "run"
    shutil.copytree(run, copy)
    (copy / "report.html").write_text("the old report\n")
    fill(tmpfs, leave_pages=2)
    text = one_sentence(cli("report", str(copy), cwd=tmp_path))
    assert "disk is full" in text or "No space left" in text
    assert (copy / "report.html").read_text() == "the old report\n"
    assert leftovers(tmpfs) == []
    assert (copy / "results.jsonl").read_bytes() == (run / "results.jsonl").read_bytes()


def test_a_read_only_run_directory_is_one_sentence(
    tmpfs: Path, tiny_split: Path, tmp_path: Path
) -> None:
    run = tmp_path / "run"
    assert cli("run", "--split", str(tiny_split), "--out", str(run), cwd=tmp_path).returncode == 0
    shutil.copytree(run, tmpfs / "run")
    subprocess.run(["mount", "-o", "remount,ro", str(tmpfs)], check=True)
    args = ("run", "--split", str(tiny_split), "--out", str(tmpfs / "run"), "--resume")
    text = one_sentence(cli(*args, cwd=tmp_path))
    assert "read-only" in text
    assert one_sentence(cli("report", str(tmpfs / "run"), cwd=tmp_path))
