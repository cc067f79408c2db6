"""A tiny OpenAI-compatible stub server that answers after a fixed delay.

It runs in its own process (``python -m cpartnr.bench.stub_server --port P --delay-ms L``)
on 127.0.0.1 so that the ``llm-pipeline`` benchmark measures the client and the driver,
not the server. It serves ``GET /v1/models``, ``POST /v1/chat/completions`` and
``POST /v1/completions`` over HTTP/1.1 with keep-alive, and always answers with the same
ReAct completion. Pure asyncio, no dependencies.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import time

ANSWER = "Thought: I wait for my partner.\nWait[]"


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
    reader: asyncio.StreamReader, writer: asyncio.StreamWriter, delay_s: float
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
                await asyncio.sleep(delay_s)
            payload = json.dumps(_body(path, request)).encode()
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


async def serve(port: int, delay_ms: float) -> None:
    """Serve until cancelled."""
    delay_s = delay_ms / 1000.0

    async def handler(r: asyncio.StreamReader, w: asyncio.StreamWriter) -> None:
        await _handle(r, w, delay_s)

    server = await asyncio.start_server(handler, "127.0.0.1", port, backlog=1024)
    async with server:
        await server.serve_forever()


def main() -> None:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--port", type=int, required=True)
    parser.add_argument("--delay-ms", type=float, default=200.0)
    args = parser.parse_args()
    asyncio.run(serve(args.port, args.delay_ms))


if __name__ == "__main__":
    main()
