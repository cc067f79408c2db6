"""Fixtures of the viewer tests: a played scripted episode and an LLM run on a fake server.

The LLM run is real (``cpartnr run --agents llm``, real prompts, the real client and
engine) against a small OpenAI-compatible HTTP server on 127.0.0.1 that answers ReAct
completions from a fixed cycle; its message holds markup that must stay text.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data"
PAYLOAD = '<script>window.pwned=1</script><img src=x onerror="window.pwned=2">'
LLM_CYCLES = 100
ANSWERS = (
    "Thought: I look around the kitchen first.\nExplore[kitchen_1]",
    f"Thought: I tell my partner. {PAYLOAD}\nSendMessageTool[{PAYLOAD} I am in the kitchen]",
    "Thought: Now the living room.\nNavigate[living_room_1]",
    "Thought: And back to the kitchen.\nNavigate[kitchen_1]",
)
ROBOT_SCRIPT = f"""Navigate[counter_0]
Pick[cup_0]
SendMessageTool[{PAYLOAD}]
Navigate[table_5]
Place[cup_0, on, table_5, None, None]
SendMessageTool[The cup is on the table.]
Done[]
"""


def invoke(*args: str) -> str:
    """Run the CLI in a child process (the browser tests hold an event loop in this one)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-m", "cpartnr", *args], capture_output=True, text=True, env=env
    )
    assert done.returncode == 0, done.stderr
    return done.stdout


class _Handler(BaseHTTPRequestHandler):
    calls = 0

    def do_GET(self) -> None:
        """List the model the runs ask for (the sweep checks it before the first episode)."""
        from cpartnr.llm.local import LOCAL_MODEL

        data = json.dumps({"object": "list", "data": [{"id": LOCAL_MODEL}]}).encode()
        self.send_response(200 if self.path.rstrip("/").endswith("/models") else 404)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        self.wfile.write(data)

    def do_POST(self) -> None:
        """Answer a chat completion with the next answer of the cycle."""
        length = int(self.headers.get("Content-Length", 0))
        body = json.loads(self.rfile.read(length) or b"{}")
        prompt = json.dumps(body.get("messages", ""))
        answer = ANSWERS[_Handler.calls % len(ANSWERS)]
        _Handler.calls += 1
        reply = {
            "id": f"c{_Handler.calls}",
            "object": "chat.completion",
            "model": body.get("model", "fake"),
            "choices": [
                {"index": 0, "finish_reason": "stop",
                 "message": {"role": "assistant", "content": answer}}
            ],
            "usage": {"prompt_tokens": len(prompt) // 4, "completion_tokens": len(answer) // 4,
                      "total_tokens": (len(prompt) + len(answer)) // 4},
        }  # fmt: skip
        data = json.dumps(reply).encode()
        self.send_response(200)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        self.wfile.write(data)

    def log_message(self, *args: object) -> None:
        """Quiet."""


@pytest.fixture(scope="session")
def fake_llm() -> Iterator[str]:
    """The URL of a fake OpenAI-compatible server on 127.0.0.1."""
    server = ThreadingHTTPServer(("127.0.0.1", 0), _Handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}/v1"
    finally:
        server.shutdown()
        server.server_close()


@pytest.fixture(scope="session")
def played(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``cpartnr play --save-events DIR`` of tiny_move under opaque and traceable."""
    root = tmp_path_factory.mktemp("played")
    robot = root / "robot.txt"
    robot.write_text(ROBOT_SCRIPT, encoding="utf-8")
    human = root / "human.txt"
    human.write_text("Navigate[table_5]\nDone[]\n", encoding="utf-8")
    for condition in ("opaque", "traceable"):
        invoke(
            "play", "--scene", str(DATA / "tiny_scene.json"),
            "--episodes", str(DATA / "tiny_episodes.jsonl"), "--episode-id", "tiny_move",
            "--robot", str(robot), "--human", str(human), "--condition", condition,
            "--save-events", str(root / f"run_{condition}"),
        )  # fmt: skip
    return root


@pytest.fixture(scope="session")
def llm_run(tmp_path_factory: pytest.TempPathFactory, fake_llm: str) -> Path:
    """A real 100-cycle LLM run of one val episode under traceable, with event logs."""
    out = tmp_path_factory.mktemp("llm") / "llm_run"
    invoke(
        "run", "--agents", "llm", "--llm", fake_llm, "--episodes", "val_0000",
        "--condition", "traceable", "--max-planning-cycles", str(LLM_CYCLES),
        "--save-events", "--workers", "1", "--out", str(out), "--llm-retries", "0",
    )  # fmt: skip
    return out
