"""Actions in the original's syntax, ``Tool[arg, arg, ...]``, and their parser.

The parser never raises: any text becomes an :class:`Action`, either a tool call or one
that carries a parse error, which the engine turns into an observation (docs/semantics.md,
"Planning cycles and the agent loop").
"""

from __future__ import annotations

import re
from dataclasses import dataclass

SYNTAX_ERROR = (
    'SyntaxError in Action directive. Opening "[" or closing "]" square bracket is missing!'
)
STOP_TOKEN = "Assigned!"
MESSAGE_TOOL = "SendMessageTool"

_TOOL = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)\s*\[")


@dataclass(frozen=True)
class Action:
    """One decision of an agent.

    Attributes:
        tool: the tool name (``""`` when the text had no recognisable call).
        args: the arguments, split on commas and stripped; a message is one argument.
        raw: the text the action came from (a script line, or the whole LLM output).
        thought: the ``Thought:`` text before the action, if any.
        error: the observation text for an unparseable action, else None.
    """

    tool: str
    args: tuple[str, ...] = ()
    raw: str = ""
    thought: str = ""
    error: str | None = None

    @property
    def text(self) -> str:
        """The canonical call, e.g. ``Navigate[counter_22]``."""
        if self.error is not None:
            return self.raw.strip()
        return f"{self.tool}[{', '.join(self.args)}]"

    @classmethod
    def call(cls, tool: str, *args: str) -> Action:
        """Build a well-formed action in code (scripted and oracle agents)."""
        action = cls(tool=tool, args=tuple(args))
        return cls(tool=tool, args=tuple(args), raw=action.text)


def parse_call(line: str, raw: str | None = None, thought: str = "") -> Action:
    """Parse one action line such as ``Place[cup_0, on, table_7, None, None]``.

    The tool name is the identifier right before the first ``[``. For ``SendMessageTool``
    the message is everything between the first ``[`` and the last ``]`` (brackets inside
    a message are part of it); other tools split their arguments on commas.
    """
    raw = line if raw is None else raw
    match = _TOOL.search(line)
    close = line.rfind("]")
    if match is None or close < match.end() - 1:
        return Action(tool="", raw=raw, thought=thought, error=SYNTAX_ERROR)
    tool = match.group(1)
    inner = line[match.end() : close]
    if tool == MESSAGE_TOOL:
        args: tuple[str, ...] = (inner.strip(),)
    elif inner.strip() == "":
        args = ()
    else:
        args = tuple(part.strip() for part in inner.split(","))
    return Action(tool=tool, args=args, raw=raw, thought=thought)


def parse_react(output: str) -> Action:
    """Parse a ReAct completion: ``Thought:`` lines, then one action line.

    Text from ``Assigned!`` on is dropped (the stop token); the last non-empty line is the
    action; what comes before it is the thought.
    """
    text = output.split(STOP_TOKEN, 1)[0]
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if not lines:
        return Action(tool="", raw=output, error=SYNTAX_ERROR)
    thought = "\n".join(lines[:-1]).strip()
    if thought.startswith("Thought:"):
        thought = thought[len("Thought:") :].strip()
    return parse_call(lines[-1].strip(), raw=output, thought=thought)
