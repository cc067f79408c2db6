"""``cpartnr llm serve`` on a busy port (issue 28, finding 12).

It printed "serving ... at http://127.0.0.1:P/v1" (its readiness check reached the other
server), then exited 3 without a word.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from cpartnr.llm.server import listener_owned_by
from tests.llm.misbehaving import Misbehaving

ROOT = Path(__file__).resolve().parents[2]


def test_a_busy_port_is_refused_in_one_sentence() -> None:
    with Misbehaving(["smollm2-135m-instruct"], answers=["good"]) as other:
        port = int(other.url.rsplit(":", 1)[1].split("/")[0])
        done = subprocess.run(
            [sys.executable, "-m", "cpartnr", "llm", "serve", "--port", str(port)],
            env={**os.environ, "PYTHONPATH": str(ROOT)},
            capture_output=True,
            text=True,
            timeout=60,
        )
    assert done.returncode == 2, done.stdout + done.stderr
    assert "serving" not in done.stdout
    assert done.stderr == (
        f"error: port {port} on 127.0.0.1 is in use; choose another --port (0 picks a free one)\n"
    )


def test_the_listener_of_a_port_is_told_by_its_process() -> None:
    with Misbehaving(answers=["good"]) as server:
        port = int(server.url.rsplit(":", 1)[1].split("/")[0])
        assert listener_owned_by(os.getpid(), port) is True
        child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
        try:
            assert listener_owned_by(child.pid, port) is False
        finally:
            child.kill()
            child.wait()
