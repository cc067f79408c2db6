"""``prompt-context``: prompt tokens per planning cycle and the share reused, per strategy.

The scripted pair plays val episodes (each in the five conditions) once and its actions
are recorded; then two :class:`~cpartnr.agents.llm.agent.LLMAgent` s replay them, one per
context strategy (docs/llm.md, "Context strategies"), each asking a client that answers
with the next recorded action (``Thought: ...`` and the call) at once. So every strategy
walks the same trajectories, the prompts are the ones a run would send (built-in pack,
chat endpoint), and no model is involved. The figures, per strategy:

- ``tokens_per_cycle_<strategy>``: prompt tokens per call, counted with the estimate of
  :func:`cpartnr.llm.tokens.estimate` (2.5 characters per token, the client's fallback);
- ``reused_share_<strategy>``: the share of the prompt tokens that the agent's previous
  prompt began with (what a server's prefix cache can skip), over all calls.

The figures are counts, not timings: one repeat, the same on every machine.
"""

from __future__ import annotations

import asyncio

from cpartnr.agents.llm.agent import LLMAgent
from cpartnr.bench.core import Figure, summarize
from cpartnr.bench.workload import Recorded, Workload, record
from cpartnr.llm.client import LLMRequest, LLMResponse
from cpartnr.llm.options import LLMOptions
from cpartnr.llm.tokens import estimate
from cpartnr.protocol.actions import Action

STRATEGIES = ("full", "window:4", "digest")
SIZES = {True: 5, False: 50}
"""quick -> (episode, condition) jobs: 1 or 10 val episodes in the five conditions."""


class _ReplayClient:
    """Answers each request with the next recorded action (``Done[]`` when none is left)."""

    def __init__(self, options: LLMOptions, actions: tuple[Action, ...]) -> None:
        self.options = options
        self.actions = actions
        self.calls = 0

    async def complete(self, request: LLMRequest) -> LLMResponse:
        action = self.actions[self.calls] if self.calls < len(self.actions) else None
        self.calls += 1
        call = action.text if action is not None else "Done[]"
        text = f"Thought: {action.thought if action and action.thought else 'next'}\n{call}"
        prompt = request.prompt or "".join(m["content"] for m in request.messages)
        return LLMResponse(text, estimate(prompt), estimate(text), 0.0, 0.0, False, 1, "stop")


async def _replay(
    workload: Workload, recorded: list[Recorded], context: str
) -> tuple[int, float, int]:
    """Prompt tokens, reused tokens and calls of every agent of every job."""
    tokens, reused, calls = 0, 0.0, 0
    options = LLMOptions(model="replay", context=context)
    for job in recorded:
        agents = {}
        for agent_id, actions in job.actions.items():
            client = _ReplayClient(options, actions)
            agents[agent_id] = LLMAgent(agent_id, client=client, options=options)  # type: ignore[arg-type]
        outcome = await workload.run(job.episode, job.condition, dict(agents), record_events=False)
        if outcome.error is not None:
            raise RuntimeError(f"prompt-context: {job.episode.episode_id}: {outcome.error}")
        for agent in agents.values():
            usage = agent.usage()
            tokens += usage.prompt_tokens
            reused += usage.reused_prompt_tokens
            calls += usage.calls
    return tokens, reused, calls


def run(quick: bool) -> list[Figure]:
    """Replay the recorded jobs under each strategy and report tokens and reuse."""
    workload = Workload.load()
    jobs = workload.jobs(SIZES[quick])
    recorded = asyncio.run(record(workload, jobs))
    figures: list[Figure] = []
    for context in STRATEGIES:
        tokens, reused, calls = asyncio.run(_replay(workload, recorded, context))
        details: dict[str, float | int | str] = {"jobs": len(jobs), "calls": calls}
        name = context.replace(":", "")
        per_cycle = tokens / max(1, calls)
        share = reused / tokens if tokens else 0.0
        figures.append(
            summarize(
                "prompt-context", f"tokens_per_cycle_{name}", "tokens", [per_cycle], details=details
            )
        )
        figures.append(summarize("prompt-context", f"reused_share_{name}", "of prompt", [share]))
    return figures
