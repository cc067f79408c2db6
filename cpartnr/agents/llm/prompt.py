"""The prompt of an LLM agent, rendered from the templates in ``prompts/`` (data, not code).

The layout follows semantics.md: a fixed system text; a task text with the agent's role
line, the instruction, its world description, its own tools (one line each, sorted by
name, ``Done`` last) and the output format with an example; then every earlier turn: the
agent's output, and the observation that followed it (result, messages, the world
description as it was then). Templates use :class:`string.Template` (``$name``; a literal
dollar is ``$$``). A folder given with ``--prompts`` overrides the packaged files one by
one; a file it lacks comes from the package.

A prompt only grows between two calls of one agent (the server's prefix cache then
evaluates only the new turn), except when it is shortened: a :class:`Cut` says which
oldest turns are left out and which older observations lose their world description, and
it stays as it is until the prompt no longer fits (:func:`plan_cut`).
"""

from __future__ import annotations

import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from string import Template

from cpartnr.errors import InputFileError
from cpartnr.paths import prompts_dir
from cpartnr.protocol.actions import MESSAGE_TOOL
from cpartnr.protocol.agent import EpisodeView
from cpartnr.protocol.tools import ToolSpec
from cpartnr.rules import DONE_TOOL

TEXT_FILES = (
    "system",
    "role_robot",
    "role_human",
    "task",
    "observation",
    "format_react",
    "format_constrained",
    "format_constrained_message",
    "completion",
    "completion_turn",
)
TABLE_FILE = "llm.toml"
_REQUIRED_TEXTS = ("constrained_parse_error", "history_omitted", "message_choice", "react_cue")
LOW_WATER = 0.75
"""A cut shortens the prompt to this share of the budget, so the next calls append again."""
Measure = Callable[[str], int]


@dataclass(frozen=True)
class Cut:
    """How an agent's history is shortened (the same from call to call until it no longer fits).

    Attributes:
        dropped: the oldest turns left out.
        bare: turns with an index below this show their observation without the world
            description (the latest turn always keeps it).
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
class Turn:
    """One earlier planning cycle: what the agent wrote, and what it observed after it."""

    output: str
    observation: str
    world: str


@dataclass(frozen=True)
class PromptSet:
    """The loaded templates.

    Attributes:
        texts: the text templates by file stem (``system``, ``task``, ...).
        tools: one-line tool descriptions by tool name.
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
        try:
            return Template(self.texts[name]).substitute(values)
        except (KeyError, ValueError) as exc:
            offered = ", ".join(f"${v}" for v in sorted(values))
            raise InputFileError(
                f"{name}.txt", "", f"bad placeholder {exc} (offered: {offered})"
            ) from None

    def tool_lines(self, view: EpisodeView) -> str:
        """The agent's own tools, one line each, sorted by name with ``Done`` last.

        A line is ``usage: description`` of the view's tool spec, or the
        ``[tools]`` entry of ``llm.toml`` when it has one for that tool.
        """
        specs = {
            s.name: s
            for s in view.tools
            if s.name != MESSAGE_TOOL or view.condition != "no_message"
        }
        ordered = [specs[n] for n in sorted(specs) if n != DONE_TOOL]
        if DONE_TOOL in specs:
            ordered.append(specs[DONE_TOOL])
        return "\n".join(f"- {self._tool_line(spec)}" for spec in ordered)

    def _tool_line(self, spec: ToolSpec) -> str:
        if spec.name in self.tools:
            return self.tools[spec.name]
        return f"{spec.usage}: {spec.description}"

    def format_text(self, view: EpisodeView, mode: str) -> str:
        """The output-format section for an action mode."""
        if mode == "react":
            return self.texts["format_react"]
        with_message = MESSAGE_TOOL in view.tool_names and view.condition != "no_message"
        return self.texts["format_constrained_message" if with_message else "format_constrained"]

    def opening(self, view: EpisodeView, mode: str, world: str, first_observation: str) -> str:
        """The task text of the first user turn (plus the first observation, if any)."""
        text = self.fill(
            "task",
            role=self.texts["role_robot" if view.is_robot else "role_human"],
            instruction=view.instruction,
            world=world,
            tools=self.tool_lines(view),
            format=self.format_text(view, mode),
        )
        return f"{text}\n\n{first_observation}" if first_observation else text

    def observation(self, turn: Turn, with_world: bool = True) -> str:
        """The user turn after an action: result and messages, then the world description."""
        if not with_world:
            return turn.observation
        return self.fill("observation", observation=turn.observation, world=turn.world)

    def chat(self, opening: str, turns: Sequence[Turn], cut: Cut = Cut()) -> list[dict[str, str]]:
        """The chat messages of one call, with the history shortened as ``cut`` says."""
        messages = [
            {"role": "system", "content": self.texts["system"]},
            {"role": "user", "content": self._first(opening, cut)},
        ]
        for index, turn in enumerate(turns):
            if index >= cut.dropped:
                messages.append({"role": "assistant", "content": turn.output})
                messages.append(
                    {"role": "user", "content": self.observation(turn, index >= cut.bare)}
                )
        return messages

    def completion(
        self, opening: str, turns: Sequence[Turn], cut: Cut = Cut(), mode: str = "react"
    ) -> str:
        """The raw prompt of one call (completions endpoint), shortened like :meth:`chat`.

        In ``react`` mode it ends with the ``react_cue`` (``Thought:``) the model continues.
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
        cue = self.strings["react_cue"] if mode == "react" else ""
        task = self._first(opening, cut)
        return self.fill(
            "completion", system=self.texts["system"], task=task, history=history, cue=cue
        ).rstrip()

    def pieces(self, opening: str, turns: Sequence[Turn], cut: Cut) -> list[str]:
        """The texts a prompt is made of under ``cut`` (without the dropped-turns note)."""
        texts = [self.texts["system"], opening]
        for index, turn in enumerate(turns):
            if index >= cut.dropped:
                texts += [turn.output, self.observation(turn, index >= cut.bare)]
        return texts

    def omitted_note(self, count: int) -> str:
        """The note that stands for ``count`` dropped turns, as the first user turn ends."""
        return "\n\n" + Template(self.strings["history_omitted"]).safe_substitute(count=str(count))

    def _first(self, opening: str, cut: Cut) -> str:
        return opening + self.omitted_note(cut.dropped) if cut.dropped else opening


def prompt_size(
    prompts: PromptSet,
    opening: str,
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
    opening: str,
    turns: Sequence[Turn],
    cut: Cut,
    budget: Budget,
    measure: Measure,
) -> Cut:
    """The cut of the next call: ``cut`` itself while the prompt fits, else a new one.

    A new cut takes the world description from every observation but the latest, then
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


def _pick(folder: Path | None, name: str) -> Path:
    if folder is not None and (folder / name).is_file():
        return folder / name
    return prompts_dir() / name


def _read(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8").rstrip("\n")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(path, "", f"cannot read the prompt file: {exc}") from None
