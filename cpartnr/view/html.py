"""One self-contained HTML page: inline CSS and script, the data as a JSON block.

The data goes into ``<script type="application/json">`` with ``<``, ``>`` and ``&``
escaped as JSON unicode escapes, so no text in it can close the block; the page reads it
with ``JSON.parse`` and puts every text in with ``textContent``. A Content Security Policy
lets only the page's own script run (by its hash) and forbids every network request.
"""

from __future__ import annotations

import base64
import hashlib
import json
from functools import cache
from pathlib import Path

ASSETS = Path(__file__).resolve().parent / "assets"


@cache
def _asset(name: str) -> str:
    return (ASSETS / name).read_text(encoding="utf-8")


PLAN_ASSET = "plan.js"
"""The script every page with a floor plan starts with (the viewer's and the web agent's)."""


def with_plan(code: str) -> str:
    """A page's own script with :data:`PLAN_ASSET` in front: one script, so one CSP hash."""
    return _asset(PLAN_ASSET) + code


def embed_json(data: object) -> str:
    """JSON that is safe inside a script element (no ``</script>``, no ``<!--``)."""
    text = json.dumps(data, ensure_ascii=False, separators=(",", ":"), allow_nan=False)
    return (
        text.replace("<", "\\u003c")
        .replace(">", "\\u003e")
        .replace("&", "\\u0026")
        .replace("\u2028", "\\u2028")
        .replace("\u2029", "\\u2029")
    )


def _escape_text(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def page(title: str, script: str, data: object) -> str:
    """The whole page: ``script`` is an asset name (``episode.js`` or ``index.js``)."""
    code = with_plan(_asset(script))
    digest = base64.b64encode(hashlib.sha256(code.encode("utf-8")).digest()).decode("ascii")
    policy = (
        "default-src 'none'; style-src 'unsafe-inline'; img-src data:; "
        f"script-src 'sha256-{digest}'; connect-src 'none'; base-uri 'none'; form-action 'none'"
    )
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f'<meta http-equiv="Content-Security-Policy" content="{policy}">\n'
        '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        '<link rel="icon" href="data:,">\n'
        f"<title>{_escape_text(title)}</title>\n<style>\n{_asset('view.css')}</style>\n"
        "</head>\n<body>\n"
        f'<script type="application/json" id="data">{embed_json(data)}</script>\n'
        f"<script>{code}</script>\n</body>\n</html>\n"
    )
