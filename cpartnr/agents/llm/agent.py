"""The LLM ReAct agent: one LLM call per planning cycle (semantics.md).

Each :meth:`LLMAgent.act` renders the prompt (the task, then every earlier output and
the observation after it), asks the shared :class:`~cpartnr.llm.client.LLMClient`, and
parses the answer: free text with :func:`~cpartnr.protocol.actions.parse_react` in
``react`` mode, JSON with an enum of well-formed calls in ``constrained`` mode. A bad
answer becomes an action carrying its parse error, which the engine reports back as an
observation; only an infrastructure failure (:class:`~cpartnr.errors.LLMError`) escapes.

Every call is recorded: the engine takes the records of the last ``act`` with
:meth:`LLMAgent.drain_calls` and writes them to the event log.
"""

from __future__ import annotations

from dataclasses import dataclass

from cpartnr.agents.llm.constrained import (
    action_choices,
    action_schema,
    parse_constrained,
    response_format,
)
from cpartnr.agents.llm.prompt import PromptSet, Turn
from cpartnr.llm.client import LLMClient, LLMRequest, LLMResponse
from cpartnr.llm.options import LLMOptions
from cpartnr.protocol.actions import STOP_TOKEN, Action, parse_react
from cpartnr.protocol.agent import AgentUsage, EpisodeView, Observation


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
        self.prompts = prompts if prompts is not None else PromptSet.load(self.options.prompts_dir)
        self._view: EpisodeView | None = None
        self._opening = ""
        self._turns: list[Turn] = []
        self._pending: str | None = None
        self._usage = AgentUsage()
        self._calls: list[LLMCallRecord] = []

    def reset(self, view: EpisodeView) -> None:
        """Forget the previous episode and take this one's view."""
        self._view = view
        self._opening = ""
        self._turns = []
        self._pending = None
        self._usage = AgentUsage()
        self._calls = []

    async def act(self, observation: Observation) -> Action:
        """One planning cycle: prompt, call, parse.

        Raises:
            LLMError: the server gave no answer within the retry limit.
            RuntimeError: ``act`` before ``reset``.
        """
        view = self._view
        if view is None:
            raise RuntimeError("LLMAgent.act before reset")
        world = observation.world.to_text(self.list_states)
        if self._pending is None and not self._turns:
            self._opening = self.prompts.opening(
                view, self.options.action_mode, world, observation.text
            )
        elif self._pending is not None:
            self._turns.append(Turn(self._pending, observation.text, world))
        request, message_choice = self._request(view, observation)
        response = await self.client.complete(request)
        action = self._parse(response.text, message_choice)
        self._account(response, action)
        self._record(observation.step, request, response, action)
        self._pending = self._history_text(response.text)
        return action

    def _request(self, view: EpisodeView, observation: Observation) -> tuple[LLMRequest, str]:
        budget = self.options.prompt_budget
        messages: tuple[dict[str, str], ...] = ()
        prompt: str | None = None
        if self.options.endpoint == "chat":
            messages = tuple(self.prompts.chat(self._opening, self._turns, budget))
        else:
            prompt = self.prompts.completion(
                self._opening, self._turns, budget, self.options.action_mode
            )
        if self.options.action_mode == "react":
            return LLMRequest(
                messages, prompt, stop=(STOP_TOKEN,), sample_index=self.sample_index
            ), ""
        message_choice = self.prompts.strings["message_choice"]
        choices = action_choices(
            view, observation.world, room=observation.position_room, message_choice=message_choice
        )
        with_message = message_choice in choices
        schema = action_schema(choices, with_message)
        fmt = response_format(schema, self.options.schema_format)
        # No stop string: it could cut the JSON short.
        request = LLMRequest(messages, prompt, fmt, stop=(), sample_index=self.sample_index)
        return request, message_choice

    def _parse(self, text: str, message_choice: str) -> Action:
        if self.options.action_mode == "react":
            return parse_react(text)
        return parse_constrained(
            text,
            message_choice=message_choice,
            error=self.prompts.strings["constrained_parse_error"],
        )

    def _account(self, response: LLMResponse, action: Action) -> None:
        usage = self._usage
        usage.calls += 1
        usage.prompt_tokens += response.prompt_tokens
        usage.completion_tokens += response.completion_tokens
        usage.cache_hits += int(response.cached)
        usage.parse_errors += int(action.error is not None)
        usage.llm_wall_s += response.wall_s

    def _record(
        self, step: int, request: LLMRequest, response: LLMResponse, action: Action
    ) -> None:
        chat = self.options.endpoint == "chat"
        prompt = [dict(m) for m in request.messages] if chat else (request.prompt or "")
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
            )
        )

    def _history_text(self, output: str) -> str:
        """The output as later prompts show it.

        ReAct text is cut at the stop token; on the completions endpoint the ``Thought:``
        cue the raw prompt ended with is put back in front.
        """
        if self.options.action_mode != "react":
            return output.strip()
        text = output.split(STOP_TOKEN, 1)[0].strip()
        if self.options.endpoint == "completions":
            text = f"{self.prompts.strings['react_cue']} {text}"
        return text

    def usage(self) -> AgentUsage:
        """Calls, tokens, cache hits, parse errors and LLM wall time of this episode."""
        return self._usage

    def drain_calls(self) -> list[LLMCallRecord]:
        """The calls made since the last drain (the last ``act``'s one), oldest first."""
        calls, self._calls = self._calls, []
        return calls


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
