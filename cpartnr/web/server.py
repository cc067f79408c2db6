"""The web server: a Starlette app served by uvicorn in a thread of its own.

Two endpoints per session and nothing else: ``GET /s/<session>?token=...`` (the page: one
HTML document with its script and style inline) and the websocket
``/s/<session>/ws?token=...`` that pushes the session's screens and takes the answers. A
request without the session's token gets 403; a session that does not exist gets 403
too (an unknown id and a wrong token look the same). No other path answers. The page's
Content Security Policy lets only its own script run (by hash) and connect only back to
this server.

:class:`Hub` runs the server in a daemon thread with its own event loop, so the sessions
stay up across the episodes of a sweep (each ``asyncio.run`` of the runner is separate);
agents reach a session with :meth:`Hub.call`, which runs a coroutine on that loop.
"""

from __future__ import annotations

import asyncio
import atexit
import base64
import concurrent.futures
import hashlib
import json
import secrets
import sys
import threading
import time
from collections.abc import Coroutine
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

from cpartnr.errors import CpartnrError
from cpartnr.view.html import embed_json, with_plan
from cpartnr.web.session import Session

if TYPE_CHECKING:
    import uvicorn
    from starlette.applications import Starlette

ASSETS = Path(__file__).resolve().parent / "assets"
LOOPBACK = ("127.0.0.1", "localhost", "::1")
MAX_MESSAGE_BYTES = 64 * 1024
T = TypeVar("T")


@cache
def _asset(name: str) -> str:
    return (ASSETS / name).read_text(encoding="utf-8")


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def page_html(session: Session, host_header: str) -> str:
    """The participant's page for one session (no data of the episode: that comes by socket)."""
    code = with_plan(_asset("play.js"))
    digest = base64.b64encode(hashlib.sha256(code.encode("utf-8")).digest()).decode("ascii")
    # Only the page's own socket: the server's address as the browser named it.
    where = "".join(ch for ch in host_header if ch.isalnum() or ch in ".:-[]") or "127.0.0.1"
    policy = (
        "default-src 'none'; style-src 'unsafe-inline'; img-src data:; "
        f"script-src 'sha256-{digest}'; connect-src ws://{where} wss://{where}; "
        "base-uri 'none'; form-action 'none'; frame-ancestors 'none'"
    )
    boot = {"ws": f"/s/{session.session_id}/ws?token={session.token}"}
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f'<meta http-equiv="Content-Security-Policy" content="{policy}">\n'
        '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        '<meta name="referrer" content="no-referrer">\n<link rel="icon" href="data:,">\n'
        f"<title>{_escape(session.title)}</title>\n<style>\n{_asset('play.css')}</style>\n"
        '</head>\n<body>\n<main id="app" data-screen="connecting"><p>Connecting…</p></main>\n'
        '<div id="status">connecting</div>\n'
        f'<script type="application/json" id="boot">{embed_json(boot)}</script>\n'
        f"<script>{code}</script>\n</body>\n</html>\n"
    )


def _allowed(session: Session | None, token: str | None) -> bool:
    if session is None or not token:
        return False
    return secrets.compare_digest(session.token.encode(), token.encode())


def make_app(sessions: dict[str, Session]) -> Starlette:
    """The Starlette app over a live dict of sessions by id."""
    from starlette.applications import Starlette
    from starlette.requests import Request
    from starlette.responses import HTMLResponse, PlainTextResponse, Response
    from starlette.routing import Route, WebSocketRoute
    from starlette.websockets import WebSocket, WebSocketDisconnect

    headers = {
        "Cache-Control": "no-store",
        "X-Content-Type-Options": "nosniff",
        "X-Frame-Options": "DENY",
        "Referrer-Policy": "no-referrer",
    }

    async def page(request: Request) -> Response:
        session = sessions.get(request.path_params["sid"])
        if not _allowed(session, request.query_params.get("token")):
            return PlainTextResponse("forbidden", status_code=403, headers=headers)
        assert session is not None
        host = request.headers.get("host", "127.0.0.1")
        return HTMLResponse(page_html(session, host), headers=headers)

    async def socket(websocket: WebSocket) -> None:
        session = sessions.get(websocket.path_params["sid"])
        if not _allowed(session, websocket.query_params.get("token")):
            await websocket.close(code=1008)  # before accept: the handshake gets 403
            return
        assert session is not None
        await websocket.accept()
        session.sockets.add(websocket)
        try:
            await websocket.send_text(session.payload())
            while True:
                text = await websocket.receive_text()
                try:
                    message = json.loads(text)
                except ValueError:
                    continue
                if isinstance(message, dict) and not session.answer(message):
                    await websocket.send_text(session.payload())  # a stale tab catches up
        except WebSocketDisconnect:
            pass
        finally:
            session.sockets.discard(websocket)

    routes = [Route("/s/{sid}", page), WebSocketRoute("/s/{sid}/ws", socket)]
    return Starlette(routes=routes)


def _websocket_impl() -> str:
    """The websocket protocol of uvicorn: the sans-I/O one where this uvicorn has it."""
    import importlib.util

    sansio = importlib.util.find_spec("uvicorn.protocols.websockets.websockets_sansio_impl")
    return "websockets-sansio" if sansio is not None else "websockets"


class Hub:
    """The server of one process and address, and the sessions it serves.

    Args:
        host: the address to listen on (127.0.0.1 unless the participant is elsewhere).
        port: the port (0: any free port; :attr:`port` is then the one bound).
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 8765) -> None:
        self.host = host
        self.port = port
        self.sessions: dict[str, Session] = {}
        self.loop: asyncio.AbstractEventLoop | None = None
        self._server: uvicorn.Server | None = None
        self._thread: threading.Thread | None = None
        self._failed: BaseException | None = None
        self.farewell = ("The episode is over", "Thank you. You can close this tab.")
        """What open pages are told when the process ends (title, text)."""

    @property
    def running(self) -> bool:
        """Whether the server thread is up."""
        return self._thread is not None and self._thread.is_alive()

    def start(self, timeout: float = 15.0) -> Hub:
        """Start serving (once); raise if the address cannot be bound.

        Raises:
            CpartnrError: the web extra is missing, or the port is taken.
        """
        if self.running:
            return self
        try:
            import uvicorn
        except ImportError:
            raise CpartnrError(
                "the browser agent needs the web extra: pip install 'cpartnr[web]'"
            ) from None
        self._check_free()
        config = uvicorn.Config(
            make_app(self.sessions),
            host=self.host,
            port=self.port,
            log_level="warning",
            access_log=False,
            ws=_websocket_impl(),
            lifespan="off",
            ws_max_size=MAX_MESSAGE_BYTES,
            ws_ping_interval=10.0,
        )
        server = uvicorn.Server(config)
        self._server = server

        def serve() -> None:
            loop = asyncio.new_event_loop()
            self.loop = loop
            try:
                loop.run_until_complete(server.serve())
            except BaseException as exc:  # reported to the starting thread
                self._failed = exc
            finally:
                loop.close()

        self._thread = threading.Thread(target=serve, name="cpartnr-web", daemon=True)
        self._thread.start()
        deadline = time.monotonic() + timeout
        while not server.started:
            if not self._thread.is_alive() or time.monotonic() > deadline:
                raise CpartnrError(
                    f"the web server cannot listen on {self.host}:{self.port} "
                    "(is the port in use? choose another one)"
                )
            time.sleep(0.01)
        if self.port == 0:
            self.port = server.servers[0].sockets[0].getsockname()[1]
        atexit.register(self.finish)
        if self.host not in LOOPBACK:
            print(
                f"note: listening on {self.host}:{self.port}, reachable from other machines "
                "(give them this machine's address in place of 127.0.0.1); each URL carries "
                "its participant's token",
                file=sys.stderr,
            )
        return self

    def _check_free(self) -> None:
        """Refuse a taken address in one sentence (before uvicorn logs its own lines)."""
        import socket

        family = socket.AF_INET6 if ":" in self.host else socket.AF_INET
        with socket.socket(family, socket.SOCK_STREAM) as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                probe.bind((self.host, self.port))
            except OSError as exc:
                raise CpartnrError(
                    f"the web server cannot listen on {self.host}:{self.port} ({exc.strerror}); "
                    "choose another port (--port, or --human-option port=N for run)"
                ) from None

    def add(self, session: Session) -> Session:
        """Serve a session (one id once; the same id again returns the one served)."""
        return self.sessions.setdefault(session.session_id, session)

    def url(self, session: Session) -> str:
        """The session's address with its token (what the participant opens)."""
        host = "127.0.0.1" if self.host in ("0.0.0.0", "::") else self.host
        return f"http://{host}:{self.port}/s/{session.session_id}?token={session.token}"

    def call(self, coro: Coroutine[object, None, T]) -> concurrent.futures.Future[T]:
        """Run a coroutine on the server's loop (sessions live there)."""
        if self.loop is None:
            coro.close()
            raise RuntimeError("the hub is not started")
        return asyncio.run_coroutine_threadsafe(coro, self.loop)

    async def run(self, coro: Coroutine[object, None, T]) -> T:
        """Await a coroutine on the server's loop from another loop."""
        return await asyncio.wrap_future(self.call(coro))

    def finish(self) -> None:
        """Tell every open session (not on a notice) that the server stops (at its exit)."""
        if not self.running or self.loop is None:
            return
        notice = {"screen": "message", "title": self.farewell[0], "text": self.farewell[1]}
        for session in list(self.sessions.values()):
            if session.screen.get("screen") != "message":
                try:
                    self.call(session.show(notice)).result(timeout=5)
                except Exception:  # a loop that is going down: nothing more to tell
                    return

    def stop(self) -> None:
        """Stop serving and wait for the thread."""
        if self._server is not None:
            self._server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout=10)
        self._thread = None
        _HUBS.pop((self.host, self.port), None)


_HUBS: dict[tuple[str, int], Hub] = {}
_LOCK = threading.Lock()


def hub_at(host: str = "127.0.0.1", port: int = 8765) -> Hub:
    """The process's hub for an address, started on first use."""
    with _LOCK:
        found = _HUBS.get((host, port))
        if found is None or not found.running:
            found = Hub(host, port).start()
            _HUBS[(host, found.port)] = found
            _HUBS[(host, port)] = found
        return found
