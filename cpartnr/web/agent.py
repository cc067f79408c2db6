"""The ``browser`` agent kind: a person decides, in a web page, what the agent does.

``act`` puts the decision's screen (:func:`cpartnr.web.state.decision_state`: only what
the agent knows) on the person's session and awaits their answer over the websocket; the
engine waits with it, so sim time stands still while they think. Each decision's wall
time goes to the event log as a ``decision`` event (through ``drain_calls``, the channel
the engine reads an agent's calls from). The answer is the same action line an action
script would hold, so a session can be played again with ``cpartnr play``.

With a ``journal`` folder, every answered decision is appended to
``<journal>/<condition>/<episode>.jsonl`` and flushed to disk before the engine gets it;
an episode started again (a restarted server) first answers from the journal, checking
that each observation is the one the person answered, then asks the person from where
they were. No answered decision is lost.
"""

from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from cpartnr.errors import CpartnrError
from cpartnr.jsontypes import as_float
from cpartnr.protocol.actions import MESSAGE_TOOL, Action, parse_call
from cpartnr.protocol.agent import AgentUsage, EpisodeView, Observation
from cpartnr.web.server import Hub, hub_at
from cpartnr.web.session import Session
from cpartnr.web.state import LLMText, decision_state

if TYPE_CHECKING:
    from cpartnr.jsontypes import JSONObject


@dataclass(frozen=True)
class DecisionRecord:
    """One answered decision as the engine drains it (``think_s`` makes it a decision event)."""

    think_s: float
    output: str
    prompt: str = ""
    prompt_tokens: int = 0
    completion_tokens: int = 0
    latency_s: float = 0.0


@dataclass
class Journal:
    """The answered decisions of one episode, on disk (one JSON object a line)."""

    path: Path
    entries: list[JSONObject] = field(default_factory=list)

    @classmethod
    def open(cls, path: Path) -> Journal:
        """Read what is there (a torn last line from a kill is dropped)."""
        entries: list[JSONObject] = []
        if path.exists():
            for line in path.read_text(encoding="utf-8").split("\n"):
                try:
                    entry = json.loads(line)
                except ValueError:
                    continue
                if isinstance(entry, dict) and "action" in entry:
                    entries.append(entry)
        return cls(path, entries)

    def append(self, entry: JSONObject) -> None:
        """Add one decision and make it durable before returning."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        line = json.dumps(entry, ensure_ascii=False) + "\n"
        with self.path.open("a", encoding="utf-8") as f:
            f.write(line)
            f.flush()
            os.fsync(f.fileno())
        self.entries.append(entry)


def journal_path(folder: Path, condition: str, episode_id: str) -> Path:
    """Where an episode's decisions are kept."""
    return folder / condition / f"{episode_id}.jsonl"


class BrowserAgent:
    """An agent played by a person in a browser.

    Args:
        agent_id: ``agent_0`` (the person is the robot) or ``agent_1`` (the human).
        host: the web server's address (127.0.0.1 unless the person is elsewhere).
        port: its port.
        session: the session's id (default: the agent id); made and announced if new.
        journal: a folder for the answered decisions (resume after a restart).
        label: where the person is in their study, shown on the page.
    """

    kind = "browser"

    def __init__(
        self,
        agent_id: str,
        *,
        host: str = "127.0.0.1",
        port: int = 8765,
        session: str = "",
        journal: str | None = None,
        label: str = "",
    ) -> None:
        self.agent_id = agent_id
        self.hub: Hub = hub_at(host, port)
        sid = session or agent_id
        found = self.hub.sessions.get(sid)
        if found is None:
            found = self.hub.add(Session(sid, title=f"cpartnr · {sid}"))
            print(
                f"{agent_id} is played in the browser: open {self.hub.url(found)}", file=sys.stderr
            )
        self.session = found
        self.journal_dir = Path(journal) if journal else None
        self.label = label
        self._view: EpisodeView | None = None
        self._calls: list[DecisionRecord] = []
        self._journal: Journal | None = None
        self._decisions = 0
        self._think = 0.0

    def reset(self, view: EpisodeView) -> None:
        """Take the episode; open its journal (answers to replay first)."""
        self._view = view
        self._llm = LLMText(view)
        self._sent: list[str] = []
        self._calls = []
        self._decisions = 0
        self._think = 0.0
        self._journal = None
        if self.journal_dir is not None:
            path = journal_path(self.journal_dir, view.condition, view.episode_id)
            self._journal = Journal.open(path)

    async def act(self, observation: Observation) -> Action:
        """The person's answer to this observation (or the journal's, when replaying)."""
        view = self._view
        if view is None:
            raise RuntimeError("BrowserAgent.act before reset")
        llm_text = self._llm.text(observation)
        n = self._decisions
        journal = self._journal
        if journal is not None and n < len(journal.entries):
            entry = journal.entries[n]
            if (
                entry.get("step") != observation.step
                or entry.get("observation") != observation.text
            ):
                raise CpartnrError(
                    f"{journal.path}: decision {n + 1} was answered to another observation "
                    "(the episode or its options changed since); move the file away to restart it"
                )
            text, think = str(entry["action"]), as_float(entry["think_s"])
        else:
            state = decision_state(
                view, observation, llm_text=llm_text, sent=self._sent, label=self.label
            )
            answer, think = await self.hub.run(self.session.ask(state))
            text = str(answer.get("action", "")).replace("\n", " ").strip()
            think = round(think, 3)
            if journal is not None:
                journal.append(
                    {
                        "n": n + 1,
                        "step": observation.step,
                        "observation": observation.text,
                        "action": text,
                        "think_s": think,
                    }
                )
        self._decisions += 1
        self._think += think
        action = parse_call(text)
        if action.tool == MESSAGE_TOOL and action.error is None:
            self._sent.append(action.args[0] if action.args else "")
        self._llm.answered(action.text)
        self._calls.append(DecisionRecord(think_s=think, output=text))
        return action

    def drain_calls(self) -> list[DecisionRecord]:
        """The decisions since the last drain (the engine logs their think times)."""
        calls, self._calls = self._calls, []
        return calls

    def usage(self) -> AgentUsage:
        """No model is called; the extra counts are the decisions and their think time."""
        return AgentUsage(extra={"decisions": float(self._decisions), "think_s": self._think})


def make_browser(
    agent_id: str,
    *,
    host: str = "127.0.0.1",
    port: int = 8765,
    session: str = "",
    journal: str | None = None,
    label: str = "",
) -> BrowserAgent:
    """The registry's factory of the ``browser`` kind (options as :class:`BrowserAgent`'s)."""
    return BrowserAgent(
        agent_id, host=host, port=port, session=session, journal=journal, label=label
    )
