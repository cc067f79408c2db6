"""LLM sweeps that fail loudly, per-agent models, extra fields and samples, on a real server.

The server (tests/llm/misbehaving.py) is a real HTTP server on 127.0.0.1 whose faults
each test sets: it lists other models, answers 500, or refuses (nothing listens).
"""

from __future__ import annotations

import importlib.util
import io
import json
import socket
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from cpartnr.runner.episode import Finished
from cpartnr.runner.progress import LineProgress
from cpartnr.runner.rundir import RESULTS_FILE
from tests.runner.helpers import invoke

_spec = importlib.util.spec_from_file_location(
    "misbehaving", Path(__file__).parents[1] / "llm" / "misbehaving.py"
)
assert _spec is not None and _spec.loader is not None
misbehaving = importlib.util.module_from_spec(_spec)
sys.modules["misbehaving"] = misbehaving
_spec.loader.exec_module(misbehaving)
Misbehaving = misbehaving.Misbehaving


@pytest.fixture
def server() -> Iterator[Any]:
    with Misbehaving(models=["m"]) as found:
        yield found


def sweep_args(split: Path, out: Path, url: str, *more: str) -> list[str]:
    base = ["run", "--agents", "llm", "--llm", url, "--model", "m", "--split", str(split)]
    return [*base, "--out", str(out), "--limit", "2", "--max-planning-cycles", "2", *more]


def lines(out: Path) -> list[dict[str, Any]]:
    return [json.loads(x) for x in (out / RESULTS_FILE).read_text().splitlines()]


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
    return port  # closed again: nothing listens there


def test_a_server_that_refuses_is_one_sentence_naming_it_and_exit_2(
    tiny_split: Path, tmp_path: Path
) -> None:
    url = f"http://127.0.0.1:{free_port()}/v1"
    started = time.perf_counter()
    code, text = invoke(*sweep_args(tiny_split, tmp_path / "r", url))
    assert code == 2 and f"no LLM server answers at {url}/models" in text
    assert len(text.strip().splitlines()) == 1
    assert time.perf_counter() - started < 10
    assert not (tmp_path / "r").exists()  # checked before anything is written


def test_a_server_without_the_model_or_with_errors_is_refused(
    tiny_split: Path, tmp_path: Path, server: Any
) -> None:
    server.models = ["other"]
    code, text = invoke(*sweep_args(tiny_split, tmp_path / "r", server.url))
    assert code == 2
    assert f"the LLM server at {server.url}/models does not serve model 'm'" in text
    assert "'other'" in text
    server.models_status = 500
    code, text = invoke(*sweep_args(tiny_split, tmp_path / "r2", server.url))
    assert code == 2 and "answers HTTP 500" in text and server.bodies == []


def test_each_agents_own_server_is_checked(tiny_split: Path, tmp_path: Path, server: Any) -> None:
    url = f"http://127.0.0.1:{free_port()}/v1"
    code, text = invoke(*sweep_args(tiny_split, tmp_path / "r", server.url, "--human-llm", url))
    assert code == 2 and url in text


def test_errors_above_the_limit_exit_1_and_resume_reruns_them(
    tiny_split: Path, tmp_path: Path, server: Any
) -> None:
    out = tmp_path / "r"
    server.chat_status = 500
    args = sweep_args(tiny_split, out, server.url, "--llm-retries", "0")
    code, text = invoke(*args)
    assert code == 1, text
    got = lines(out)
    assert len(got) == 2 and {x["status"] for x in got} == {"error"}  # kept
    assert "HTTP 500" in got[0]["error"]
    other = sweep_args(tiny_split, tmp_path / "r2", server.url, "--llm-retries", "0")
    code, text = invoke(*other, "--max-error-rate", "1")
    assert code == 0, text  # the same share, now allowed
    server.chat_status = 200
    code, text = invoke(*args, "--resume")
    assert code == 0, text
    assert {x["status"] for x in lines(out)} == {"ok"} and len(lines(out)) == 2


def test_per_agent_models_temperatures_and_extra_fields_reach_the_requests(
    tiny_split: Path, tmp_path: Path, server: Any
) -> None:
    server.models = ["a", "b"]
    server.finish_reason = "length"
    out = tmp_path / "r"
    more = ["--robot-model", "a", "--human-model", "b", "--robot-temperature", "0.5"]
    extra = ["--llm-extra", '{"top_p": 0.9, "min_p": 0.1}', "--limit", "1"]
    code, text = invoke(*sweep_args(tiny_split, out, server.url, *more, *extra))
    assert code == 0, text
    temperatures = {(b["model"], b["temperature"]) for b in server.bodies}
    assert temperatures == {("a", 0.5), ("b", 0.0)}
    assert {(b["top_p"], b["min_p"]) for b in server.bodies} == {(0.9, 0.1)}
    (line,) = lines(out)
    assert line["agents"] == "llm:a+llm:b" and "sample" not in line
    assert line["llm"]["truncated_answers"] == line["llm"]["calls"] > 0
    assert "llm: agent_0 a, agent_1 b; react answers, schema dialect json_schema" in text
    config = json.loads((out / "run.json").read_text())["config"]
    assert config["llm"]["extra"] == '{"min_p":0.1,"top_p":0.9}'


def test_bad_extra_json_is_one_sentence(tiny_split: Path, tmp_path: Path, server: Any) -> None:
    code, text = invoke(*sweep_args(tiny_split, tmp_path / "r", server.url, "--llm-extra", "[1"))
    assert code == 2 and text.startswith("error: --llm-extra: '[1' is not JSON")
    code, text = invoke(*sweep_args(tiny_split, tmp_path / "r", server.url, "--llm-extra", "[1]"))
    assert code == 2 and "is not a JSON object" in text


def test_samples_repeat_episodes_with_their_own_seeds_and_keys(
    tiny_split: Path, tmp_path: Path, server: Any
) -> None:
    out = tmp_path / "r"
    args = sweep_args(tiny_split, out, server.url, "--samples", "2", "--limit", "1")
    code, text = invoke(*args)
    assert code == 0, text
    got = lines(out)
    assert sorted(x["sample"] for x in got) == [0, 1]
    assert {b["seed"] for b in server.bodies} == {0, 1}
    episode = got[0]["episode_id"]
    logs = sorted(p.name for p in (out / "episodes" / "opaque").iterdir())
    assert logs == [f"{episode}.jsonl", f"{episode}.sample1.jsonl"]
    calls = len(server.bodies)
    code, text = invoke(*args, "--resume")
    assert code == 0 and len(server.bodies) == calls  # both samples are done: nothing reruns
    code, text = invoke(*sweep_args(tiny_split, out, server.url, "--limit", "1"), "--resume")
    assert code == 2 and "samples" in text  # one sample is another sweep


def test_the_line_progress_prints_at_its_interval() -> None:
    stream = io.StringIO()
    progress = LineProgress("run", every=0.05, stream=stream)
    progress.begin(total=4, done=1)
    progress.advance(Finished(("e", "c", "a"), "{}", success=True, ok=False))
    time.sleep(0.3)
    progress.end()
    shown = stream.getvalue().splitlines()
    assert len(shown) >= 3  # at the interval, and the last one at the end
    assert shown[-1].startswith("progress: run 2/4 done (1 before), 1 errors, ")
    assert "ep/s, ETA " in shown[-1]


def _without_walls(line: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in line.items() if k not in ("wall_s", "run_id")}


def test_a_second_run_replays_from_the_default_cache_and_no_llm_cache_asks_again(
    tiny_split: Path, tmp_path: Path, server: Any, private_cache: Path
) -> None:
    code, text = invoke(*sweep_args(tiny_split, tmp_path / "a", server.url))
    assert code == 0, text
    asked = len(server.bodies)
    assert asked > 0 and (private_cache / "llm-cache.sqlite").is_file()
    config = json.loads((tmp_path / "a" / "run.json").read_text())["config"]
    assert config["llm"]["cache_path"] == str(private_cache / "llm-cache.sqlite")
    code, text = invoke(*sweep_args(tiny_split, tmp_path / "b", server.url))
    assert code == 0, text
    assert len(server.bodies) == asked  # every answer came from the cache
    first, second = (
        sorted(lines(tmp_path / d), key=lambda x: (x["episode_id"], x["condition"])) for d in "ab"
    )
    assert [_without_walls(x) for x in second] == [
        {**_without_walls(x), "llm": {**x["llm"], "cache_hits": x["llm"]["calls"]}} for x in first
    ]
    for log in (tmp_path / "a" / "episodes").rglob("*.jsonl"):
        assert (tmp_path / "b" / log.relative_to(tmp_path / "a")).read_bytes() == log.read_bytes()
    code, text = invoke(*sweep_args(tiny_split, tmp_path / "c", server.url, "--no-llm-cache"))
    assert code == 0 and len(server.bodies) == 2 * asked
    again = sweep_args(tiny_split, tmp_path / "a", server.url, "--resume", "--no-llm-cache")
    code, text = invoke(*again)
    assert code == 0, text  # which cache holds the answers is not part of the resume check
