"""A real OpenAI-compatible HTTP server on 127.0.0.1 whose faults a test sets.

It runs in a thread of the test process (``with Misbehaving(models=["m"]) as server:``),
lists ``models`` at ``GET /v1/models`` (or answers it with ``models_status``), answers
chat completions with ``chat_status`` while that is set, and keeps every request body
and its headers, so a test can check what the client asked. Otherwise each completion
request takes the next of ``answers`` (the last one repeats):

- ``good``: ``answer``, ended by ``finish_reason``;
- ``null``, ``empty``, ``length``: a tool-call answer with null content, an empty one,
  one cut by ``max_tokens``;
- ``big``: a 10 MB answer with its Content-Length; ``chunked``: the same, chunked;
  ``close``: the same, delimited by closing the connection;
- ``bomb``: a small gzip body that inflates to ``BOMB_BYTES`` (issue 28);
- ``401``: a refusal that quotes the request's Authorization header and api_key field.
"""

from __future__ import annotations

import contextlib
import json
import threading
import zlib
from collections.abc import Sequence
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from types import TracebackType
from typing import Any

ANSWER = "Thought: I wait for my partner.\nWait[]"
GOOD = ANSWER
BIG_BYTES = 10 * 1024 * 1024
BOMB_BYTES = 256 * 1024 * 1024


def _completion(content: str | None, finish: str = "stop") -> bytes:
    message: dict[str, Any] = {"role": "assistant", "content": content}
    if content is None:
        message["tool_calls"] = [
            {"id": "1", "type": "function", "function": {"name": "Wait", "arguments": "{}"}}
        ]
    choice = {"index": 0, "message": message, "finish_reason": finish}
    return json.dumps(
        {"choices": [choice], "usage": {"prompt_tokens": 10, "completion_tokens": 9}}
    ).encode()


def _bomb() -> bytes:
    """gzip of a JSON answer padded with BOMB_BYTES spaces (about 250 KB compressed)."""
    packer = zlib.compressobj(9, zlib.DEFLATED, 16 + zlib.MAX_WBITS)
    head = b'{"choices": [{"index": 0, "message": {"role": "assistant", "content": "x"}}]'
    out = [packer.compress(head)]
    block = b" " * (1 << 20)
    for _ in range(BOMB_BYTES >> 20):
        out.append(packer.compress(block))
    out.append(packer.compress(b"}"))
    out.append(packer.flush())
    return b"".join(out)


class _QuietServer(ThreadingHTTPServer):
    """A client that hangs up mid-answer (the point of some tests) is not an error here."""

    daemon_threads = True

    def handle_error(self, request: object, client_address: object) -> None:
        """Quiet."""


class Misbehaving:
    """The server; its attributes may be read and changed while it runs."""

    def __init__(
        self,
        models: Sequence[str] = ("m",),
        answer: str = ANSWER,
        answers: Sequence[str] = ("good",),
    ) -> None:
        self.models = list(models)
        self.answer = answer
        self.answers = list(answers)
        self.models_status = 200
        self.chat_status = 200
        self.finish_reason = "stop"
        self.posts = 0
        self.bodies: list[dict[str, Any]] = []
        self.seen_headers: list[dict[str, str]] = []
        self._lock = threading.Lock()
        self._bomb: bytes | None = None
        owner = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def log_message(self, format: str, *args: object) -> None:
                """Quiet."""

            def _send(
                self, status: int, data: bytes, headers: dict[str, str] | None = None
            ) -> None:
                headers = headers or {}
                self.send_response(status)
                self.send_header("Content-Type", "application/json")
                for name, value in headers.items():
                    self.send_header(name, value)
                if "Transfer-Encoding" not in headers and "Connection" not in headers:
                    self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

            def _json(self, status: int, body: dict[str, Any]) -> None:
                self._send(status, json.dumps(body).encode())

            def do_GET(self) -> None:
                if owner.models_status != 200:
                    self._json(owner.models_status, {"error": "no"})
                    return
                self._json(200, {"object": "list", "data": [{"id": m} for m in owner.models]})

            def do_POST(self) -> None:
                length = int(self.headers.get("Content-Length") or 0)
                body = json.loads(self.rfile.read(length) or b"{}")
                with owner._lock:
                    owner.bodies.append(body)
                    owner.seen_headers.append(dict(self.headers.items()))
                    kind = owner.answers[min(owner.posts, len(owner.answers) - 1)]
                    owner.posts += 1
                if owner.chat_status != 200:
                    self._json(owner.chat_status, {"error": "server fault"})
                elif kind == "good":
                    self._send(200, _completion(owner.answer, owner.finish_reason))
                elif kind == "null":
                    self._send(200, _completion(None, "tool_calls"))
                elif kind == "empty":
                    self._send(200, _completion(""))
                elif kind == "length":
                    self._send(200, _completion("Thought: I will first go to the", "length"))
                elif kind == "big":
                    self._send(200, _completion("x" * BIG_BYTES))
                elif kind == "chunked":
                    self._chunked(_completion("x" * BIG_BYTES))
                elif kind == "close":
                    self.close_connection = True
                    with contextlib.suppress(OSError):
                        self._send(200, _completion("x" * BIG_BYTES), {"Connection": "close"})
                elif kind == "bomb":
                    if owner._bomb is None:
                        owner._bomb = _bomb()
                    self._send(200, owner._bomb, {"Content-Encoding": "gzip"})
                elif kind == "401":
                    quoted = self.headers.get("Authorization", "")
                    extra = body.get("api_key", "")
                    text = f"invalid key: {quoted}; api_key={extra}; Authorization: {quoted}"
                    self._json(401, {"error": {"message": text}})
                else:
                    raise AssertionError(kind)

            def _chunked(self, data: bytes) -> None:
                self.send_response(200)
                self.send_header("Transfer-Encoding", "chunked")
                self.end_headers()
                try:
                    for i in range(0, len(data), 65536):
                        part = data[i : i + 65536]
                        self.wfile.write(f"{len(part):x}\r\n".encode() + part + b"\r\n")
                    self.wfile.write(b"0\r\n\r\n")
                except OSError:
                    pass  # the client hung up once it had seen enough

        self._server = _QuietServer(("127.0.0.1", 0), Handler)
        self._thread = threading.Thread(target=self._server.serve_forever, daemon=True)

    @property
    def url(self) -> str:
        """The base URL (with ``/v1``)."""
        return f"http://127.0.0.1:{self._server.server_address[1]}/v1"

    def __enter__(self) -> Misbehaving:
        self._thread.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self._server.shutdown()
        self._server.server_close()
