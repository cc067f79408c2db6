"""What an LLM agent reads at a decision, without a model (``cpartnr prompts show``).

:func:`first_prompt` plays the episode up to the agent's first decision with an
:class:`~cpartnr.agents.llm.agent.LLMAgent` whose client takes the request instead of
sending it, so the text is exactly what a run would send (same code path, same pack).
``cpartnr prompts show --run`` reads a later decision's prompt from a run's event log.
"""

from __future__ import annotations

import difflib
import json
from typing import cast

from cpartnr.agents.llm.agent import LLMAgent
from cpartnr.errors import CpartnrError
from cpartnr.llm.client import LLMClient, LLMRequest, LLMResponse
from cpartnr.llm.options import LLMOptions
from cpartnr.protocol.actions import Action, parse_call
from cpartnr.protocol.agent import HUMAN, ROBOT, AgentUsage, EpisodeView, Observation
from cpartnr.scene.models import Scene
from cpartnr.sim.config import SimConfig
from cpartnr.sim.engine import run_episode
from cpartnr.tasks.models import Episode

Prompt = str | list[dict[str, str]]
AGENT_IDS = {"robot": ROBOT, "human": HUMAN}


class _Captured(Exception):
    def __init__(self, request: LLMRequest) -> None:
        super().__init__("captured")
        self.request = request


class _CaptureClient:
    """Stands for the LLM client: takes the first request and stops the episode."""

    def __init__(self, options: LLMOptions) -> None:
        self.options = options

    async def complete(self, request: LLMRequest) -> LLMResponse:
        raise _Captured(request)


class _Waiter:
    """The other agent: it waits (its decisions do not change the first observation)."""

    kind = "wait"

    def reset(self, view: EpisodeView) -> None:
        """Nothing to forget."""

    async def act(self, observation: Observation) -> Action:
        """Always ``Wait[]``."""
        return parse_call("Wait[]")

    def usage(self) -> AgentUsage:
        """No LLM calls."""
        return AgentUsage()


async def first_prompt(
    scene: Scene, episode: Episode, agent_id: str, config: SimConfig, options: LLMOptions
) -> Prompt:
    """The prompt of ``agent_id``'s first decision in the episode (chat messages or text)."""
    client = cast(LLMClient, _CaptureClient(options))  # it only ever takes one request
    agent = LLMAgent(agent_id, client=client, options=options, list_states=options.list_states)
    other = HUMAN if agent_id == ROBOT else ROBOT
    try:
        await run_episode(scene, episode, {agent_id: agent, other: _Waiter()}, config)
    except _Captured as captured:
        request = captured.request
        if request.prompt is not None:
            return request.prompt
        return [dict(m) for m in request.messages]
    raise CpartnrError(f"{agent_id} made no decision in {episode.episode_id}")


def as_text(prompt: Prompt) -> str:
    """A raw prompt as it is; chat messages as ``=== role ===`` then the content, each."""
    if isinstance(prompt, str):
        return prompt
    return "".join(f"=== {m['role']} ===\n{m['content']}\n" for m in prompt)


def as_json(prompt: Prompt) -> str:
    """The prompt as JSON (the request's ``messages`` or ``prompt``)."""
    key = "prompt" if isinstance(prompt, str) else "messages"
    return json.dumps({key: prompt}, ensure_ascii=False, indent=1)


def diff(a: str, b: str, a_name: str, b_name: str) -> str:
    """A unified diff of two prompts, line by line (empty when they are equal)."""
    lines = difflib.unified_diff(
        a.splitlines(keepends=True), b.splitlines(keepends=True), a_name, b_name
    )
    return "".join(lines)
