"""A driver killed with SIGKILL leaves no child behind: the embedded server's process too."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FAKE = ROOT / "tests" / "llm" / "fake_server.py"
DRIVER = f"""
import asyncio, sys
sys.path.insert(0, {str(ROOT)!r})
from cpartnr.llm.server import LocalServer, free_port

async def main():
    port = free_port()
    server = LocalServer(port=port, command=[sys.executable, {str(FAKE)!r}, str(port), "serve"])
    await server.start()
    print(server._proc.pid, flush=True)
    await asyncio.sleep(600)

asyncio.run(main())
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="prctl is Linux's")
def test_the_embedded_servers_process_dies_with_a_killed_driver() -> None:
    driver = subprocess.Popen(
        [sys.executable, "-c", DRIVER], stdout=subprocess.PIPE, text=True, start_new_session=True
    )
    try:
        assert driver.stdout is not None
        child = int(driver.stdout.readline())
        assert Path(f"/proc/{child}").exists()
        driver.kill()
        driver.wait()
        time.sleep(2.0)
        stat = Path(f"/proc/{child}/stat")
        alive = stat.exists() and stat.read_text().rsplit(")", 1)[1].split()[0] != "Z"
        if alive:
            os.kill(child, signal.SIGKILL)
        assert not alive
    finally:
        if driver.poll() is None:
            driver.kill()
