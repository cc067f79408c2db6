"""The stub OpenAI server: answers through the real client, counts calls in flight, stops itself."""

from __future__ import annotations

import asyncio
import subprocess
import sys
import time

from cpartnr.bench.stub_server import ANSWER, StubProcess
from cpartnr.llm.client import LLMClient, LLMRequest
from cpartnr.llm.options import LLMOptions


async def _ask(url: str, n: int, endpoint: str = "chat") -> list[str]:
    options = LLMOptions(urls=[url], model="stub", endpoint=endpoint, max_in_flight=max(n, 1))
    async with LLMClient(options) as client:
        request = LLMRequest(
            messages=({"role": "user", "content": "hi"},) if endpoint == "chat" else (),
            prompt="hi" if endpoint == "completions" else None,
        )
        answers = await asyncio.gather(*(client.complete(request) for _ in range(n)))
    return [a.text for a in answers]


def test_stub_answers_chat_and_completions_and_counts() -> None:
    with StubProcess(delay_ms=0) as stub:
        assert stub.url.startswith("http://127.0.0.1:") and stub.url.endswith("/v1")
        assert asyncio.run(_ask(stub.url, 1)) == [ANSWER]
        assert asyncio.run(_ask(stub.url, 1, endpoint="completions")) == [ANSWER]
        stats = stub.stats(reset=True)
        assert stats["answered"] == 2 and stats["max_in_flight"] == 1
        assert stub.stats() == {"answered": 0, "in_flight": 0, "max_in_flight": 0}


def test_stub_holds_concurrent_calls_for_the_delay() -> None:
    with StubProcess(delay_ms=300) as stub:
        start = time.perf_counter()
        assert asyncio.run(_ask(stub.url, 6)) == [ANSWER] * 6
        elapsed = time.perf_counter() - start
        assert stub.stats()["max_in_flight"] == 6
    assert elapsed >= 0.3


def test_stub_stops_by_itself_after_its_lifetime() -> None:
    cmd = [sys.executable, "-m", "cpartnr.bench.stub_server", "--lifetime-s", "0.5"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 0
    assert proc.stdout.startswith("listening on ")
