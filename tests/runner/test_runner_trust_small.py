"""Small promises of the command line and the docs, through real processes."""

from __future__ import annotations

import asyncio
import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def cpartnr(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, "-m", "cpartnr", *args],
        cwd=cwd, env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip


def test_grid_progress_lines_are_whole_when_piped(tmp_path: Path, tiny_split: Path) -> None:
    done = cpartnr(
        "grid", "--split", str(tiny_split), "--range", "3,7", "--no-report",
        "--workers", "1", "--out", str(tmp_path / "g"), cwd=tmp_path,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    lines = [x for x in done.stderr.splitlines() if x.strip()]
    assert lines, done.stderr
    for line in lines:
        assert "\u2026" not in line and "..." not in line, line
    progress = [x for x in lines if x.startswith("progress: ")]
    assert len(progress) >= 2
    assert all(re.search(r" \d+/30 done, \d+ errors, .* ETA \S+$", x) for x in progress), progress


def test_run_without_a_condition_says_which_it_plays(tmp_path: Path, tiny_split: Path) -> None:
    done = cpartnr("run", "--split", str(tiny_split), "--out", "a", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "condition: opaque (the default" in done.stdout
    assert "cpartnr ablate plays all five" in done.stdout
    done = cpartnr(
        "run", "--split", str(tiny_split), "--out", "b", "--condition", "causal", cwd=tmp_path
    )
    assert done.returncode == 0 and "the default" not in done.stdout


class _Garbage:
    """Sends three actions that do not parse, then Done."""

    kind = "garbage"

    def __init__(self, agent_id: str) -> None:
        self.agent_id = agent_id
        self.left = 3

    def reset(self, view: object) -> None:
        self.left = 3

    async def act(self, observation: object) -> object:
        from cpartnr.protocol.actions import Action, parse_call

        if self.left:
            self.left -= 1
            return parse_call("Fly[to the moon")
        return Action.call("Done")

    def usage(self) -> object:
        from cpartnr.protocol.agent import AgentUsage

        return AgentUsage()


def test_an_action_that_does_not_parse_costs_0_steps_as_the_docs_say(
    tiny_scene, tiny_episodes
) -> None:  # type: ignore[no-untyped-def]
    from cpartnr.sim.config import SimConfig
    from cpartnr.sim.engine import run_episode

    episode = tiny_episodes["tiny_move"]
    agents = {"agent_0": _Garbage("agent_0"), "agent_1": _Garbage("agent_1")}
    outcome = asyncio.run(run_episode(tiny_scene, episode, agents, SimConfig()))  # type: ignore[arg-type]
    assert outcome.metrics.sim_steps == 0
    assert outcome.metrics.planning_cycles == {"agent_0": 4, "agent_1": 4}
    env = (ROOT / "docs" / "env.md").read_text()
    llm = (ROOT / "docs" / "llm.md").read_text()
    for text in (env, llm):
        assert "1-step" not in text and "costs one step" not in text
    assert "costs no step (0 steps" in env
    assert "a failed action that takes 0 steps" in llm
