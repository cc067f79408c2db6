"""What ``tasks verify`` refuses, ``play`` and ``run`` refuse too, in one sentence (issue 28).

Finding 3: ``"number": 1000000000`` made ``play`` grow past 4.8 GB; finding 4: files verify
rejects ran to exit 0 (an object on a furniture that does not exist scored success); a
dangling scene id was a KeyError after the run directory existed; NaN, infinite and
outside-every-room agent positions were tracebacks. Finding 13: lax values.
"""

from __future__ import annotations

import json
import subprocess
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from cpartnr.errors import InputFileError
from cpartnr.tasks.models import Episode
from tests import child
from tests.child import ROOT

DATA = ROOT / "tests" / "data"
Edit = Callable[[dict[str, Any]], None]


MEMORY_LIMIT = 3 << 30
"""The child's address space: a command that grows past it fails, not the machine."""


def cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    """The real command line in a child process, with a time and a memory limit.

    A hang or a runaway (``number: 1000000000`` once grew past 4.8 GB) fails the test.
    """
    return child.cli(*args, cwd=cwd, timeout=60, preexec_fn=child.memory_limit(MEMORY_LIMIT))


def first_episode() -> dict[str, Any]:
    data: dict[str, Any] = json.loads((DATA / "tiny_episodes.jsonl").read_text().splitlines()[0])
    return data


def split_with(root: Path, edit: Edit) -> Path:
    """The tiny house with its first episode edited, as a dataset folder."""
    split = root / "split"
    (split / "scenes").mkdir(parents=True)
    (split / "scenes" / "tiny_house.json").write_bytes((DATA / "tiny_scene.json").read_bytes())
    episode = first_episode()
    edit(episode)
    (split / "episodes.jsonl").write_text(json.dumps(episode) + "\n")
    return split


def _number(n: int) -> Edit:
    def edit(e: dict[str, Any]) -> None:
        e["evaluation"]["propositions"][0]["args"]["number"] = n

    return edit


def _furniture(e: dict[str, Any]) -> None:
    e["objects"][0] = {**e["objects"][0], "on": "no_such_table"}


def _scene(e: dict[str, Any]) -> None:
    e["scene_id"] = "no_such_house"


def _position(x: object) -> Edit:
    def edit(e: dict[str, Any]) -> None:
        e["agents"]["agent_0"]["x"] = x

    return edit


HOSTILE: dict[str, tuple[Edit, str]] = {
    "huge number": (_number(1_000_000_000), "less than or equal to 1000"),
    "number above its handles": (_number(500), "exceeds its 1 handles"),
    "unknown furniture": (_furniture, "unknown furniture 'no_such_table'"),
    "dangling scene": (_scene, "unknown scene 'no_such_house'"),
    "outside every room": (_position(500.0), "lies in no room"),
    "infinite position": (_position(float("inf")), "finite number"),
    "NaN position": (_position(float("nan")), "finite number"),
}


@pytest.mark.parametrize("name", sorted(HOSTILE))
def test_play_refuses_what_verify_refuses(tmp_path: Path, name: str) -> None:
    edit, reason = HOSTILE[name]
    split = split_with(tmp_path, edit)
    scene = split / "scenes" / "tiny_house.json"
    if name == "dangling scene":
        pytest.skip("play names its scene file; the dangling id is the run test's")
    done = cli(
        "play", "--scene", str(scene), "--episodes", str(split / "episodes.jsonl"), cwd=tmp_path
    )
    assert done.returncode == 2, done.stdout + done.stderr
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr
    assert reason in done.stderr and "episodes.jsonl: line 1" in done.stderr


@pytest.mark.parametrize("name", sorted(HOSTILE))
def test_run_refuses_what_verify_refuses_before_the_run_directory_exists(
    tmp_path: Path, name: str
) -> None:
    edit, reason = HOSTILE[name]
    split = split_with(tmp_path, edit)
    out = tmp_path / "out"
    done = cli("run", "--split", str(split), "--out", str(out), "--limit", "1", cwd=tmp_path)
    text = done.stderr
    assert done.returncode == 2 and reason in text and "episodes.jsonl: line 1" in text, text
    assert text.count("\n") == 1
    assert not out.exists()
    verify = cli("tasks", "verify", str(split), cwd=tmp_path)
    assert verify.returncode != 0 and reason in verify.stdout + verify.stderr


@pytest.mark.parametrize(
    ("path", "value", "reason"),
    [
        (("objects", 0, "states", "is_clean"), "yes", "valid boolean"),
        (("objects", 0, "states", "is_clean"), 1, "valid boolean"),
        (("evaluation", "propositions", 0, "args", "number"), True, "valid integer"),
        (("evaluation", "propositions", 0, "args", "number"), 1.0, "valid integer"),
        (("agents", "agent_0", "x"), "2.0", "valid number"),
    ],
)
def test_lax_values_are_refused(path: tuple[str | int, ...], value: object, reason: str) -> None:
    from cpartnr.io import validate

    data = first_episode()
    node: Any = data
    for part in path[:-1]:
        node = node[part]
    node[path[-1]] = value
    with pytest.raises(InputFileError, match=reason):
        validate(Episode, data, "e.jsonl")


def test_a_dependency_cycle_is_refused() -> None:
    from cpartnr.io import validate

    data = first_episode()
    props = data["evaluation"]["propositions"]
    props.append(json.loads(json.dumps(props[0])))
    data["evaluation"]["dependencies"] = [
        {"proposition_indices": [0], "depends_on": [1], "relation_type": "after_satisfied"},
        {"proposition_indices": [1], "depends_on": [0], "relation_type": "after_satisfied"},
    ]
    with pytest.raises(InputFileError, match="dependencies contain a cycle"):
        validate(Episode, data, "e.jsonl")


def test_the_committed_split_loads_and_checks_once_per_content() -> None:
    from cpartnr.tasks import dataset

    loaded = dataset.load_dataset("val")
    assert len(loaded.episodes) == 1000
    assert dataset._CHECKED  # its content hash is remembered: the next load skips the check
    assert dataset.verify_dataset("val") == []


def test_the_api_and_the_env_load_through_the_same_checks(tmp_path: Path) -> None:
    import cpartnr
    from cpartnr.env.session import load_split

    split = split_with(tmp_path, _furniture)
    for load in (cpartnr.load_split, load_split):
        with pytest.raises(InputFileError, match="unknown furniture 'no_such_table'"):
            load(str(split))
