"""A participant's tab without a browser: the page's websocket, driven from a test.

The page itself (tests/web/test_web_browser.py) does nothing else: it shows the screen the
server pushes and sends back the answer with the screen's number.
"""

from __future__ import annotations

import json
import os
import re
import socket
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from websockets.sync.client import connect

ROOT = Path(__file__).resolve().parents[2]
URL = re.compile(r"(P\w+|agent_\d): (http://\S+)|open (http://\S+)")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def ws_url(page_url: str) -> str:
    base, _, token = page_url.partition("?token=")
    return base.replace("http://", "ws://") + "/ws?token=" + token


class Tab:
    """One open page of a session: it receives screens and answers them."""

    def __init__(self, page_url: str, timeout: float = 30.0) -> None:
        self.timeout = timeout
        deadline = time.monotonic() + timeout
        while True:
            try:
                self.ws = connect(ws_url(page_url), open_timeout=timeout).__enter__()
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
        self.screens: list[dict[str, Any]] = []

    def next(self, screen: str | None = None) -> dict[str, Any]:
        """The next screen pushed (of that kind, skipping the others)."""
        while True:
            data = json.loads(self.ws.recv(timeout=self.timeout))
            self.screens.append(data)
            if screen is None or data["screen"] == screen:
                return data

    def answer(self, shown: dict[str, Any], **message: Any) -> None:
        self.ws.send(json.dumps({"seq": shown["seq"], "epoch": shown["epoch"], **message}))

    def act(self, shown: dict[str, Any], action: str) -> None:
        self.answer(shown, type="action", action=action)

    def close(self) -> None:
        self.ws.close()


def env(cache: Path) -> dict[str, str]:
    out = dict(os.environ)
    out["PYTHONPATH"] = str(ROOT) + os.pathsep + out.get("PYTHONPATH", "")
    out["CPARTNR_CACHE_DIR"] = str(cache)
    out["PYTHONUNBUFFERED"] = "1"
    return out


def start(
    args: Sequence[str], cache: Path, urls: int
) -> tuple[subprocess.Popen[str], dict[str, str]]:
    """Start ``cpartnr ARGS`` and read the URLs it announces (by participant or agent)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "cpartnr", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env(cache),
        cwd=ROOT,
    )
    found: dict[str, str] = {}
    assert proc.stdout is not None
    seen = []
    while len(found) < urls:
        line = proc.stdout.readline()
        if not line:
            raise AssertionError(f"cpartnr ended before announcing its URLs: {''.join(seen)}")
        seen.append(line)
        match = URL.search(line)
        if match:
            key = match.group(1) or line.split(" ")[0]
            found[key] = match.group(2) or match.group(3)
    return proc, found


def finish(proc: subprocess.Popen[str], timeout: float = 60.0) -> str:
    out, _ = proc.communicate(timeout=timeout)
    return out


def bot(agent: Any, idle_s: float = 10.0) -> Any:
    """A browser agent whose page a thread answers: Wait at the first decision, then Done.

    The thread keeps the session's tab open until no screen came for ``idle_s`` seconds.
    """
    import threading

    url = agent.hub.url(agent.session)

    def answer() -> None:
        tab = Tab(url, timeout=idle_s)
        try:
            while True:
                screen = tab.next()
                if screen["screen"] == "decision":
                    tab.act(screen, "Wait[]" if screen["step"] == 0 else "Done[]")
        except (TimeoutError, OSError):
            pass
        finally:
            tab.close()

    threading.Thread(target=answer, daemon=True).start()
    return agent
