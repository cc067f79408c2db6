"""The LLM ReAct agent: one LLM call per planning cycle (semantics.md).

Each :meth:`LLMAgent.act` renders the prompt (the task, then every earlier output and
the observation after it), asks the shared :class:`~cpartnr.llm.client.LLMClient`, and
parses the answer: free text with :func:`~cpartnr.protocol.actions.parse_react` in
``react`` mode, JSON with an enum of well-formed calls in ``constrained`` mode. A bad
answer becomes an action carrying its parse error, which the engine reports back as an
observation; only an infrastructure failure (:class:`~cpartnr.errors.LLMError`) escapes.

The prompt fits the server's context exactly: its pieces are counted with the server's
tokenizer (:mod:`cpartnr.llm.tokens`; each text once per episode) and the history is cut
(:func:`~cpartnr.agents.llm.prompt.plan_cut`) so that prompt plus ``max_tokens`` fit.
Between two cuts the prompt only grows, so the server's prefix cache evaluates only the
new turn; each call records the share of its prompt that the previous call began with.

Every call is recorded: the engine takes the records of the last ``act`` with
:meth:`LLMAgent.drain_calls` and writes them to the event log. The episode's usage
counts, besides calls and tokens, ``history_cuts``, ``truncated_answers`` (answers cut
by ``max_tokens``) and ``reused_prompt_tokens``.
"""

from __future__ import annotations

from dataclasses import dataclass

from cpartnr.agents.llm.constrained import (
    action_choices,
    action_schema,
    parse_constrained,
    response_format,
)
from cpartnr.agents.llm.context import ContextInput, full, strategy
from cpartnr.agents.llm.prompt import Budget, Cut, Opening, PromptSet, Turn, plan_cut, prompt_size
from cpartnr.agents.llm.transcript import Transcript
from cpartnr.llm.client import LLMClient, LLMRequest, LLMResponse
from cpartnr.llm.options import LLMOptions
from cpartnr.protocol.actions import STOP_TOKEN, Action, parse_react
from cpartnr.protocol.agent import AgentUsage, EpisodeView, Observation

PIECE_TOKENS = 8
"""Tokens a chat template adds around one message (ChatML adds 5) or a prompt piece."""
MARGIN_TOKENS = 32
"""Tokens of safety once per prompt: the template's start, the answer's cue, and the
pieces' boundaries (counted apart, two texts can take a token more than joined)."""
CHARS_MARGIN = 80


@dataclass(frozen=True)
class LLMCallRecord:
    """One LLM call of one agent, for the event log.

    Attributes:
        agent_id: who called.
        step: the sim step of the decision.
        model: the model name.
        prompt: the prompt: the chat messages (``{"role", "content"}`` each), or the raw
            prompt of the completions endpoint.
        output: the completion text.
        prompt_tokens: as the server counted them.
        completion_tokens: as the server counted them.
        latency_s: the generation's wall time (the stored one on a cache hit, so a
            replay logs the same value).
        cached: whether the cache answered (not for the event log: a replay differs).
        action: the parsed action's text.
        parse_error: the observation text of a parse error, or None.
        finish_reason: the server's (``length``: cut by ``max_tokens``).
        reused_share: the share of this prompt (in characters) that the previous call's
            prompt began with: what a prefix cache can reuse (0 on the first call).
        history_cut: the new cut if this call shortened the history, else None.
    """

    agent_id: str
    step: int
    model: str
    prompt: str | list[dict[str, str]]
    output: str
    prompt_tokens: int
    completion_tokens: int
    latency_s: float
    cached: bool
    action: str
    parse_error: str | None
    finish_reason: str = ""
    reused_share: float = 0.0
    history_cut: Cut | None = None


class LLMAgent:
    """An agent whose every decision is one completion of an OpenAI-compatible model.

    Args:
        agent_id: ``agent_0`` (robot) or ``agent_1`` (human).
        client: the run's shared client.
        options: the run's LLM options (action mode, prompts); the client's by default.
        sample_index: which sample of each prompt (repeated runs of one episode).
        prompts: loaded templates (by default from ``options.prompts_dir``).
        list_states: list object states in the world text (SimConfig ``list_states``).
    """

    def __init__(
        self,
        agent_id: str,
        *,
        client: LLMClient,
        options: LLMOptions | None = None,
        sample_index: int = 0,
        prompts: PromptSet | None = None,
        list_states: bool = False,
    ) -> None:
        self.agent_id = agent_id
        self.list_states = list_states
        self.client = client
        self.options = options if options is not None else client.options
        self.kind = f"llm:{self.options.model}"
        self.sample_index = sample_index
        self.prompts = (
            prompts
            if prompts is not None
            else PromptSet.load(self.options.prompts_dir, self.options.prompt_hints)
        )
        self._strategy = strategy(self.options.context)
        self._view: EpisodeView | None = None
        self._note = self.prompts.omitted_note(9999)  # the longest note an episode needs
        self.reset_state()

    def reset_state(self) -> None:
        """Forget the episode's history, counts and calls."""
        self._opening = Opening()
        self._first_text = ""
        self._shown = Opening()
        self._turns: list[Turn] = []
        self._pending: str | None = None
        self._cut = Cut()
        self._sizes: dict[str, int] = {}
        self._last_prompt = ""
        self._last_messages: tuple[dict[str, str], ...] = ()
        self._last_chars = 0
        self._transcript = Transcript(self.prompts, self.options.endpoint, self.options.action_mode)
        self._usage = AgentUsage()
        self._calls: list[LLMCallRecord] = []

    def reset(self, view: EpisodeView) -> None:
        """Forget the previous episode and take this one's view."""
        self._view = view
        self.reset_state()

    async def act(self, observation: Observation) -> Action:
        """One planning cycle: prompt, call, parse.

        Raises:
            LLMError: the server gave no answer within the retry limit.
            RuntimeError: ``act`` before ``reset``.
        """
        view = self._view
        if view is None:
            raise RuntimeError("LLMAgent.act before reset")
        if self._pending is None and not self._turns:
            self._first_text = observation.text
            world = observation.world.to_text(self.list_states)
            self._opening = self.prompts.opening(
                view, self.options.action_mode, world, observation.text
            )
        elif self._pending is not None:
            self._turns.append(self.prompts.turn(self._pending, observation, self.list_states))
        if self._strategy is full:
            self._shown = self._opening
            cut = await self._next_cut(self._cut)
            new_cut = cut if cut != self._cut else None
            self._cut = cut
        else:
            mode, first = self.options.action_mode, self._first_text
            world = observation.world.to_text(self.list_states)
            now = self.prompts.opening(view, mode, world, first)
            shown = self._strategy(ContextInput(self.prompts, self._opening, now, self._turns))
            self._shown = shown.opening
            base = Cut(shown.dropped, shown.dropped)
            cut = await self._next_cut(base)
            new_cut = cut if cut != base else None
            self._cut = cut
        request, message_choice = self._request(view, observation)
        response = await self.client.complete(request)
        action = self._parse(response.text, message_choice)
        share = self._reuse(request)
        self._account(response, action, share, new_cut is not None)
        self._record(observation.step, request, response, action, share, new_cut)
        self._pending = self._history_text(response.text)
        return action

    async def _budget(self) -> tuple[Budget, bool] | None:
        """The prompt budget and whether it is in tokens (None: the whole history fits)."""
        opts = self.options
        note = self._note
        if opts.context_chars is not None:
            return Budget(opts.context_chars, 0, CHARS_MARGIN, len(note)), False
        context = opts.context_limit
        if context is None:
            return None
        await self._measure([note])
        limit = context - opts.max_tokens
        return Budget(limit, PIECE_TOKENS, MARGIN_TOKENS, self._sizes[note]), True

    async def _next_cut(self, base: Cut) -> Cut:
        """The cut of this call: ``base`` while the prompt fits, else a new one."""
        planned = await self._budget()
        if planned is None:
            return base
        budget, in_tokens = planned
        measure = self._sizes.__getitem__ if in_tokens else len
        opening, turns = self._shown, self._turns
        if in_tokens:
            await self._measure(self.prompts.pieces(opening, turns, base))
        size = prompt_size(self.prompts, opening, turns, base, budget, measure)
        if size <= budget.limit:
            return base
        widest = Cut(base.dropped, max(base.bare, len(turns) - 1))
        if in_tokens:
            await self._measure(self.prompts.pieces(opening, turns, widest))
        return plan_cut(self.prompts, opening, turns, base, budget, measure)

    async def _measure(self, texts: list[str]) -> None:
        """Count the tokens of the texts not counted yet in this episode."""
        for text in texts:
            if text not in self._sizes:
                self._sizes[text] = await self.client.tokens.count(text)

    def _request(self, view: EpisodeView, observation: Observation) -> tuple[LLMRequest, str]:
        # Only the turns new since the last call are rendered and encoded (Transcript).
        messages, prompt, encoded = self._transcript.render(self._shown, self._turns, self._cut)
        if self.options.action_mode == "react":
            request = LLMRequest(
                messages, prompt, stop=_STOP, sample_index=self.sample_index, encoded=encoded
            )
            return request, ""
        message_choice = self.prompts.strings["message_choice"]
        choices = action_choices(
            view, observation.world, room=observation.position_room, message_choice=message_choice
        )
        with_message = message_choice in choices
        schema = action_schema(choices, with_message)
        fmt = response_format(schema, self.options.resolved_schema_format)
        # No stop string: it could cut the JSON short.
        request = LLMRequest(
            messages, prompt, fmt, stop=(), sample_index=self.sample_index, encoded=encoded
        )
        return request, message_choice

    def _reuse(self, request: LLMRequest) -> float:
        """The share of this prompt that the previous one began with (in characters).

        A chat counts each message as its role and content between two marks; one that
        only appended to the last call's begins with all of that one's characters.
        """
        if request.prompt is not None or not request.messages:
            text = request.prompt or ""
            previous, self._last_prompt = self._last_prompt, text
            return common_prefix(previous, text) / len(text) if text else 0.0
        messages, chars = request.messages, self._transcript.chars
        before, self._last_messages = self._last_messages, messages
        known, self._last_chars = self._last_chars, chars
        if self._transcript.extended and messages[: len(before)] == before:
            return known / chars if chars else 0.0
        previous, text = _marked(before), _marked(messages)
        return common_prefix(previous, text) / len(text) if text else 0.0

    def _parse(self, text: str, message_choice: str) -> Action:
        if self.options.action_mode == "react":
            return parse_react(text, self.options.lenient_parser)
        return parse_constrained(
            text,
            message_choice=message_choice,
            error=self.prompts.strings["constrained_parse_error"],
        )

    def _account(self, response: LLMResponse, action: Action, share: float, cut: bool) -> None:
        usage = self._usage
        usage.calls += 1
        usage.prompt_tokens += response.prompt_tokens
        usage.completion_tokens += response.completion_tokens
        usage.cache_hits += int(response.cached)
        usage.parse_errors += int(action.error is not None)
        usage.llm_wall_s += response.wall_s
        usage.history_cuts += int(cut)
        usage.truncated_answers += int(response.finish_reason == "length")
        usage.reused_prompt_tokens += round(share * response.prompt_tokens)

    def _record(
        self,
        step: int,
        request: LLMRequest,
        response: LLMResponse,
        action: Action,
        share: float,
        cut: Cut | None,
    ) -> None:
        chat = self.options.endpoint == "chat"
        # The messages are the transcript's own, never changed after they are made.
        prompt = list(request.messages) if chat else (request.prompt or "")
        self._calls.append(
            LLMCallRecord(
                agent_id=self.agent_id,
                step=step,
                model=self.options.model,
                prompt=prompt,
                output=response.text,
                prompt_tokens=response.prompt_tokens,
                completion_tokens=response.completion_tokens,
                latency_s=response.latency_s,
                cached=response.cached,
                action=action.text,
                parse_error=action.error,
                finish_reason=response.finish_reason,
                reused_share=round(share, 4),
                history_cut=cut,
            )
        )

    def _history_text(self, output: str) -> str:
        """The output as later prompts show it (:meth:`PromptSet.answer_text`)."""
        cued = self.options.endpoint == "completions" and bool(self._turns)
        opts = self.options
        return self.prompts.answer_text(output, opts.action_mode, cued, opts.lenient_parser)

    def usage(self) -> AgentUsage:
        """Calls, tokens, cache hits, parse errors and LLM wall time of this episode."""
        return self._usage

    def drain_calls(self) -> list[LLMCallRecord]:
        """The calls made since the last drain (the last ``act``'s one), oldest first."""
        calls, self._calls = self._calls, []
        return calls


_STOP = (STOP_TOKEN,)


def _marked(messages: tuple[dict[str, str], ...]) -> str:
    """A chat as one text for the reuse share: each message's role and content, marked."""
    return "".join(f"\x00{m['role']}\x01{m['content']}" for m in messages)


def common_prefix(a: str, b: str) -> int:
    """The length of the common start of two strings (string compares, not a char loop).

    A binary search that compares only the part past what is known to agree: its
    compares add up to the strings' length, not that times its logarithm.
    """
    if b.startswith(a):
        return len(a)
    low, high = 0, min(len(a), len(b))
    while low < high:  # a[:low] == b[:low], and they differ before high + 1
        middle = (low + high + 1) // 2
        if a[low:middle] == b[low:middle]:
            low = middle
        else:
            high = middle - 1
    return low


def make_llm_agent(
    agent_id: str,
    *,
    client: LLMClient,
    options: LLMOptions | None = None,
    sample_index: int = 0,
    list_states: bool = False,
) -> LLMAgent:
    """The registry's factory for kind ``llm`` (``cpartnr.agents.registry``)."""
    return LLMAgent(
        agent_id,
        client=client,
        options=options,
        sample_index=sample_index,
        list_states=list_states,
    )


__all__ = ["LLMAgent", "LLMCallRecord", "make_llm_agent"]
