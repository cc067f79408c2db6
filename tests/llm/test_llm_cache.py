"""The response cache: what its key hashes, first answer wins, concurrent writers, the CLI."""

from __future__ import annotations

import multiprocessing
from pathlib import Path
from typing import Any

from typer.testing import CliRunner

from cpartnr.cli.main import app
from cpartnr.llm.cache import CachedResponse, ResponseCache, cache_key
from cpartnr.llm.client import LLMClient, LLMRequest
from cpartnr.llm.options import LLMOptions

MESSAGES = ({"role": "user", "content": "hi"},)


def answer(text: str = "Wait[]") -> CachedResponse:
    return CachedResponse(text, 5, 2, 0.25, "stop")


def test_the_key_hashes_only_what_changes_the_answer() -> None:
    def key(sample_index: int = 0, **opts: Any) -> str:
        sample = sample_index
        options = LLMOptions(**opts)
        return LLMClient(options).key(LLMRequest(MESSAGES, sample_index=sample))

    base = key(model="m")
    # Where and how the request goes does not change the answer.
    assert key(model="m", urls=["http://elsewhere:1/v1", "http://x:2"]) == base
    assert key(model="m", timeout_s=3.0, max_retries=0, max_in_flight=1) == base
    assert key(model="m", api_key_env="SOME_OTHER_KEY", backoff_s=9.0) == base
    # What is asked, of whom, and how it is sampled does.
    for changed in (
        key(model="n"),
        key(model="m", temperature=0.7),
        key(model="m", max_tokens=17),
        key(model="m", seed=1),
        key(model="m", sample_index=1),
    ):
        assert changed != base


def test_messages_and_prompts_and_formats_key_apart() -> None:
    sampling = {"temperature": 0.0}
    a = cache_key(
        "m",
        messages=[{"role": "user", "content": "a"}],
        prompt=None,
        sampling=sampling,
        sample_index=0,
    )
    b = cache_key(
        "m",
        messages=[{"role": "user", "content": "b"}],
        prompt=None,
        sampling=sampling,
        sample_index=0,
    )
    c = cache_key("m", messages=None, prompt="a", sampling=sampling, sample_index=0)
    d = cache_key(
        "m", messages=None, prompt="a", sampling={**sampling, "response_format": {}}, sample_index=0
    )
    assert len({a, b, c, d}) == 4
    assert a == cache_key(
        "m",
        messages=[{"content": "a", "role": "user"}],
        prompt=None,
        sampling=sampling,
        sample_index=0,
    )


def test_miss_then_hit_and_the_first_answer_wins(tmp_path: Path) -> None:
    cache = ResponseCache(tmp_path / "c.sqlite")
    assert cache.get("k") is None
    assert cache.put("k", "m", answer("first")) == answer("first")
    assert cache.put("k", "m", answer("second")) == answer("first")
    assert cache.get("k") == answer("first")
    cache.close()
    reopened = ResponseCache(tmp_path / "c.sqlite")
    assert reopened.get("k") == answer("first")
    reopened.close()


def test_stats_and_clear_by_model(tmp_path: Path) -> None:
    cache = ResponseCache(tmp_path / "c.sqlite")
    for i in range(3):
        cache.put(f"a{i}", "alpha", answer())
    cache.put("b0", "beta", answer())
    stats = cache.stats()
    assert stats.entries == 4 and stats.by_model == {"alpha": 3, "beta": 1} and stats.bytes > 0
    assert cache.clear("beta") == 1
    assert cache.stats().by_model == {"alpha": 3}
    assert cache.clear() == 3 and cache.stats().entries == 0
    cache.close()


def _writer(path: str, start: int) -> None:
    cache = ResponseCache(Path(path))
    for i in range(start, start + 300):
        cache.put(f"key{i}", "m", answer(f"text{i}-{start}"))
    cache.close()


def test_two_processes_write_one_file_safely(tmp_path: Path) -> None:
    path = str(tmp_path / "shared.sqlite")
    ResponseCache(Path(path)).close()
    ctx = multiprocessing.get_context("spawn")
    procs = [ctx.Process(target=_writer, args=(path, start)) for start in (0, 150)]
    for proc in procs:
        proc.start()
    for proc in procs:
        proc.join(60)
    assert [proc.exitcode for proc in procs] == [0, 0]
    cache = ResponseCache(Path(path))
    assert cache.stats().entries == 450
    overlap = cache.get("key200")
    assert overlap is not None and overlap.text in ("text200-0", "text200-150")
    cache.close()


def test_the_cli_shows_and_clears_a_cache(tmp_path: Path) -> None:
    path = tmp_path / "c.sqlite"
    cache = ResponseCache(path)
    cache.put("a", "smollm2", answer())
    cache.close()
    runner = CliRunner()
    shown = runner.invoke(app, ["llm", "cache", "stats", "--path", str(path)])
    assert shown.exit_code == 0, shown.output
    assert "1 entries" in shown.output and "smollm2: 1" in shown.output
    cleared = runner.invoke(app, ["llm", "cache", "clear", "--path", str(path)])
    assert cleared.exit_code == 0 and "removed 1 entries" in cleared.output
    assert "0 entries" in runner.invoke(app, ["llm", "cache", "stats", "--path", str(path)]).output
