"""Actions in the original's syntax, ``Tool[arg, arg, ...]``, and their parsers.

The parsers never raise: any text becomes an :class:`Action`, either a tool call or one
that carries a parse error, which the engine turns into an observation (docs/semantics.md,
"Planning cycles and the agent loop"). An LLM's ReAct answer is read by the original's rule
by default (:func:`parse_react`, docs/semantics.md, "The ReAct prompt"); :func:`parse_call`
is our lenient reader of one call, used for scripts, the environment API, the oracle, and
LLM answers with the option ``lenient_parser``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

SYNTAX_ERROR = (
    'SyntaxError in Action directive. Opening "[" or closing "]" square bracket is missing!'
)
STOP_TOKEN = "Assigned!"
MESSAGE_TOOL = "SendMessageTool"
END_EXPRESSION = "Done[]"
"""An answer holding this anywhere ends the agent (O planner/llm_planner.py:661, 753)."""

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


def parse_react(output: str, lenient: bool = False) -> Action:
    """Parse a ReAct completion: ``Thought:`` lines, then one action line.

    Text from ``Assigned!`` on is dropped (the stop string, O llm/hf_model.py:177-190).
    By default the original's rules apply: ``Done[]`` anywhere in what is left ends the
    agent (O planner/llm_planner.py:661, 753), else the last line is read by
    :func:`parse_original` (O llm/instruct/utils.py:393-400). With ``lenient``, our rules:
    only a last line ``Done[]`` is Done, and :func:`parse_call` reads the last non-empty line.
    The thought is the text before the action line, less a leading ``Thought:``.
    """
    text = output.split(STOP_TOKEN, 1)[0]
    lines = [ln for ln in (text.splitlines() if lenient else text.split("\n")) if ln.strip()]
    if not lines:
        return Action(tool="", raw=output, error=SYNTAX_ERROR)
    thought = "\n".join(lines[:-1]).strip()
    if thought.startswith("Thought:"):
        thought = thought[len("Thought:") :].strip()
    if lenient:
        return parse_call(lines[-1].strip(), raw=output, thought=thought)
    if END_EXPRESSION in text:
        return Action(tool="Done", raw=output, thought=thought)
    return parse_original(lines[-1].strip(), raw=output, thought=thought)


def parse_original(line: str, raw: str, thought: str = "") -> Action:
    """Read one action line as the original does (O llm/instruct/utils.py:403-515).

    A line without a ``[`` or without a ``]`` (anywhere) is the syntax error (:313-314,
    452-458). The tool name is everything before the first ``[``, kept as it is, so
    ``Navigate [x]`` names the tool ``"Navigate "``. The argument is the rest with every
    trailing ``]`` taken off (:507-508). The original crashes on a second ``[`` (its
    ``split("[")`` must give two parts, :507); here the argument is then the rest with one
    trailing ``]`` taken off, so a bracket pair inside a message stays whole. A message is
    stripped (O tools/perception/send_message_tool.py:182); other arguments are split on
    commas, and stripped only when there are several (Place and Rearrange strip theirs, O
    place/oracle_place_skill.py:105; the one-name tools look their argument up verbatim).
    """
    if "[" not in line or "]" not in line:
        return Action(tool="", raw=raw, thought=thought, error=SYNTAX_ERROR)
    tool, _, rest = line.partition("[")
    if "[" not in rest:
        inner = rest.rstrip("]")
    elif rest.endswith("]"):
        inner = rest[:-1]
    else:
        inner = rest
    if tool == MESSAGE_TOOL:
        args: tuple[str, ...] = (inner.strip(),)
    elif inner == "":
        args = ()
    else:
        parts = inner.split(",")
        args = (inner,) if len(parts) == 1 else tuple(part.strip() for part in parts)
    return Action(tool=tool, args=args, raw=raw, thought=thought)
