"""A session takes one answer per screen: the current screen's number and server run."""

from __future__ import annotations

import asyncio
import json
from typing import Any

from cpartnr.web.session import Session


class Socket:
    def __init__(self, fail: bool = False) -> None:
        self.sent: list[dict[str, Any]] = []
        self.fail = fail

    async def send_text(self, data: str) -> None:
        if self.fail:
            raise ConnectionError("closed tab")
        self.sent.append(json.loads(data))


async def test_only_the_current_screen_of_this_run_is_answered() -> None:
    session = Session("P01", token="t")
    tab, dead = Socket(), Socket(fail=True)
    session.sockets |= {tab, dead}
    asking = asyncio.create_task(session.ask({"screen": "decision", "step": 3}))
    await asyncio.sleep(0)
    shown = tab.sent[-1]
    assert shown["screen"] == "decision" and shown["seq"] == 1
    assert dead not in session.sockets  # a closed tab's socket is dropped, the session stays
    earlier = Session("P01", token="t")  # the same session in an earlier server run
    assert earlier.epoch != session.epoch
    assert not session.answer({"seq": 1, "epoch": earlier.epoch, "action": "Wait[]"})
    assert not session.answer({"seq": 2, "epoch": session.epoch, "action": "Wait[]"})
    assert session.answer({"seq": 1, "epoch": session.epoch, "action": "Done[]"})
    assert not session.answer({"seq": 1, "epoch": session.epoch, "action": "Wait[]"})  # twice
    answer, think = await asking
    assert answer["action"] == "Done[]" and think >= 0.0
    await session.show({"screen": "message", "text": "bye"})
    assert not session.answer({"seq": 2, "epoch": session.epoch})  # a notice takes no answer
