"""Ids are names, never paths: a hostile dataset or a planted link cannot write outside --out.

Issue 28, finding 1: an episode id ``../../../victim/results`` overwrote another run's
results through ``--save-events``; a scene id did the same to a run.json.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from cpartnr.errors import WriteError
from cpartnr.io import inside
from tests import child
from tests.runner.helpers import invoke

DATA = Path(__file__).resolve().parents[1] / "data"


def cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    """The real command line in a child process (the test's own cache, not one in cwd)."""
    return child.cli(*args, cwd=cwd, own_cache=False)


def hostile_split(root: Path, episode_id: str = "tiny_move", scene_id: str = "tiny_house") -> Path:
    split = root / "split"
    (split / "scenes").mkdir(parents=True)
    scene = json.loads((DATA / "tiny_scene.json").read_text())
    scene["scene_id"] = scene_id
    name = "evil" if "/" in scene_id else scene_id
    (split / "scenes" / f"{name}.json").write_text(json.dumps(scene))
    lines = []
    for line in (DATA / "tiny_episodes.jsonl").read_text().splitlines():
        episode = json.loads(line)
        episode["scene_id"] = scene_id
        if episode["episode_id"] == "tiny_move":
            episode["episode_id"] = episode_id
        lines.append(json.dumps(episode))
    (split / "episodes.jsonl").write_text("\n".join(lines) + "\n")
    return split


def test_an_episode_id_that_climbs_out_is_refused_and_the_victim_kept(tmp_path: Path) -> None:
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "results.jsonl").write_text("another run's rows\n")
    hostile_split(tmp_path, episode_id="../../../victim/results")
    done = cli(
        "run", "--split", "split", "--out", "a/b/c", "--save-events", "--limit", "1", cwd=tmp_path
    )
    assert done.returncode == 2, done.stderr
    message = done.stderr.strip()
    assert len(message.splitlines()) == 1 and "Traceback" not in message
    assert "split/episodes.jsonl: line 1" in message
    assert "'../../../victim/results' is not a safe id" in message
    assert (victim / "results.jsonl").read_text() == "another run's rows\n"
    assert not (tmp_path / "a").exists()  # refused before the run directory exists
    verify = cli("tasks", "verify", "split", cwd=tmp_path)
    assert verify.returncode != 0 and "is not a safe id" in verify.stdout + verify.stderr


def test_a_scene_id_that_climbs_out_is_refused(tmp_path: Path) -> None:
    victim = tmp_path / "victim2"
    victim.mkdir()
    (victim / "run.json").write_text("{}\n")
    hostile_split(tmp_path, scene_id="../../../victim2/run")
    code, text = invoke(
        "run", "--split", str(tmp_path / "split"), "--out", str(tmp_path / "a" / "b" / "c"),
        "--save-events", "--limit", "1",
    )  # fmt: skip
    assert code == 2 and "is not a safe id" in text and "scene_id" in text
    assert (victim / "run.json").read_text() == "{}\n"


@pytest.mark.parametrize("part", ["..", "../x", "/etc/passwd", "a\x00b", "", ".", "a/b"])
def test_inside_refuses_what_is_not_a_plain_name(tmp_path: Path, part: str) -> None:
    with pytest.raises(WriteError, match="not a plain file name"):
        inside(tmp_path, "episodes", part)


def test_inside_refuses_a_planted_link(tmp_path: Path) -> None:
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    run = tmp_path / "run"
    run.mkdir()
    (run / "episodes").symlink_to(elsewhere)
    with pytest.raises(WriteError, match="outside"):
        inside(run, "episodes", "opaque")
    (run / "inner").mkdir()
    assert inside(run, "inner", "x.jsonl") == run / "inner" / "x.jsonl"


@pytest.mark.parametrize("planted", ["episodes", "dataset", ".lock", "results.jsonl"])
def test_a_link_planted_in_the_run_directory_is_refused(
    tmp_path: Path, tiny_split: Path, planted: str
) -> None:
    """A run directory given to --resume (or made before) with a link in it writes nothing out."""
    out = tmp_path / "out"
    first = ("run", "--split", str(tiny_split), "--out", str(out), "--condition", "opaque")
    code, text = invoke(*first, "--limit", "1")
    assert code == 0, text
    victim = tmp_path / "victim"
    victim.mkdir()
    target = victim / "file"
    target.write_text("precious\n")
    if planted in ("episodes", "dataset"):
        (out / planted).symlink_to(victim, target_is_directory=True)
    else:
        (out / planted).unlink(missing_ok=True)
        (out / planted).symlink_to(target)
    code, text = invoke(
        "run", "--split", str(tiny_split), "--out", str(out), "--condition", "opaque",
        "--limit", "1", "--save-events", "--resume",
    )  # fmt: skip
    assert code == 2, text
    assert "refusing" in text or "outside" in text or "cannot write" in text
    assert target.read_text() == "precious\n"
    assert sorted(p.name for p in victim.iterdir()) == ["file"]
    shutil.rmtree(out)
