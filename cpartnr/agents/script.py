"""An agent that plays a fixed list of actions (schemas.md, "Action script").

A script file holds one action a line in the original's syntax; blank lines and lines
starting with ``#`` are skipped. When the script runs out the agent answers ``Done[]``
(with an empty ``raw`` text, which the event log records as ``script_end``); a message
that wakes it after an explicit ``Done[]`` lets it go on with the following lines.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from cpartnr.errors import InputFileError
from cpartnr.io import read_text
from cpartnr.protocol.actions import Action, parse_call
from cpartnr.protocol.agent import AgentUsage, EpisodeView, Observation


def script_lines(text: str) -> list[str]:
    """The action lines of a script text: stripped, without blanks and ``#`` comments."""
    lines = (line.strip() for line in text.splitlines())
    return [line for line in lines if line and not line.startswith("#")]


def load_script(path: Path | str) -> list[str]:
    """Read an action script file.

    Raises:
        InputFileError: the file is missing or unreadable, or a line is not a tool call
            (``line N``: no ``Tool[...]`` brackets).
    """
    p = Path(path)
    text = read_text(p)
    out: list[str] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if parse_call(line).error is not None:
            raise InputFileError(
                p, f"line {lineno}", f"not an action call like Navigate[table_5]: {line!r}"
            )
        out.append(line)
    return out


class ScriptAgent:
    """Plays its actions in order, whatever it observes; Done when they run out.

    Args:
        agent_id: ``agent_0`` or ``agent_1``.
        actions: the action lines, or the path of a script file.
    """

    kind = "script"

    def __init__(self, agent_id: str, actions: Sequence[str] | Path | str = ()) -> None:
        self.agent_id = agent_id
        if isinstance(actions, (str, Path)):
            self.lines = load_script(actions)
        else:
            self.lines = script_lines("\n".join(actions))
        self._parsed = [parse_call(line) for line in self.lines]
        self._next = 0
        self.observations: list[Observation] = []

    def reset(self, view: EpisodeView) -> None:
        """Start the script from its first line."""
        self._next = 0
        self.observations = []

    async def act(self, observation: Observation) -> Action:
        """The next line of the script, or ``Done[]`` once it has ended."""
        self.observations.append(observation)
        if self._next >= len(self._parsed):
            return Action(tool="Done", raw="")
        action = self._parsed[self._next]
        self._next += 1
        return action

    def usage(self) -> AgentUsage:
        """No LLM is involved."""
        return AgentUsage()
