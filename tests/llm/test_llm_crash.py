"""A server process that dies: one sentence naming the signal and the rebuild, a clean stop."""

from __future__ import annotations

import asyncio
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from cpartnr.errors import CpartnrError, LLMError
from cpartnr.llm.client import LLMClient, LLMRequest, open_llm
from cpartnr.llm.options import LLMOptions
from cpartnr.llm.server import REBUILD, LocalServer, ServerCrashed, crash_sentence, free_port

FAKE = Path(__file__).with_name("fake_server.py")
HELLO = LLMRequest(messages=({"role": "user", "content": "hello"},))


def fake(mode: str) -> Callable[[int], list[str]]:
    return lambda port: [sys.executable, str(FAKE), str(port), mode]


def test_the_sentence_names_the_signal_and_the_rebuild_command() -> None:
    text = crash_sentence(-11, "llama_decode: about to crash")
    assert "killed by SIGSEGV" in text and REBUILD in text and "llama_decode" in text
    assert REBUILD == "rm -rf ~/.cache/cpartnr/wheels && make install"
    assert crash_sentence(3) == "the embedded LLM server (llama-cpp-python) exited with code 3"
    assert issubclass(ServerCrashed, LLMError) and issubclass(ServerCrashed, CpartnrError)


async def test_a_server_that_crashes_before_it_is_ready_is_one_sentence() -> None:
    port = free_port()
    server = LocalServer(port=port, command=[sys.executable, str(FAKE), str(port), "segv-now"])
    with pytest.raises(ServerCrashed, match=r"killed by SIGSEGV.*make install"):
        await server.start()
    assert server.pid is None


async def test_the_self_check_completion_runs_before_the_server_is_ready() -> None:
    port = free_port()
    server = LocalServer(port=port, command=[sys.executable, str(FAKE), str(port), "segv"])
    async with server:
        assert server.pid is not None
        server.check()  # alive: nothing raised
        async with LLMClient(
            LLMOptions(urls=[server.url], max_retries=3, backoff_s=0.0), health=server.check
        ) as client:
            # The crash is reported as such at once, not as three connection retries.
            with pytest.raises(ServerCrashed, match="SIGSEGV") as caught:
                await client.complete(HELLO)
            assert client.totals.attempts == 1
            with pytest.raises(ServerCrashed) as again:
                await client.complete(HELLO)
            assert again.value is caught.value
    assert "about to crash" in str(caught.value)


async def test_a_crash_mid_run_stops_the_run_with_the_sentence() -> None:
    started = asyncio.get_running_loop().time()
    with pytest.raises(ServerCrashed, match=r"SIGSEGV.*rebuild it with portable flags"):
        async with open_llm(LLMOptions(local=True), command=fake("segv")) as client:
            # As in a sweep: episodes ask in their own tasks; the run waits for them.
            episodes = [asyncio.ensure_future(client.complete(HELLO)) for _ in range(3)]
            try:
                await asyncio.sleep(30)
            finally:  # the executor cancels the episodes in flight when it stops
                for episode in episodes:
                    if not episode.done():
                        episode.cancel()
    assert asyncio.get_running_loop().time() - started < 20
    results = await asyncio.gather(*episodes, return_exceptions=True)
    # An episode that met the crash first has the sentence too; the others were stopped.
    assert all(isinstance(r, ServerCrashed | asyncio.CancelledError) for r in results)
