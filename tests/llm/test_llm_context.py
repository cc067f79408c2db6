"""Context strategies: full (append-only), window:K, digest, and a module:attr plugin."""

from __future__ import annotations

import itertools
import json
import sys
import types
from pathlib import Path
from typing import Any

import pytest

from cpartnr.agents.llm.context import (
    ContextInput,
    Shown,
    digest_text,
    strategy,
)
from cpartnr.agents.llm.prompt import Turn
from cpartnr.errors import CpartnrError
from cpartnr.llm.options import LLMOptions
from cpartnr.protocol.agent import Observation
from cpartnr.sim.config import CONDITIONS
from tests.agents.test_agents_llm import agent_for, view
from tests.llm.misbehaving import Misbehaving
from tests.llm.test_llm_prompt import world
from tests.runner.helpers import invoke

SEND = "Thought: tell\nSendMessageTool[the cup is on the counter]"


def seen(result: str, step: int, messages: tuple[str, ...] = (), cup: bool = False) -> Observation:
    graph = world(cup=cup)
    if not cup:
        graph.objects.pop("cup_0", None)
    return Observation("agent_0", step, result, messages, result, graph, position_room="kitchen_1")


async def play(context: str, answers: list[str]) -> list[dict[str, Any]]:
    it = iter(answers)
    agent, server = agent_for(lambda body: next(it), context=context)
    agent.reset(view())
    await agent.act(seen("", 0))
    await agent.act(seen("Message sent done, but unclear.", 5, ("Message from Agent 1: ok",)))
    await agent.act(seen("Successful execution!", 9, cup=True))
    await agent.act(seen("Successful execution!", 12, cup=True))
    return server.bodies


ANSWERS = [SEND, "Thought: look\nExplore[kitchen_1]", "Thought: w\nWait[]", "Thought: w\nWait[]"]


def contents(body: dict[str, Any]) -> list[str]:
    return [m["content"] for m in body["messages"]]


async def test_full_is_append_only_and_keeps_the_first_world() -> None:
    bodies = await play("full", ANSWERS)
    for before, after in itertools.pairwise(bodies):
        assert contents(after)[: len(contents(before))] == contents(before)
    assert "cup_0" not in contents(bodies[-1])[1]  # the first turn's world: no cup seen yet


async def test_window_shows_the_world_now_and_the_last_k_turns() -> None:
    bodies = await play("window:1", ANSWERS)
    last = contents(bodies[-1])
    assert len(last) == 4  # system, task, one answer, one observation
    assert "cup_0: counter_0 in kitchen_1" in last[1]  # the world as known now
    assert "(The 2 earliest steps are left out here to fit the context.)" in last[1]
    assert last[2].startswith("Thought: w\nWait[]")


async def test_digest_lists_sends_with_feedback_and_messages_received() -> None:
    bodies = await play("digest", ANSWERS)
    last = contents(bodies[-1])
    assert len(last) == 4
    assert (
        "What was said so far:\n"
        "- You sent: the cup is on the counter (Message sent done, but unclear.)\n"
        "- Message from Agent 1: ok"
    ) in last[1]
    assert "cup_0: counter_0 in kitchen_1" in last[1]


def test_the_digest_says_when_nothing_was_said() -> None:
    turn = Turn("Thought: x\nWait[]\nAssigned!", "Successful execution!", "none")
    assert digest_text([turn]) == "What was said so far:\n- Nothing yet."


async def test_a_plugin_is_module_attr(monkeypatch: pytest.MonkeyPatch) -> None:
    module = types.ModuleType("ctx_plugin")

    def nothing_but_now(context: ContextInput) -> Shown:
        return Shown(context.now, len(context.turns))

    module.show = nothing_but_now  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "ctx_plugin", module)
    bodies = await play("ctx_plugin:show", ANSWERS)
    assert len(bodies[-1]["messages"]) == 2


def test_bad_context_values_are_one_sentence() -> None:
    with pytest.raises(ValueError, match="window:K needs a whole number"):
        LLMOptions(context="window:0")
    with pytest.raises(ValueError, match="use full, window:K, digest or module:attr"):
        LLMOptions(context="everything")
    with pytest.raises(CpartnrError, match="cannot be loaded"):
        strategy("no_such_module_x:show")


@pytest.mark.slow  # five conditions of one val episode per strategy, about 8 s each
@pytest.mark.parametrize("context", ["full", "window:2", "digest"])
def test_ablate_runs_with_each_strategy_against_a_server(context: str, tmp_path: Path) -> None:
    with Misbehaving(models=["m"]) as server:
        code, text = invoke(
            "ablate", "--agents", "llm", "--llm", server.url, "--model", "m", "--limit", "1",
            "--max-planning-cycles", "3", "--context", context, "--out", str(tmp_path / "r"),
            "--no-llm-cache", "--workers", "1",
        )  # fmt: skip
    assert code == 0, text
    config = json.loads((tmp_path / "r" / "run.json").read_text())["config"]
    assert config["llm"]["context"] == context
    lines = [json.loads(x) for x in (tmp_path / "r" / "results.jsonl").read_text().splitlines()]
    played = [line for line in lines if line["agents"] == "llm:m"]
    assert sorted(line["condition"] for line in played) == sorted(CONDITIONS)
    assert all(line["status"] == "ok" and line["llm"]["calls"] > 0 for line in played)


def test_context_is_an_axis_of_a_grid_of_llm_agents(tmp_path: Path) -> None:
    root = tmp_path / "g"
    with Misbehaving(models=["m"]) as server:
        code, text = invoke(
            "grid", "--agents", "llm", "--llm", server.url, "--model", "m", "--limit", "1",
            "--conditions", "causal", "--max-planning-cycles", "2", "--context", "full,digest",
            "--out", str(root), "--workers", "1", "--no-report",
        )  # fmt: skip
    assert code == 0, text
    for cell, context in (("full", "full"), ("digest", "digest")):
        run = json.loads((root / f"max_planning_cycles=2,context={cell}" / "run.json").read_text())
        assert run["config"]["llm"]["context"] == context
        assert run["config"]["agents"]["robot"]["kind"] == "llm"
    code, text = invoke("grid", "--context", "full,digest", "--out", str(tmp_path / "s"))
    assert code == 2 and "--context: an LLM option; the grid needs --agents llm" in text
