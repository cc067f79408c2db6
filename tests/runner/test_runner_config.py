"""The configuration declared once: generated flags, --config files, run.json, list_states."""

from __future__ import annotations

import contextlib
import json
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from typer.testing import CliRunner

from cpartnr.cli.main import app
from cpartnr.llm.client import LLMClient
from cpartnr.runner.config import LLM, RUN, SIM, RunConfig, sweep_config
from cpartnr.runner.help_text import description
from cpartnr.runner.rundir import RUN_FILE
from cpartnr.runner.sweep import SweepRequest, sweep
from tests.runner.helpers import invoke

runner = CliRunner()


def test_every_generated_flag_has_help_and_literal_fields_show_their_choices() -> None:
    for section in (RUN, SIM, LLM):
        for name in section.fields():
            assert description(section.model, name), (section.key, name)
    result = runner.invoke(app, ["run", "--help"], env={"COLUMNS": "200"})
    code, text = result.exit_code, result.output
    assert code == 0
    assert "euclidean|geodesic" in text and "react|constrained" in text
    assert "--list-states" in text and "--config" in text


def test_a_config_file_sets_options_and_a_flag_overrides_it(
    tiny_split: Path, tmp_path: Path
) -> None:
    file = tmp_path / "c.toml"
    file.write_text(
        f'[run]\nsplit = "{tiny_split}"\nlimit = 2\n[sim]\nview-radius = 3.5\nrange = inf\n'
    )
    out = tmp_path / "r"
    code, text = invoke("run", "--config", str(file), "--out", str(out), "--limit", "1")
    assert code == 0, text
    meta = json.loads((out / RUN_FILE).read_text())
    assert meta["config"]["selection"]["limit"] == 1
    assert meta["config"]["sim"]["view_radius"] == 3.5 and meta["config"]["sim"]["range"] == "inf"


@pytest.mark.parametrize(
    ("toml", "needle"),
    [
        ("[sim]\nbogus = 1\n", "unknown key sim.bogus"),
        ("[nope]\nx = 1\n", "unknown key 'nope'"),
        ("[sim]\nrange = -1\n", "sim.range: Input should be greater than or equal to 0"),
    ],
)
def test_a_bad_config_file_is_one_sentence_naming_the_file(
    tmp_path: Path, toml: str, needle: str
) -> None:
    file = tmp_path / "bad.toml"
    file.write_text(toml)
    code, text = invoke("run", "--config", str(file), "--out", str(tmp_path / "x"))
    assert code == 2 and str(file) in text and needle in text


def test_run_json_holds_every_option_in_force(tiny_split: Path, tmp_path: Path) -> None:
    out = tmp_path / "r"
    code, text = invoke(
        "run", "--split", str(tiny_split), "--out", str(out), "--workers", "1", "--latency", "2"
    )
    assert code == 0, text
    meta = json.loads((out / RUN_FILE).read_text())
    assert meta["options"]["run"]["workers"] == 1 and meta["options"]["sim"]["latency"] == 2
    assert meta["options"]["sim"]["condition"] == "opaque"
    assert {"run_id", "config", "dataset_checksum", "versions", "command"} <= set(meta)


def test_a_bad_agent_kind_names_the_flag() -> None:
    with pytest.raises(Exception, match="--agents: kind 'oracle' cannot play a sweep"):
        sweep_config({"run": {"agents": "oracle"}}, {"run": RUN, "sim": SIM, "llm": LLM})
    assert RunConfig(robot="llm").uses_llm


def _fake_open_llm(prompts: list[str]) -> Any:
    def answer(request: httpx.Request) -> httpx.Response:
        body = json.loads(request.content)
        prompts.append(json.dumps(body["messages"]))
        usage = {"prompt_tokens": 10, "completion_tokens": 2}
        reply = {"message": {"content": "Thought: done\nDone[]\nAssigned!"}}
        return httpx.Response(200, json={"choices": [reply], "usage": usage})

    @contextlib.asynccontextmanager
    async def open_llm(options: Any) -> AsyncIterator[LLMClient]:
        async with LLMClient(options, transport=httpx.MockTransport(answer)) as client:
            yield client

    return open_llm


@pytest.mark.parametrize("list_states", [True, False])
def test_list_states_reaches_the_llm_agents_world_text(
    tiny_split: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, list_states: bool
) -> None:
    prompts: list[str] = []
    monkeypatch.setattr("cpartnr.llm.client.open_llm", _fake_open_llm(prompts))
    monkeypatch.setattr("cpartnr.llm.preflight.preflight", lambda options: None)  # no server
    sections = {"run": RUN, "sim": SIM, "llm": LLM}
    values = {
        "run": {"agents": "llm", "split": str(tiny_split), "episodes": "tiny_move"},
        "sim": {"full_observability": True},
        "llm": {"model": "m", "list_states": list_states},
    }
    request = SweepRequest.of(sweep_config(values, sections), ("opaque",))
    sweep(request, tmp_path / "r")
    assert prompts
    assert any("is_clean" in p for p in prompts) is list_states
