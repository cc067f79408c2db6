"""The browser of the HTML tests: Debian's Chromium, headless, with nothing going out."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

CHROMIUM = Path("/usr/bin/chromium")
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
NEEDS_CHROMIUM = pytest.mark.skipif(
    not CHROMIUM.exists(),
    reason="Debian's chromium is not installed at /usr/bin/chromium (make browser installs it)",
)


def launch(playwright: Any) -> Any:
    """Chromium from a ``sync_playwright()`` context (the caller closes it)."""
    return playwright.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
