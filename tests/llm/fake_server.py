"""A stand-in for the embedded server's process: it answers like llama-cpp-python, then dies.

``python fake_server.py PORT MODE``: it serves ``/v1/models``, ``/v1/completions`` (the
self-check) and ``/extras/tokenize/count``; MODE ``segv`` kills itself with SIGSEGV on
the first chat completion, as a llama.cpp built for another CPU does; ``segv-now`` dies
before it listens.
"""

from __future__ import annotations

import json
import os
import signal
import sys
from http.server import BaseHTTPRequestHandler, HTTPServer


class Handler(BaseHTTPRequestHandler):
    """The routes of the fake server."""

    def log_message(self, format: str, *args: object) -> None:
        """Quiet."""

    def _send(self, body: dict[str, object]) -> None:
        data = json.dumps(body).encode()
        self.send_response(200)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        self.wfile.write(data)

    def do_GET(self) -> None:
        """``/v1/models``."""
        self._send({"data": [{"id": "fake"}]})

    def do_POST(self) -> None:
        """The self-check, token counts, and the chat completion that crashes."""
        length = int(self.headers.get("Content-Length") or 0)
        body = json.loads(self.rfile.read(length) or b"{}")
        if self.path == "/extras/tokenize/count":
            self._send({"count": len(body["input"]) // 4 + 1})
        elif self.path == "/v1/completions":
            self._send({"choices": [{"text": "!", "finish_reason": "length"}], "usage": {}})
        else:
            print("llama_decode: about to crash", flush=True)
            os.kill(os.getpid(), signal.SIGSEGV)


def main() -> None:
    """Serve on 127.0.0.1:PORT in the given mode."""
    port, mode = int(sys.argv[1]), sys.argv[2]
    if mode == "segv-now":
        os.kill(os.getpid(), signal.SIGSEGV)
    HTTPServer(("127.0.0.1", port), Handler).serve_forever()


if __name__ == "__main__":
    main()
