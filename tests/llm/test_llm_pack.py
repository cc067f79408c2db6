"""Prompt packs: the manifest's schema, the hints (off by default), the pack in run.json."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cpartnr.agents.llm.pack import schema_text
from cpartnr.agents.llm.prompt import PromptSet, with_pack
from cpartnr.errors import InputFileError
from cpartnr.llm.options import LLMOptions
from cpartnr.paths import prompts_dir
from cpartnr.protocol.agent import HUMAN
from tests.llm.test_llm_prompt import view

HINTED = ("stand at", "you stand at", "faucet", "within reach")
"""The hints of cpartnr's earlier tool descriptions, which the original never gives."""


def test_the_committed_schema_is_the_manifests() -> None:
    assert (prompts_dir() / "pack.schema.json").read_text(encoding="utf-8") == schema_text()


def test_the_built_in_pack_gives_no_hint_unless_asked() -> None:
    plain = PromptSet.load().tool_lines(view(HUMAN))
    assert not any(hint in plain.lower() for hint in HINTED)
    hinted = PromptSet.load(hints=["reach", "faucet"]).tool_lines(view(HUMAN))
    assert all(hint in hinted.lower() for hint in ("stand at", "faucet", "within reach"))
    reach = PromptSet.load(hints=["reach"])
    assert "faucet" not in reach.tool_lines(view(HUMAN)).lower()
    assert reach.sha256 == PromptSet.load().sha256 and reach.record["hints"] == ["reach"]
    assert PromptSet.load(hints=["all"]).active == ("faucet", "reach")


def test_the_system_text_says_a_room_needs_exploring_once_only_once() -> None:
    assert PromptSet.load().texts["system"].count("exploring only once") == 1


def test_an_unknown_hint_is_one_sentence_naming_the_offered_ones() -> None:
    with pytest.raises(InputFileError, match=r"no hint 'nope' \(offered: faucet, reach\)"):
        with_pack(LLMOptions(prompt_hints="nope"))


def test_the_packs_max_tokens_applies_unless_the_options_set_their_own(tmp_path: Path) -> None:
    table = (prompts_dir() / "pack.toml").read_text(encoding="utf-8")
    (tmp_path / "pack.toml").write_text(
        table.replace("max_tokens = 250", "max_tokens = 77"), encoding="utf-8"
    )
    assert with_pack(LLMOptions(prompts_dir=tmp_path)).max_tokens == 77
    assert with_pack(LLMOptions(prompts_dir=tmp_path, max_tokens=9)).max_tokens == 9
    assert with_pack(LLMOptions(prompts_dir=tmp_path, local=True)).max_tokens == 64


def test_a_pack_that_breaks_the_schema_names_the_key(tmp_path: Path) -> None:
    (tmp_path / "pack.toml").write_text(
        'name = "a b"\n[texts]\ntool_line = "x"\n', encoding="utf-8"
    )
    with pytest.raises(InputFileError, match=r"pack\.toml: name: String should match"):
        PromptSet.load(tmp_path)
    (tmp_path / "pack.toml").write_text('name = "ab"\ncolour = 1\n[texts]\n', encoding="utf-8")
    with pytest.raises(InputFileError, match=r"pack\.toml: colour: Extra inputs"):
        PromptSet.load(tmp_path)


def test_the_schema_is_json_with_the_required_texts() -> None:
    schema = json.loads(schema_text())
    assert schema["required"] == ["name", "texts"]
    assert "tool_line" in schema["properties"]["texts"]["required"]


def test_prompts_show_of_the_built_in_pack_has_the_hints_only_when_asked() -> None:
    from tests.runner.helpers import invoke

    args = ["prompts", "show", "--episode", "val_0003", "--agent", "human"]
    code, plain = invoke(*args, "--condition", "traceable")
    assert code == 0 and "Possible actions:" in plain
    tools = plain.split("Possible actions:")[1].lower()  # the world text names faucets
    assert not any(hint in tools for hint in HINTED)
    code, hinted = invoke(*args, "--condition", "traceable", "--prompt-hints", "reach,faucet")
    tools = hinted.split("Possible actions:")[1].lower()
    assert code == 0 and all(hint in tools for hint in ("stand at", "faucet", "within reach"))
    code, diff = invoke(*args, "--diff", str(prompts_dir()))
    assert code == 0 and diff == ""
    code, text = invoke(*args, "--prompt-hints", "nope")
    assert code == 2 and "no hint 'nope'" in text


def test_the_api_takes_prompts_hints_and_context_by_their_flag_names() -> None:
    from cpartnr.api import _sweep_config

    given = {"agents": "llm", "llm": "http://127.0.0.1:9/v1", "prompts": str(prompts_dir())}
    cfg, _, _ = _sweep_config({**given, "prompt_hints": "reach", "context": "window:3"})
    assert cfg.llm.prompts_dir == prompts_dir() and cfg.llm.prompt_hints == {"reach"}
    assert cfg.llm.context == "window:3" and cfg.llm.max_tokens == 250
    with pytest.raises(InputFileError, match="no hint 'x'"):
        _sweep_config({**given, "prompt_hints": "x"})


def test_the_built_in_pack_describes_every_tool_of_every_agent() -> None:
    from cpartnr.protocol.agent import ROBOT
    from cpartnr.sim.config import CONDITIONS
    from cpartnr.sim.tools import tool_names

    pack = PromptSet.load()
    names = {n for a in (ROBOT, HUMAN) for c in CONDITIONS for n in tool_names(a, c)}
    assert names <= set(pack.tools)  # no skill record's description (with its hints) leaks
