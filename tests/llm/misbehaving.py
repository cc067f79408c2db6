"""A real OpenAI-compatible HTTP server on 127.0.0.1 whose faults a test sets.

It runs in a thread of the test process (``with Misbehaving(models=["m"]) as server:``),
lists ``models`` at ``GET /v1/models`` (or answers it with ``models_status``), answers
chat completions with ``answer`` (or with ``chat_status`` while that is set), and keeps
every request body it was sent, so a test can check what the client asked.
"""

from __future__ import annotations

import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from types import TracebackType
from typing import Any

ANSWER = "Thought: I wait for my partner.\nWait[]"


class Misbehaving:
    """The server; its attributes may change while it runs."""

    def __init__(self, models: list[str], answer: str = ANSWER) -> None:
        self.models = models
        self.answer = answer
        self.models_status = 200
        self.chat_status = 200
        self.finish_reason = "stop"
        self.bodies: list[dict[str, Any]] = []
        self._lock = threading.Lock()
        owner = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, format: str, *args: object) -> None:
                """Quiet."""

            def _send(self, status: int, body: dict[str, Any]) -> None:
                data = json.dumps(body).encode()
                self.send_response(status)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

            def do_GET(self) -> None:
                if owner.models_status != 200:
                    self._send(owner.models_status, {"error": "no"})
                    return
                self._send(200, {"object": "list", "data": [{"id": m} for m in owner.models]})

            def do_POST(self) -> None:
                length = int(self.headers.get("Content-Length") or 0)
                body = json.loads(self.rfile.read(length) or b"{}")
                with owner._lock:
                    owner.bodies.append(body)
                if owner.chat_status != 200:
                    self._send(owner.chat_status, {"error": "server fault"})
                    return
                message = {"role": "assistant", "content": owner.answer}
                choice = {"index": 0, "message": message, "finish_reason": owner.finish_reason}
                usage = {"prompt_tokens": 10, "completion_tokens": 9}
                self._send(200, {"choices": [choice], "usage": usage})

        self._server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self._server.daemon_threads = True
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
