"""One agent's prompt kept from call to call: each call appends only its new turns.

A :class:`Transcript` holds what the last call sent: the chat messages (or the raw
prompt's text up to its history's end) and their JSON text, as
:func:`~cpartnr.llm.encode.encode_body` would give it. While the opening and the
:class:`~cpartnr.agents.llm.prompt.Cut` stay the same and the turns only grow (as after
every decision), a call renders and encodes its new turns only; otherwise the transcript
starts again from the opening. The texts are those of :meth:`PromptSet.chat` and
:meth:`PromptSet.completion`, character for character.

The raw prompt is the ``completion`` template: the part before ``$history`` (the system
text and the task), the history, then the part after it; the whole, less its trailing
white space when the pack trims it, then the ReAct cue. What comes after the history is
added per call; the history's text and JSON are kept, less their trailing white space,
which the next turn may follow or the trim may take.
"""

from __future__ import annotations

from collections.abc import Sequence

from cpartnr.agents.llm.prompt import Cut, Opening, PromptSet, Turn
from cpartnr.llm.client import ChatMessage
from cpartnr.llm.encode import Encoded, encode_json

_MARK = "\x00\x01history\x01\x00"
"""Stands for ``$history`` while the completion template is split around it."""


class Transcript:
    """The prompt of one agent's calls, append-only between cuts (module docstring).

    Args:
        prompts: the agent's pack.
        endpoint: ``chat`` (messages) or ``completions`` (one raw prompt).
        mode: the action mode (``react`` puts the cue after observations).
    """

    def __init__(self, prompts: PromptSet, endpoint: str, mode: str) -> None:
        self.prompts = prompts
        self.chat = endpoint == "chat"
        self.mode = mode
        self._opening: Opening | None = None
        self._cut = Cut()
        self._consumed = 0
        self.extended = False
        """Whether the last :meth:`render` only appended to the call before it."""
        self.messages: list[ChatMessage] = []
        self._chat_json: list[str] = []
        """The messages' JSON texts, each after its separator (``[`` first, then ``,``)."""
        self.chars = 0
        """The chat's characters as the reuse share counts them (role, content, 2 marks)."""
        self._split: tuple[str, str] | None = None
        self._text: list[str] = []
        self._json: list[str] = []
        self._space = ""

    def render(
        self, opening: Opening, turns: Sequence[Turn], cut: Cut
    ) -> tuple[tuple[ChatMessage, ...], str | None, Encoded]:
        """This call's messages (chat) or raw prompt, and its JSON text.

        ``turns`` are the agent's turns, the previous call's and any new ones after them.
        """
        same = (
            self._opening is not None
            and (opening is self._opening or opening == self._opening)
            and cut == self._cut
            and len(turns) >= self._consumed
        )
        self.extended = same
        if not same:
            self._start(opening, cut)
        for index in range(self._consumed, len(turns)):
            if index >= cut.dropped:
                self._append(turns[index], index >= cut.bare)
        self._consumed = len(turns)
        if self.chat:
            return tuple(self.messages), None, Encoded("messages", (*self._chat_json, "]"))
        if self._split is None:  # a template without one $history: rendered whole
            text = self.prompts.completion(opening, turns, cut, self.mode)
            return (), text, Encoded("prompt", (encode_json(text),))
        return (), *self._prompt(bool(turns))

    def _start(self, opening: Opening, cut: Cut) -> None:
        self._opening, self._cut, self._consumed = opening, cut, 0
        first = self.prompts.first_turn(opening, cut)
        if self.chat:
            self.messages, self._chat_json, self.chars = [], [], 0
            self._add_message("system", opening.system)
            self._add_message("user", first)
            return
        marked = self.prompts.fill("completion", system=opening.system, task=first, history=_MARK)
        head, found, tail = marked.partition(_MARK)
        self._split = (head, tail) if found and _MARK not in tail else None
        self._text, self._json, self._space = [], ['"'], ""
        if self._split is not None:
            self._grow(head)
        # else: each call renders the whole raw prompt (render)

    def _add_message(self, role: str, content: str) -> None:
        message = {"role": role, "content": content}
        self.messages.append(message)
        sep = "," if len(self.messages) > 1 else "["
        self._chat_json.append(
            f'{sep}{{"role":{encode_json(role)},"content":{encode_json(content)}}}'
        )
        self.chars += len(role) + len(content) + 2

    def _append(self, turn: Turn, with_objects: bool) -> None:
        if self.chat:
            kind = "react_user" if self.mode == "react" else "user"
            self._add_message("assistant", turn.output)
            self._add_message("user", self.prompts.rendered(kind, turn, with_objects))
        elif self._split is not None:
            self._grow(self.prompts.rendered("completion", turn, with_objects))

    def _grow(self, piece: str) -> None:
        """Append to the raw prompt's kept text, its trailing white space held apart."""
        tail = self._space + piece
        kept = tail.rstrip() if self.prompts.generation.trim_end else tail
        if kept:
            self._text.append(kept)
            self._json.append(encode_json(kept)[1:-1])
            self._space = tail[len(kept) :]
        else:
            self._space = tail

    def _prompt(self, any_turns: bool) -> tuple[str, Encoded]:
        """The raw prompt of this call: the kept text, what follows the history, the cue."""
        cue = self.prompts.strings["react_cue"] if self.mode == "react" and any_turns else ""
        end = f"\n{cue}" if cue else ""
        after = self._split[1] if self._split is not None else ""
        if self.prompts.generation.trim_end:
            rest = after.rstrip()
            more = self._space + rest + end if rest else end
        else:
            more = self._space + after + end
        text = "".join((*self._text, more))
        return text, Encoded("prompt", (*self._json, encode_json(more)[1:]))
