"""A tiny OpenAI-compatible stub server that answers after a fixed delay.

It runs in its own process on 127.0.0.1 (``python -m cpartnr.bench.stub_server --port P
--delay-ms L``; ``--port 0`` picks a free port) and prints ``listening on PORT`` once it
accepts connections, so that the ``llm-pipeline`` benchmark measures the client and the
driver, not the server. It serves ``GET /v1/models``, ``POST /v1/chat/completions`` and
``POST /v1/completions`` over HTTP/1.1 with keep-alive, and always answers with the same
ReAct completion. ``GET /stats`` tells how many completions it has answered and the most
it held at once (its own view of the calls in flight); ``GET /stats?reset=1`` also starts
both counts afresh. It stops by itself after ``--lifetime-s`` seconds, so a benchmark that
dies cannot leave it running for long. Pure asyncio, no dependencies.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import subprocess
import sys
import time
import urllib.request
from types import TracebackType

ANSWER = "Thought: I wait for my partner.\nWait[]"


class _Stats:
    """Completions answered, and the most held at once (one instance per server)."""

    def __init__(self) -> None:
        self.answered = 0
        self.in_flight = 0
        self.max_in_flight = 0

    def as_dict(self) -> dict[str, object]:
        return {
            "answered": self.answered,
            "in_flight": self.in_flight,
            "max_in_flight": self.max_in_flight,
        }


def _body(path: str, request: bytes) -> dict[str, object]:
    created = int(time.time())
    usage = {"prompt_tokens": max(1, len(request) // 4), "completion_tokens": 9}
    usage["total_tokens"] = usage["prompt_tokens"] + usage["completion_tokens"]
    if path.endswith("/models"):
        return {"object": "list", "data": [{"id": "stub", "object": "model"}]}
    if path.endswith("/chat/completions"):
        choice: dict[str, object] = {
            "index": 0,
            "message": {"role": "assistant", "content": ANSWER},
            "finish_reason": "stop",
        }
        return {
            "id": "stub",
            "object": "chat.completion",
            "created": created,
            "model": "stub",
            "choices": [choice],
            "usage": usage,
        }
    return {
        "id": "stub",
        "object": "text_completion",
        "created": created,
        "model": "stub",
        "choices": [{"index": 0, "text": ANSWER, "finish_reason": "stop"}],
        "usage": usage,
    }


async def _handle(
    reader: asyncio.StreamReader, writer: asyncio.StreamWriter, delay_s: float, stats: _Stats
) -> None:
    try:
        while True:
            head = await reader.readuntil(b"\r\n\r\n")
            lines = head.decode("latin-1").split("\r\n")
            method, path, _ = lines[0].split(" ", 2)
            length = 0
            for line in lines[1:]:
                if line.lower().startswith("content-length:"):
                    length = int(line.split(":", 1)[1])
            request = await reader.readexactly(length) if length else b""
            if method == "POST":
                stats.in_flight += 1
                stats.max_in_flight = max(stats.max_in_flight, stats.in_flight)
                try:
                    await asyncio.sleep(delay_s)
                finally:
                    stats.in_flight -= 1
                stats.answered += 1
            if path.startswith("/stats"):
                doc = stats.as_dict()
                if "reset" in path:
                    stats.max_in_flight = stats.in_flight
                    stats.answered = 0
            else:
                doc = _body(path, request)
            payload = json.dumps(doc).encode()
            writer.write(
                b"HTTP/1.1 200 OK\r\nContent-Type: application/json\r\n"
                + f"Content-Length: {len(payload)}\r\n\r\n".encode()
                + payload
            )
            await writer.drain()
    except (asyncio.IncompleteReadError, ConnectionError, ValueError):
        pass
    finally:
        writer.close()


async def serve(port: int, delay_ms: float, lifetime_s: float = 900.0) -> None:
    """Serve until cancelled or until ``lifetime_s`` seconds have passed."""
    delay_s = delay_ms / 1000.0
    stats = _Stats()

    async def handler(r: asyncio.StreamReader, w: asyncio.StreamWriter) -> None:
        await _handle(r, w, delay_s, stats)

    server = await asyncio.start_server(handler, "127.0.0.1", port, backlog=1024)
    # The first line on stdout says the server is ready, and on which port (--port 0 picks one).
    print(f"listening on {server.sockets[0].getsockname()[1]}", flush=True)
    async with server:
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(server.serve_forever(), timeout=lifetime_s)


class StubProcess:
    """The stub server in a child process, as a context manager.

    Args:
        delay_ms: how long every completion takes.
        lifetime_s: the child stops by itself after this long.

    Attributes:
        url: the base URL (``http://127.0.0.1:PORT/v1``), set once the child is ready.
    """

    def __init__(self, delay_ms: float, lifetime_s: float = 900.0) -> None:
        self.delay_ms = delay_ms
        self.lifetime_s = lifetime_s
        self.url = ""
        self._proc: subprocess.Popen[str] | None = None

    def __enter__(self) -> StubProcess:
        cmd = [sys.executable, "-m", "cpartnr.bench.stub_server", "--port", "0"]
        cmd += ["--delay-ms", str(self.delay_ms), "--lifetime-s", str(self.lifetime_s)]
        self._proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
        assert self._proc.stdout is not None
        line = self._proc.stdout.readline()
        if not line.startswith("listening on "):
            self.__exit__(None, None, None)
            raise RuntimeError(f"the stub server did not start (said {line!r})")
        self.url = f"http://127.0.0.1:{int(line.split()[-1])}/v1"
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        proc, self._proc = self._proc, None
        if proc is None:
            return
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        if proc.stdout is not None:
            proc.stdout.close()

    def stats(self, reset: bool = False) -> dict[str, int]:
        """The server's counts (answered, in_flight, max_in_flight); optionally reset them."""
        base = self.url.removesuffix("/v1")
        with urllib.request.urlopen(f"{base}/stats{'?reset=1' if reset else ''}", timeout=10) as r:
            data: dict[str, int] = json.loads(r.read())
        return data


def main() -> None:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--port", type=int, default=0)
    parser.add_argument("--delay-ms", type=float, default=200.0)
    parser.add_argument("--lifetime-s", type=float, default=900.0)
    args = parser.parse_args()
    asyncio.run(serve(args.port, args.delay_ms, args.lifetime_s))


if __name__ == "__main__":
    main()
