"""One person's session: the screen they see now, and the answer it waits for.

A session lives on the web server's event loop (:mod:`cpartnr.web.server`). Whatever
plays the episode (a :class:`~cpartnr.web.agent.BrowserAgent`, the study's driver) puts a
screen with :meth:`Session.ask` and awaits the answer; every open tab of the session gets
the screen pushed over its websocket, and the first answer that names the screen's number
wins (a second click, a stale tab, a replayed message are ignored). A tab that opens later,
or reconnects after a lost connection, gets the current screen at once: the session, not
the tab, holds the state.
"""

from __future__ import annotations

import asyncio
import secrets
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from cpartnr.jsontypes import JSONLike, JSONLikeObject, JSONObject


class Socket(Protocol):
    """What a session needs of a websocket: send one JSON text."""

    async def send_text(self, data: str) -> None:
        """Send one text frame."""


def new_token() -> str:
    """A random per-participant token (URL-safe, 128 bits)."""
    return secrets.token_urlsafe(16)


@dataclass
class Session:
    """One person's screens and answers.

    Attributes:
        session_id: the URL's session part (a participant id, or ``agent_1`` for play).
        token: the secret the URL carries; requests without it get 403.
        title: the page's title.
    """

    session_id: str
    token: str = field(default_factory=new_token)
    title: str = "cpartnr"
    seq: int = 0
    epoch: str = field(default_factory=lambda: secrets.token_hex(4))
    """This server's run of the session: an answer to a screen of an earlier run (a tab
    that outlived a restart) never matches, whatever its number."""
    screen: dict[str, JSONLike] = field(default_factory=lambda: {"screen": "wait", "seq": 0})
    shown_at: float = 0.0
    sockets: set[Socket] = field(default_factory=set)
    _answer: asyncio.Future[JSONObject] | None = None

    async def show(self, screen: JSONLikeObject) -> int:
        """Put a screen that waits for no answer (a waiting page); its number."""
        self.seq += 1
        self.screen = {**screen, "seq": self.seq, "epoch": self.epoch}
        self.shown_at = time.monotonic()
        self._answer = None
        await self.broadcast()
        return self.seq

    async def ask(self, screen: JSONLikeObject) -> tuple[JSONObject, float]:
        """Put a screen and wait for its answer; the answer and the wall seconds it took."""
        await self.show(screen)
        future: asyncio.Future[JSONObject] = asyncio.get_running_loop().create_future()
        self._answer = future
        started = self.shown_at
        answer = await future
        return answer, time.monotonic() - started

    def answer(self, message: JSONObject) -> bool:
        """Take an answer from a tab; whether it answered the current screen."""
        future = self._answer
        current = (self.seq, self.epoch)
        if future is None or future.done() or (message.get("seq"), message.get("epoch")) != current:
            return False
        self._answer = None
        future.set_result(message)
        return True

    def payload(self) -> str:
        """The current screen as the websocket sends it."""
        import json

        return json.dumps(self.screen, ensure_ascii=False, allow_nan=False)

    async def broadcast(self) -> None:
        """Push the current screen to every open tab (a dead socket is dropped)."""
        text = self.payload()
        for socket in list(self.sockets):
            try:
                await socket.send_text(text)
            except Exception:  # a closed tab: its socket goes, the session stays
                self.sockets.discard(socket)
