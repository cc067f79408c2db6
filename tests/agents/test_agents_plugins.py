"""Agents as plugins: a user's module on PYTHONPATH, an installed entry point, their options."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import pytest

from cpartnr.agents import registry
from cpartnr.errors import CpartnrError, UnknownNameError
from tests.child import cli

ROOT = Path(registry.__file__).resolve().parents[2]

USER_AGENT = '''
from cpartnr.protocol.actions import Action
from cpartnr.protocol.agent import AgentUsage


class MyAgent:
    """Waits ``patience`` cycles, then is done."""

    kind = "mine"

    def __init__(self, agent_id, patience=1):
        self.agent_id = agent_id
        self.patience = patience

    def reset(self, view):
        self.turns = 0

    async def act(self, observation):
        self.turns += 1
        return Action.call("Wait") if self.turns <= self.patience else Action.call("Done")

    def usage(self):
        return AgentUsage()


def make_waiter(agent_id, **options):
    return MyAgent(agent_id, **options)
'''


def _user_module(folder: Path) -> Path:
    (folder / "mypkg").mkdir(parents=True)
    (folder / "mypkg" / "__init__.py").write_text("")
    (folder / "mypkg" / "agents.py").write_text(USER_AGENT)
    return folder


def _installed_plugin(folder: Path, name: str = "waiter", dist: str = "plugpkg") -> Path:
    """A distribution as pip leaves it: a package and its dist-info with an entry point."""
    _user_module(folder)
    info = folder / f"{dist}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[cpartnr.agents]\n{name} = mypkg.agents:make_waiter\n")
    return folder


def _cli(args: list[str], cwd: Path, path: Path | None = None) -> subprocess.CompletedProcess[str]:
    """``python -m cpartnr`` with ``path`` (a user's packages) before the checkout."""
    pythonpath = os.pathsep.join(p for p in (str(path or ""), str(ROOT)) if p)
    env = {"PYTHONPATH": pythonpath, "COLUMNS": "200", "NO_COLOR": "1"}
    return cli(*args, cwd=cwd, timeout=300, env=env, own_cache=False)


def test_a_users_agent_class_runs_from_a_module_on_pythonpath(tmp_path: Path) -> None:
    lib = _user_module(tmp_path / "lib")
    out = tmp_path / "run"
    args = ["run", "--robot", "mypkg.agents:MyAgent", "--human", "scripted", "--limit", "5"]
    done = _cli([*args, "--robot-option", "patience=2", "--out", str(out)], ROOT, lib)
    assert done.returncode == 0, done.stderr
    lines = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert len(lines) == 5
    assert {r["agents"] for r in lines} == {"mypkg.agents:MyAgent+scripted"}
    # The robot waited twice, then was done (a message may wake it again).
    assert all(r["planning_cycles"]["agent_0"] >= 3 for r in lines if r["status"] == "ok")
    run = json.loads((out / "run.json").read_text())
    robot = run["config"]["agents"]["robot"]
    assert robot == {"kind": "mypkg.agents:MyAgent", "options": {"patience": 2}}
    assert run["options"]["run"]["robot_option"] == ["patience=2"]

    again = _cli([*args, "--robot-option", "patience=3", "--out", str(out), "--resume"], ROOT, lib)
    assert again.returncode == 2
    assert "config.agents.robot.options.patience: 2 then, 3 now" in again.stderr
    assert "Traceback" not in again.stderr


def test_an_unknown_option_is_one_sentence_before_anything_runs(tmp_path: Path) -> None:
    lib = _user_module(tmp_path / "lib")
    out = tmp_path / "run"
    done = _cli(
        ["run", "--robot", "mypkg.agents:MyAgent", "--robot-option", "speed=3", "--out", str(out)],
        ROOT,
        lib,
    )
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "error: --robot-option: agent kind 'mypkg.agents:MyAgent' has no option 'speed' "
        "(it takes: patience)"
    ]
    assert not out.exists()
    scripted = _cli(["run", "--human-option", "bogus=1", "--out", str(out)], ROOT)
    assert scripted.returncode == 2
    assert "--human-option" in scripted.stderr and "bogus" in scripted.stderr
    assert "scripted" in scripted.stderr and not out.exists()


def test_the_scripted_policys_parameters_reach_it(tmp_path: Path) -> None:
    out = tmp_path / "run"
    args = ["run", "--condition", "binary", "--limit", "3", "--out", str(out), "--workers", "1"]
    options = ["--robot-option", "use_rearrange=false", "--human-option", "search_rooms=2"]
    done = _cli([*args, *options], ROOT)
    assert done.returncode == 0, done.stderr
    config = json.loads((out / "run.json").read_text())["config"]["agents"]
    assert config["robot"]["options"] == {"use_rearrange": False}
    assert config["human"]["options"] == {"search_rooms": 2}


def test_an_installed_plugin_is_listed_and_plays(tmp_path: Path) -> None:
    site = _installed_plugin(tmp_path / "site")
    helped = _cli(["run", "--help"], tmp_path, site)
    assert helped.returncode == 0, helped.stderr
    assert "waiter (plugpkg)" in " ".join(helped.stdout.split())
    out = tmp_path / "run"
    args = ["run", "--robot", "waiter", "--robot-option", "patience=1", "--limit", "2"]
    done = _cli([*args, "--out", str(out)], tmp_path, site)
    assert done.returncode == 0, done.stderr
    first = json.loads((out / "results.jsonl").read_text().splitlines()[0])
    assert first["agents"] == "waiter+scripted"


def test_a_plugin_taking_a_builtin_name_is_an_error(tmp_path: Path) -> None:
    site = _installed_plugin(tmp_path / "site", name="scripted", dist="impostor")
    done = _cli(["run", "--limit", "1", "--out", str(tmp_path / "run")], tmp_path, site)
    assert done.returncode == 2
    assert "'scripted' is already registered" in done.stderr and "impostor" in done.stderr


def test_the_root_help_reads_no_entry_point(tmp_path: Path) -> None:
    code = textwrap.dedent(
        """
        import sys
        sys.argv = ["cpartnr", "--help"]
        from cpartnr.cli.main import main
        try:
            main()
        except SystemExit:
            pass
        print("LOADED" if "cpartnr.agents.registry" in sys.modules else "LAZY", file=sys.stderr)
        """
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60
    )
    assert done.stderr.strip().splitlines()[-1] == "LAZY"


def test_registry_lookups_and_option_checks() -> None:
    assert {"scripted", "llm", "script", "oracle"} <= set(registry.kinds())
    with pytest.raises(ValueError, match="already registered"):
        registry.register("scripted", "x:y")
    with pytest.raises(UnknownNameError, match="module:attr"):
        registry.factory("no-such-kind")
    with pytest.raises(CpartnrError, match="cannot be imported"):
        registry.factory("no_such_module_xyz:Agent")
    with pytest.raises(CpartnrError, match="has no 'Nope'"):
        registry.factory("cpartnr.agents.script:Nope")
    registry.check_options("script", {"actions": ["Wait[]"]})
    with pytest.raises(CpartnrError, match="'script' has no option 'speed'"):
        registry.check_options("script", {"speed": 1})
    # What the runner passes itself is not the user's to set.
    with pytest.raises(CpartnrError, match="'llm' has no option 'client'"):
        registry.check_options("llm", {"client": 1}, ("client", "options", "list_states"))
    with pytest.raises(CpartnrError, match="unknown scripted agent option"):
        registry.check_options("scripted", {"bogus": 1}, ("goal_cache",))


def test_option_values_are_json_when_they_parse() -> None:
    parsed = registry.parse_options(
        ["a=3", "b=true", "c=[1, 2]", 'd="x"', "e=hello world", "f=", "a=4", "g=k=v"]
    )
    assert parsed == {
        "a": 4,
        "b": True,
        "c": [1, 2],
        "d": "x",
        "e": "hello world",
        "f": "",
        "g": "k=v",
    }


PER_EPISODE = """
from mypkg.agents import MyAgent

MADE = []


def make_for(agent_id, view, patience=1):
    MADE.append((agent_id, view.episode_id))
    agent = MyAgent(agent_id, patience=patience)
    agent.kind = "per-" + view.episode_id
    return agent
"""


def test_a_factory_taking_the_view_is_called_at_each_reset(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, tiny_scene: Any, tiny_episodes: Any
) -> None:
    from cpartnr.sim.config import SimConfig
    from cpartnr.sim.engine import play_episode

    lib = _user_module(tmp_path / "lib")
    (lib / "mypkg" / "per_episode.py").write_text(PER_EPISODE)
    monkeypatch.syspath_prepend(str(lib))
    entry = "mypkg.per_episode:make_for"
    registry.check_options(entry, {"patience": 2})
    with pytest.raises(CpartnrError, match="has no option 'view'"):
        registry.check_options(entry, {"view": 2})
    robot = registry.make(entry, "agent_0", patience=2)
    assert isinstance(robot, registry.PerEpisode) and robot.kind == entry
    human = registry.make("scripted", "agent_1")
    module = sys.modules["mypkg.per_episode"]
    for episode_id in ("tiny_move", "tiny_move"):
        episode = tiny_episodes[episode_id]
        outcome = play_episode(
            tiny_scene, episode, {"agent_0": robot, "agent_1": human}, SimConfig()
        )
        assert outcome.error is None
    assert module.MADE == [("agent_0", "tiny_move"), ("agent_0", "tiny_move")]
    assert robot.kind == "per-tiny_move"
