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

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from string import Template

from cpartnr.agents.llm.pack import (
    Generation,
    Hint,
    pack_hash,
    read_manifest,
    read_text,
)
from cpartnr.errors import InputFileError
from cpartnr.llm.options import LLMOptions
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
    "observation_messages",
    "observation_bare",
    "wake_up",
    "format_react",
    "format_constrained",
    "format_constrained_message",
    "completion",
    "completion_turn",
)
TABLE_FILE = "pack.toml"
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


_RENDERED_LIMIT = 20_000
"""Rendered turns a prompt set keeps (an episode's few dozen, for many episodes at once)."""


@dataclass(frozen=True)
class PromptSet:
    """A loaded prompt pack (docs/llm.md, "Prompt packs").

    Attributes:
        texts: the text templates by file stem (``system``, ``task``, ...).
        tools: tool descriptions by tool name, replacing the skill records' ones.
        strings: short fixed texts (``constrained_parse_error``, ...).
        name: the pack's name (``pack.toml``).
        sha256: the hash of everything the pack holds (:func:`pack_hash`).
        hints: the hints the pack offers, by name.
        active: the hints in force (sorted), off unless asked for.
        generation: the pack's generation settings.
    """

    texts: dict[str, str]
    tools: dict[str, str]
    strings: dict[str, str]
    name: str = "custom"
    sha256: str = ""
    hints: dict[str, Hint] = field(default_factory=dict)
    active: tuple[str, ...] = ()
    generation: Generation = field(default_factory=Generation)
    _rendered: dict[tuple[str, Turn, bool], str] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )
    """Memo of the rendered text of each past turn: a prompt appends, it never re-renders."""

    @classmethod
    def load(cls, folder: Path | None = None, hints: Iterable[str] = ()) -> PromptSet:
        """Load a pack: the built-in one, each file overridden by ``folder``'s if present.

        A folder without ``pack.toml`` takes the built-in one and is named
        ``<built-in name>~<folder name>``.

        Raises:
            InputFileError: a file that cannot be read, a ``pack.toml`` that does not
                follow the schema, or a hint the pack does not offer (``all``: every
                hint it offers).
        """
        if folder is not None and not folder.is_dir():
            raise InputFileError(folder, "", "the prompts folder does not exist")
        texts = {name: read_text(_pick(folder, f"{name}.txt")) for name in TEXT_FILES}
        table_path = _pick(folder, TABLE_FILE)
        manifest = read_manifest(table_path)
        name = manifest.name
        if folder is not None and table_path.parent != folder:
            name = f"{name}~{folder.resolve().name}"
        asked = set(hints)
        if "all" in asked:
            asked = (asked - {"all"}) | set(manifest.hints)
        chosen = tuple(sorted(asked))
        for hint in chosen:
            if hint not in manifest.hints:
                offered = ", ".join(sorted(manifest.hints)) or "none"
                raise InputFileError(
                    table_path, "hints", f"has no hint {hint!r} (offered: {offered})"
                )
        content = {
            "name": name,
            "texts": texts,
            "pack": manifest.model_dump(mode="json", exclude={"name", "about", "source"}),
        }
        return cls(
            texts=texts,
            tools=dict(manifest.tools),
            strings=dict(manifest.texts),
            name=name,
            sha256=pack_hash(content),
            hints=dict(manifest.hints),
            active=chosen,
            generation=manifest.generation,
        )

    @property
    def record(self) -> dict[str, object]:
        """What run.json records of the pack: its name, hash and the hints in force."""
        return {"name": self.name, "sha256": self.sha256, "hints": list(self.active)}

    def fill(self, name: str, **values: str) -> str:
        """Render one text template.

        Raises:
            InputFileError: the template names a placeholder that is not offered.
        """
        return _substitute(f"{name}.txt", self.texts[name], values)

    def tool_lines(self, view: EpisodeView) -> str:
        """The agent's own tools, one line each, sorted by name with ``Done`` last.

        A line is the ``tool_line`` text of ``pack.toml`` (``- $name: $description ...``,
        the original's layout, O agent/agent.py:109-117) with the skill record's
        description, or the ``[tools]`` entry of ``pack.toml`` when it has one for that tool.
        """
        specs = {s.name: s for s in view.tools if s.name != MESSAGE_TOOL or view.has_channel}
        ordered = [specs[n] for n in sorted(specs) if n != DONE_TOOL]
        if DONE_TOOL in specs:
            ordered.append(specs[DONE_TOOL])
        return "\n".join(self._tool_line(spec) for spec in ordered)

    def description(self, spec: ToolSpec) -> str:
        """A tool's description: the pack's (else the record's), then the active hints'."""
        parts = [self.tools.get(spec.name, spec.description)]
        parts += [
            self.hints[h].tools[spec.name] for h in self.active if spec.name in self.hints[h].tools
        ]
        return " ".join(parts)

    def _tool_line(self, spec: ToolSpec) -> str:
        description = self.description(spec)
        values = {"name": spec.name, "description": description, "usage": spec.usage}
        return _substitute("pack.toml", self.strings["tool_line"], values)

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
        objects = observation.world.objects_text(list_states)  # what follows "Objects:"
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

        The order is the original's (O planner/zero_shot_react_message.py:121-144): the
        ``observation`` template, or ``observation_messages`` when messages came
        (``$messages``: one line each). A woken agent reads the ``wake_up`` template
        (``$result`` is the simulator's wake-up text) and the messages only (:62-74).
        """
        messages = "\n".join(turn.messages)
        if turn.woken:
            return self.fill("wake_up", result=turn.result, messages=messages)
        if not with_objects:
            text = self.fill("observation_bare", result=turn.result)
            return "\n".join((text, *turn.messages))
        if turn.messages:
            return self.fill(
                "observation_messages", result=turn.result, objects=turn.objects, messages=messages
            )
        return self.fill("observation", result=turn.result, objects=turn.objects)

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
            {"role": "user", "content": self.first_turn(opening, cut)},
        ]
        kind = "react_user" if mode == "react" else "user"
        for index, turn in enumerate(turns):
            if index >= cut.dropped:
                messages.append({"role": "assistant", "content": turn.output})
                messages.append(
                    {"role": "user", "content": self.rendered(kind, turn, index >= cut.bare)}
                )
        return messages

    def rendered(self, kind: str, turn: Turn, with_objects: bool) -> str:
        """One past turn as a prompt shows it, rendered once (``kind``: how it is shown)."""
        key = (kind, turn, with_objects)
        found = self._rendered.get(key)
        if found is None:
            if len(self._rendered) >= _RENDERED_LIMIT:
                self._rendered.clear()
            text = self.observation(turn, with_objects)
            if kind == "react_user":
                found = self._cued(text)
            elif kind == "completion":
                found = self.fill("completion_turn", output=turn.output, observation=text)
            else:
                found = text
            self._rendered[key] = found
        return found

    def completion(
        self, opening: Opening, turns: Sequence[Turn], cut: Cut = Cut(), mode: str = "react"
    ) -> str:
        """The raw prompt of one call (completions endpoint), shortened like :meth:`chat`.

        In ``react`` mode, after an observation, it ends with the ``react_cue`` (empty by
        default: the original's message planner cues nothing; docs/semantics.md, "The ReAct
        prompt").
        """
        history = "".join(
            self.rendered("completion", turn, index >= cut.bare)
            for index, turn in enumerate(turns)
            if index >= cut.dropped
        )
        cue = self.strings["react_cue"] if mode == "react" and turns else ""
        text = self.fill(
            "completion", system=opening.system, task=self.first_turn(opening, cut), history=history
        )
        if self.generation.trim_end:
            text = text.rstrip()
        return text + (f"\n{cue}" if cue else "")

    def pieces(self, opening: Opening, turns: Sequence[Turn], cut: Cut) -> list[str]:
        """The texts a prompt is made of under ``cut`` (without the dropped-turns note).

        Every observation is counted with the ``react_cue``: exact for a ReAct chat, an
        upper bound otherwise (a raw prompt holds the cue once, a constrained chat never).
        """
        texts = [opening.system, opening.task]
        for index, turn in enumerate(turns):
            if index >= cut.dropped:
                texts += [turn.output, self.rendered("react_user", turn, index >= cut.bare)]
        return texts

    def omitted_note(self, count: int) -> str:
        """The note that stands for ``count`` dropped turns, as the first user turn ends."""
        return "\n\n" + Template(self.strings["history_omitted"]).safe_substitute(count=str(count))

    def first_turn(self, opening: Opening, cut: Cut) -> str:
        """The first user turn under ``cut``: the task, then the note of any dropped turns."""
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


def with_pack(options: LLMOptions) -> LLMOptions:
    """The options with the pack checked and its generation settings applied.

    The pack's ``max_tokens`` and ``temperature`` apply unless the options set their own
    (``local`` sets its own ``max_tokens``).

    Raises:
        InputFileError: the pack does not load, or a hint it does not offer is asked for.
    """
    pack = PromptSet.load(options.prompts_dir, options.prompt_hints)
    wanted = {
        "max_tokens": pack.generation.max_tokens,
        "temperature": pack.generation.temperature,
    }
    update = {
        k: v for k, v in wanted.items() if v is not None and k not in options.model_fields_set
    }
    return options.model_copy(update=update) if update else options
