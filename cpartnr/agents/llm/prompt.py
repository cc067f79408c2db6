"""The prompt of an LLM agent, rendered from the templates in ``prompts/`` (data, not code).

The layout is the original's (docs/semantics.md, "The ReAct prompt"), in our own words: a
system text with the agent's role in it (O planner/llm_planner.py:266-273); a first user
turn with the task, the whole world description, the agent's tools (``- Name: description``,
sorted by name, ``Done`` last; O agent/agent.py:109-117,
conf/instruct/zero_shot_prompt.yaml:11-30) and the answer format; then every earlier turn:
the agent's answer stored with a line ``Assigned!`` after it (O llm_planner.py:650-655), and
the observation after it, ``Result: <result>``, ``Objects: <objects>``, then the messages (O
planner/zero_shot_react_message.py:98-150). Templates use :class:`string.Template`
(``$name``; a literal dollar is ``$$``). A folder given with ``--prompts`` overrides the
packaged files one by one; a file it lacks comes from the package.

A prompt only grows between two calls of one agent (the server's prefix cache then
evaluates only the new turn), except when it is shortened: a :class:`Cut` says which
oldest turns are left out and which older observations lose their object list, and it
stays as it is until the prompt no longer fits (:func:`plan_cut`).
"""

from __future__ import annotations

import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from string import Template

from cpartnr.errors import InputFileError
from cpartnr.paths import prompts_dir
from cpartnr.protocol.actions import END_EXPRESSION, MESSAGE_TOOL, STOP_TOKEN
from cpartnr.protocol.agent import EpisodeView, Observation
from cpartnr.protocol.tools import ToolSpec
from cpartnr.rules import DONE_TOOL

TEXT_FILES = (
    "system",
    "role_robot",
    "role_human",
    "task",
    "observation",
    "observation_bare",
    "format_react",
    "format_constrained",
    "format_constrained_message",
    "completion",
    "completion_turn",
)
TABLE_FILE = "llm.toml"
_REQUIRED_TEXTS = (
    "constrained_parse_error",
    "history_omitted",
    "message_choice",
    "react_cue",
    "tool_line",
)
OBJECTS_HEADER = "Objects:"
"""The line of the world text after which its object list follows."""
LOW_WATER = 0.75
"""A cut shortens the prompt to this share of the budget, so the next calls append again."""
Measure = Callable[[str], int]


@dataclass(frozen=True)
class Cut:
    """How an agent's history is shortened (the same from call to call until it no longer fits).

    Attributes:
        dropped: the oldest turns left out.
        bare: turns with an index below this show their observation without the object
            list (the latest turn always keeps it).
    """

    dropped: int = 0
    bare: int = 0


@dataclass(frozen=True)
class Budget:
    """What a prompt may hold, in the unit of its measure (tokens, or characters).

    Attributes:
        limit: the most a prompt may measure.
        per_piece: added per text piece (a chat message's template tokens).
        margin: added once (the chat template's start and the answer's cue).
        note: the measure of the "earlier steps left out" note, when turns are dropped.
    """

    limit: int
    per_piece: int = 0
    margin: int = 0
    note: int = 0


@dataclass(frozen=True)
class Opening:
    """The fixed start of an agent's prompt: the system text and the first user turn."""

    system: str = ""
    task: str = ""


@dataclass(frozen=True)
class Turn:
    """One earlier planning cycle: what the agent wrote, and what it observed after it.

    Attributes:
        output: the answer as the history shows it (:meth:`PromptSet.answer_text`).
        result: the result text of the action.
        objects: the object list of the agent's world graph after it.
        messages: the messages delivered with it, one line each.
        woken: a message woke the agent from Done: the turn is the wake-up text and the
            messages only (O planner/zero_shot_react_message.py:62-74).
    """

    output: str
    result: str
    objects: str
    messages: tuple[str, ...] = ()
    woken: bool = False


def objects_text(world_text: str) -> str:
    """The object list of a world text: what follows its ``Objects:`` line."""
    head, found, objects = world_text.partition(f"\n{OBJECTS_HEADER}\n")
    return objects if found else head


@dataclass(frozen=True)
class PromptSet:
    """The loaded templates.

    Attributes:
        texts: the text templates by file stem (``system``, ``task``, ...).
        tools: tool descriptions by tool name, replacing the skill records' ones.
        strings: short fixed texts (``constrained_parse_error``, ...).
    """

    texts: dict[str, str]
    tools: dict[str, str]
    strings: dict[str, str]

    @classmethod
    def load(cls, folder: Path | None = None) -> PromptSet:
        """Load the packaged templates, each overridden by ``folder``'s file if present.

        Raises:
            InputFileError: a file that cannot be read, or a TOML table that is malformed.
        """
        if folder is not None and not folder.is_dir():
            raise InputFileError(folder, "", "the prompts folder does not exist")
        texts = {name: _read(_pick(folder, f"{name}.txt")) for name in TEXT_FILES}
        table_path = _pick(folder, TABLE_FILE)
        try:
            table = tomllib.loads(_read(table_path))
        except tomllib.TOMLDecodeError as exc:
            raise InputFileError(table_path, "", f"not valid TOML: {exc}") from None
        tools, strings = table.get("tools", {}), table.get("texts", {})
        for section, values in (("tools", tools), ("texts", strings)):
            if not isinstance(values, dict) or not all(isinstance(v, str) for v in values.values()):
                raise InputFileError(table_path, section, "must be a table of strings")
        for name in _REQUIRED_TEXTS:
            if name not in strings:
                raise InputFileError(table_path, f"texts.{name}", "is missing")
        return cls(texts=texts, tools=dict(tools), strings=dict(strings))

    def fill(self, name: str, **values: str) -> str:
        """Render one text template.

        Raises:
            InputFileError: the template names a placeholder that is not offered.
        """
        return _substitute(f"{name}.txt", self.texts[name], values)

    def tool_lines(self, view: EpisodeView) -> str:
        """The agent's own tools, one line each, sorted by name with ``Done`` last.

        A line is the ``tool_line`` text of ``llm.toml`` (``- $name: $description ...``,
        the original's layout, O agent/agent.py:109-117) with the skill record's
        description, or the ``[tools]`` entry of ``llm.toml`` when it has one for that tool.
        """
        specs = {s.name: s for s in view.tools if s.name != MESSAGE_TOOL or view.has_channel}
        ordered = [specs[n] for n in sorted(specs) if n != DONE_TOOL]
        if DONE_TOOL in specs:
            ordered.append(specs[DONE_TOOL])
        return "\n".join(self._tool_line(spec) for spec in ordered)

    def _tool_line(self, spec: ToolSpec) -> str:
        description = self.tools.get(spec.name, spec.description)
        values = {"name": spec.name, "description": description, "usage": spec.usage}
        return _substitute("llm.toml", self.strings["tool_line"], values)

    def format_text(self, view: EpisodeView, mode: str) -> str:
        """The output-format section for an action mode."""
        if mode == "react":
            return self.texts["format_react"]
        with_message = MESSAGE_TOOL in view.tool_names and view.has_channel
        return self.texts["format_constrained_message" if with_message else "format_constrained"]

    def opening(self, view: EpisodeView, mode: str, world: str, first_observation: str) -> Opening:
        """The system text (with the role) and the first user turn (plus the first observation).

        The role sits in the system text, as in the original (O llm_planner.py:266-273):
        the robot receives the task, the human gives it.
        """
        role = self.texts["role_robot" if view.is_robot else "role_human"]
        text = self.fill(
            "task",
            instruction=view.instruction,
            world=world,
            tools=self.tool_lines(view),
            format=self.format_text(view, mode),
        )
        task = f"{text}\n\n{first_observation}" if first_observation else text
        return Opening(self.fill("system", role=role), task)

    def turn(self, output: str, observation: Observation, list_states: bool = False) -> Turn:
        """The turn of an answer and the observation that followed it."""
        objects = objects_text(observation.world.to_text(list_states))
        return Turn(output, observation.result, objects, observation.messages, observation.woken)

    def answer_text(self, output: str, mode: str, cued: bool, lenient: bool = False) -> str:
        """An answer as later prompts show it.

        ReAct: the text before ``Assigned!`` (less trailing space, O llm/hf_model.py:177-190),
        cut after its first ``Done[]`` unless ``lenient`` (O llm_planner.py:399-424, 571),
        then a line ``Assigned!`` (O llm_planner.py:651-653). A ``cued`` answer (the prompt
        ended with the ``react_cue``) gets the cue put back in front. Constrained: the JSON.
        """
        if mode != "react":
            return output.strip()
        text = output.split(STOP_TOKEN, 1)[0].rstrip()
        end = text.find(END_EXPRESSION)
        if not lenient and end >= 0:
            text = text[: end + len(END_EXPRESSION)]
        cue = self.strings["react_cue"] if cued else ""
        return f"{cue}{text}\n{STOP_TOKEN}"

    def observation(self, turn: Turn, with_objects: bool = True) -> str:
        """The user turn after an action: ``Result:``, ``Objects:``, then the messages.

        The order is the original's (O planner/zero_shot_react_message.py:121-144); a
        woken agent reads the wake-up text and the messages only (:62-74).
        """
        if turn.woken:
            return "\n".join((turn.result, *turn.messages))
        if with_objects:
            text = self.fill("observation", result=turn.result, objects=turn.objects)
        else:
            text = self.fill("observation_bare", result=turn.result)
        return "\n".join((text, *turn.messages))

    def _cued(self, observation: str) -> str:
        """An observation of the chat endpoint, the ``react_cue`` (if any) at its end."""
        cue = self.strings["react_cue"]
        return f"{observation}\n{cue}" if cue else observation

    def chat(
        self, opening: Opening, turns: Sequence[Turn], cut: Cut = Cut(), mode: str = "react"
    ) -> list[dict[str, str]]:
        """The chat messages of one call, with the history shortened as ``cut`` says.

        In ``react`` mode a non-empty ``react_cue`` ends every observation's user turn.
        """
        messages = [
            {"role": "system", "content": opening.system},
            {"role": "user", "content": self._first(opening, cut)},
        ]
        for index, turn in enumerate(turns):
            if index >= cut.dropped:
                text = self.observation(turn, index >= cut.bare)
                messages.append({"role": "assistant", "content": turn.output})
                messages.append(
                    {"role": "user", "content": self._cued(text) if mode == "react" else text}
                )
        return messages

    def completion(
        self, opening: Opening, turns: Sequence[Turn], cut: Cut = Cut(), mode: str = "react"
    ) -> str:
        """The raw prompt of one call (completions endpoint), shortened like :meth:`chat`.

        In ``react`` mode, after an observation, it ends with the ``react_cue`` (empty by
        default: the original's message planner cues nothing; docs/semantics.md, "The ReAct
        prompt").
        """
        history = "".join(
            self.fill(
                "completion_turn",
                output=turn.output,
                observation=self.observation(turn, index >= cut.bare),
            )
            for index, turn in enumerate(turns)
            if index >= cut.dropped
        )
        cue = self.strings["react_cue"] if mode == "react" and turns else ""
        return self.fill(
            "completion", system=opening.system, task=self._first(opening, cut), history=history
        ).rstrip() + (f"\n{cue}" if cue else "")

    def pieces(self, opening: Opening, turns: Sequence[Turn], cut: Cut) -> list[str]:
        """The texts a prompt is made of under ``cut`` (without the dropped-turns note).

        Every observation is counted with the ``react_cue``: exact for a ReAct chat, an
        upper bound otherwise (a raw prompt holds the cue once, a constrained chat never).
        """
        texts = [opening.system, opening.task]
        for index, turn in enumerate(turns):
            if index >= cut.dropped:
                texts += [turn.output, self._cued(self.observation(turn, index >= cut.bare))]
        return texts

    def omitted_note(self, count: int) -> str:
        """The note that stands for ``count`` dropped turns, as the first user turn ends."""
        return "\n\n" + Template(self.strings["history_omitted"]).safe_substitute(count=str(count))

    def _first(self, opening: Opening, cut: Cut) -> str:
        task = opening.task
        return task + self.omitted_note(cut.dropped) if cut.dropped else task


def prompt_size(
    prompts: PromptSet,
    opening: Opening,
    turns: Sequence[Turn],
    cut: Cut,
    budget: Budget,
    measure: Measure,
) -> int:
    """What the prompt measures under ``cut`` (an upper bound: see :class:`Budget`)."""
    pieces = prompts.pieces(opening, turns, cut)
    total = sum(measure(text) for text in pieces) + budget.per_piece * len(pieces) + budget.margin
    return total + (budget.note if cut.dropped else 0)


def plan_cut(
    prompts: PromptSet,
    opening: Opening,
    turns: Sequence[Turn],
    cut: Cut,
    budget: Budget,
    measure: Measure,
) -> Cut:
    """The cut of the next call: ``cut`` itself while the prompt fits, else a new one.

    A new cut takes the object list from every observation but the latest, then
    leaves out the oldest turns, until the prompt measures at most :data:`LOW_WATER` of
    the budget (so that the following calls only append). The system text, the task and
    the latest turn are never cut; ``measure`` must know every text of
    ``prompts.pieces(opening, turns, Cut(cut.dropped, len(turns) - 1))``.
    """
    if prompt_size(prompts, opening, turns, cut, budget, measure) <= budget.limit:
        return cut
    target = int(budget.limit * LOW_WATER)
    bare = max(cut.bare, len(turns) - 1)
    dropped = cut.dropped
    while (
        dropped < len(turns) - 1
        and prompt_size(prompts, opening, turns, Cut(dropped, bare), budget, measure) > target
    ):
        dropped += 1
    return Cut(dropped, bare)


def _substitute(where: str, template: str, values: dict[str, str]) -> str:
    try:
        return Template(template).substitute(values)
    except (KeyError, ValueError) as exc:
        offered = ", ".join(f"${v}" for v in sorted(values))
        raise InputFileError(where, "", f"bad placeholder {exc} (offered: {offered})") from None


def _pick(folder: Path | None, name: str) -> Path:
    if folder is not None and (folder / name).is_file():
        return folder / name
    return prompts_dir() / name


def _read(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8").rstrip("\n")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(path, "", f"cannot read the prompt file: {exc}") from None
