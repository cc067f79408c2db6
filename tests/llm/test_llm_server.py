"""The embedded server's process handling (without loading the model)."""

from __future__ import annotations

import os
import socket
import subprocess
import sys

import pytest

from cpartnr.errors import LLMError
from cpartnr.llm.local import LOCAL_MODEL, LOCAL_N_CTX
from cpartnr.llm.options import LOCAL_IN_FLIGHT, LOCAL_MAX_TOKENS, LLMOptions
from cpartnr.llm.server import HOST, LocalServer, free_port, local_model_path, server_command


def test_the_model_file_comes_from_the_installed_package() -> None:
    path = local_model_path()
    assert path.name == "SmolLM2-135M-Instruct.Q4_1.gguf"
    assert path.stat().st_size > 90_000_000


def test_the_command_serves_on_loopback_with_the_prompt_cache() -> None:
    command = server_command(8123, seed=5, threads=2)
    assert command[:3] == [sys.executable, "-m", "cpartnr.llm.server"]
    flags = dict(zip(command[4::2], command[5::2], strict=True))
    assert flags["--host"] == HOST == "127.0.0.1" and flags["--port"] == "8123"
    assert flags["--model_alias"] == LOCAL_MODEL and flags["--seed"] == "5"
    assert flags["--cache"] == "True" and flags["--n_threads"] == "2"
    assert flags["--logits_all"] == "False"  # the last token's logits only
    assert flags["--n_batch"] == flags["--n_ubatch"] == "64"


def test_threads_default_to_the_cores_the_process_may_use() -> None:
    code = (
        "import os; from cpartnr.llm.server import server_command, usable_cores; "
        "os.sched_setaffinity(0, {min(os.sched_getaffinity(0))}); "
        "c = server_command(1); print(usable_cores(), c[c.index('--n_threads') + 1])"
    )
    one = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert one.stdout.split() == ["1", "1"]  # whatever os.cpu_count() says
    flags = server_command(8123)
    assert flags[flags.index("--n_threads_batch") + 1] == str(len(os.sched_getaffinity(0)))


def test_a_free_port_can_be_bound() -> None:
    with socket.socket() as sock:
        sock.bind((HOST, free_port()))


async def test_a_server_that_exits_at_once_is_an_llm_error_with_its_log() -> None:
    server = LocalServer(port=free_port())
    server.command = [sys.executable, "-c", "import sys; print('no model here'); sys.exit(3)"]
    with pytest.raises(LLMError, match=r"exited with code 3 \(its last output: no model here\)"):
        await server.start()
    await server.stop()


async def test_a_server_that_never_answers_times_out_and_is_stopped() -> None:
    server = LocalServer(port=free_port(), startup_timeout_s=0.5)
    server.command = [sys.executable, "-c", "import time; time.sleep(60)"]
    with pytest.raises(LLMError, match="no answer in"):
        await server.start()
    assert server._proc is None


def test_local_options_default_to_few_requests_and_short_answers() -> None:
    local = LLMOptions(local=True)
    assert (local.max_in_flight, local.max_tokens) == (LOCAL_IN_FLIGHT, LOCAL_MAX_TOKENS)
    assert local.context_limit == LOCAL_N_CTX and LLMOptions().context_limit is None
    assert LLMOptions(context_tokens=8192).context_limit == 8192
    chosen = LLMOptions(local=True, max_in_flight=9, max_tokens=10)
    assert (chosen.max_in_flight, chosen.max_tokens) == (9, 10)
