"""The command's conventions: ``--version``, the OpenAI environment variables, ``schema``."""

from __future__ import annotations

import json
import subprocess
from importlib import metadata
from pathlib import Path

import jsonschema
import pytest

import cpartnr
from cpartnr.cli.schema import DIALECT, SchemaName, json_schema
from cpartnr.llm.options import DEFAULT_URL, LLMOptions
from tests.child import cli

ROOT = Path(cpartnr.__file__).resolve().parents[1]


def _cli(*args: str, **env: str) -> subprocess.CompletedProcess[str]:
    return cli(*args, cwd=ROOT, timeout=300, env=env, own_cache=False)


def test_version_comes_from_the_installed_metadata() -> None:
    done = _cli("--version")
    assert done.returncode == 0, done.stderr
    try:
        expected = metadata.version("cpartnr")
    except metadata.PackageNotFoundError:
        expected = cpartnr.__version__
    assert done.stdout.strip() == f"cpartnr {expected}"


def test_openai_base_url_is_the_default_server(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("OPENAI_BASE_URL", raising=False)
    assert LLMOptions().urls == [DEFAULT_URL]
    monkeypatch.setenv("OPENAI_BASE_URL", "https://api.example.org/v1")
    assert LLMOptions().urls == ["https://api.example.org/v1"]
    assert LLMOptions(urls=["http://mine:1/v1"]).urls == ["http://mine:1/v1"]
    assert LLMOptions().api_key_env == "OPENAI_API_KEY"


def test_the_key_stays_out_of_the_options_and_run_json(tmp_path: Path) -> None:
    secret = "sk-do-not-write-me-0123456789"
    options = LLMOptions().model_dump_json()
    assert "OPENAI_API_KEY" in options and secret not in options
    out = tmp_path / "run"
    done = _cli("run", "--limit", "2", "--out", str(out), OPENAI_API_KEY=secret)
    assert done.returncode == 0, done.stderr
    for path in out.rglob("*"):
        if path.is_file():
            assert secret not in path.read_text(encoding="utf-8", errors="replace")


@pytest.mark.parametrize("name", list(SchemaName))
def test_every_schema_is_draft_2020_12(name: SchemaName) -> None:
    schema = json_schema(name)
    assert next(iter(schema)) == "$schema" and schema["$schema"] == DIALECT
    jsonschema.Draft202012Validator.check_schema(schema)


def test_run_json_and_event_lines_of_a_real_run_match_their_schemas(tmp_path: Path) -> None:
    out = tmp_path / "run"
    done = _cli("run", "--limit", "2", "--save-events", "--out", str(out))
    assert done.returncode == 0, done.stderr
    printed = {n: json.loads(_cli("schema", n).stdout) for n in ("run", "events", "results")}
    assert printed["run"] == json_schema(SchemaName.run)
    run = jsonschema.Draft202012Validator(printed["run"])
    run.validate(json.loads((out / "run.json").read_text()))
    events = jsonschema.Draft202012Validator(printed["events"])
    kinds = set()
    for log in (out / "episodes").rglob("*.jsonl"):
        for line in log.read_text().splitlines():
            event = json.loads(line)
            events.validate(event)
            kinds.add(event["kind"])
    assert {"action_started", "action_ended", "episode_ended"} <= kinds
    results = jsonschema.Draft202012Validator(printed["results"])
    for line in (out / "results.jsonl").read_text().splitlines():
        results.validate(json.loads(line))
    broken = {**json.loads(line), "kind": "no_such_event"}
    assert not events.is_valid(broken)
