"""``embedded-llm``: the embedded server on val prompts: seconds per cycle, reuse, peak RSS.

The embedded llama.cpp server (:class:`~cpartnr.llm.server.LocalServer`, SmolLM2-135M,
its default threads, batches and prompt cache) serves both
:class:`~cpartnr.agents.llm.agent.LLMAgent` of one val episode in each of the five
conditions, ``LOCAL_IN_FLIGHT`` episodes at once, as ``cpartnr ablate --agents llm --llm
local`` plays them. A thread polls the server process's resident memory (psutil) every
:data:`POLL_S`. The figures:

- ``s_per_cycle``: the generation time of one completion (median over the calls; the
  wait behind other episodes' calls excluded), against :data:`CYCLE_TARGET` (3 s);
- ``prompt_tokens_per_cycle``: prompt tokens per call, as the server counted them;
- ``reused_share``: the share of the prompt tokens that the agent's previous prompt
  began with (what the prefix cache can skip), over all calls;
- ``peak_rss``: the server's peak resident memory, against :data:`TARGET` (2 GiB).

Each agent plans at most 14 times, about the paper's mean (13.67 robot, 13.62 human);
quick mode plays one episode in one condition, 2 cycles per agent.
"""

from __future__ import annotations

import asyncio
import statistics
import threading
import time
from dataclasses import dataclass, field

from cpartnr.agents.llm.agent import LLMAgent
from cpartnr.bench.core import Figure, Target, summarize
from cpartnr.bench.workload import Job, Workload
from cpartnr.llm.client import LLMClient, LLMRequest, LLMResponse
from cpartnr.llm.options import LOCAL_IN_FLIGHT, LLMOptions
from cpartnr.llm.server import CACHE_BYTES, LocalServer
from cpartnr.protocol.agent import AGENT_IDS

TARGET = Target(2.0, "max", "embedded server's peak RSS <= 2 GiB over a 5-condition val set")
CYCLE_TARGET = Target(3.0, "max", "median <= 3 s per planning cycle (issue 26)")
POLL_S = 0.1


@dataclass(frozen=True)
class Plan:
    """The size of one run: jobs (episode x condition) and planning cycles per agent."""

    jobs: int
    cycles: int


FULL = Plan(5, 14)
QUICK = Plan(1, 2)


@dataclass
class RSSPoller:
    """Polls one process's RSS in a thread; ``peak`` is the highest seen, in bytes."""

    pid: int
    peak: int = 0
    _stop: threading.Event = field(default_factory=threading.Event)

    def run(self) -> None:
        """Poll until :meth:`stop` (or until the process is gone)."""
        import psutil

        proc = psutil.Process(self.pid)
        while not self._stop.is_set():
            try:
                self.peak = max(self.peak, int(proc.memory_info().rss))
            except psutil.Error:
                return
            self._stop.wait(POLL_S)

    def stop(self) -> None:
        """End the polling."""
        self._stop.set()


@dataclass
class Totals:
    """What the agents of all jobs did."""

    walls: list[float] = field(default_factory=list)
    prompt_tokens: int = 0
    reused_tokens: int = 0
    cuts: int = 0
    truncated: int = 0
    errors: list[str] = field(default_factory=list)


class TimedClient(LLMClient):
    """The shared client, noting the generation time of every answer."""

    def __init__(self, options: LLMOptions, server: LocalServer) -> None:
        super().__init__(options, health=server.check)
        self.latencies: list[float] = []

    async def complete(self, request: LLMRequest) -> LLMResponse:
        """Answer, and note the answer's generation time."""
        response = await super().complete(request)
        self.latencies.append(response.latency_s)
        return response


async def _play(workload: Workload, jobs: list[Job], client: LLMClient) -> Totals:
    totals = Totals()
    limit = asyncio.Semaphore(LOCAL_IN_FLIGHT)

    async def one(job: Job) -> None:
        episode, condition = job
        agents = {aid: LLMAgent(aid, client=client) for aid in AGENT_IDS}
        async with limit:
            outcome = await workload.run(episode, condition, dict(agents), record_events=False)
        if outcome.error is not None:
            totals.errors.append(outcome.error)
        for agent in agents.values():
            usage = agent.usage()
            totals.prompt_tokens += usage.prompt_tokens
            totals.reused_tokens += int(usage.reused_prompt_tokens)
            totals.cuts += int(usage.history_cuts)
            totals.truncated += int(usage.truncated_answers)

    await asyncio.gather(*(one(job) for job in jobs))
    return totals


async def _measure(plan: Plan) -> tuple[Totals, int, dict[str, float | int | str]]:
    workload = Workload.load()
    workload.configs = {
        name: config.replace(max_planning_cycles=plan.cycles)
        for name, config in workload.configs.items()
    }
    jobs = workload.jobs(plan.jobs)
    options = LLMOptions(local=True)
    async with LocalServer(model_alias=options.model, seed=options.seed) as server:
        assert server.pid is not None
        poller = RSSPoller(server.pid)
        thread = threading.Thread(target=poller.run, daemon=True)
        thread.start()
        local = options.model_copy(update={"urls": [server.url], "max_in_flight": 1})
        started = time.perf_counter()
        try:
            client = TimedClient(local, server)
            async with client:
                totals = await _play(workload, jobs, client)
                totals.walls = list(client.latencies)
                tokenize = client.tokens.requests
                method = client.tokens.method
        finally:
            poller.stop()
            thread.join()
    details: dict[str, float | int | str] = {
        "jobs": len(jobs),
        "calls": len(totals.walls),
        "wall_s": round(time.perf_counter() - started, 1),
        "history_cuts": totals.cuts,
        "truncated_answers": totals.truncated,
        "tokenize_requests": tokenize,
        "token_count": method,
        "cache_bytes": CACHE_BYTES,
        "errors": len(totals.errors),
    }
    return totals, poller.peak, details


def run(quick: bool) -> list[Figure]:
    """Play the jobs once against a fresh embedded server and report its figures."""
    plan = QUICK if quick else FULL
    totals, peak, details = asyncio.run(_measure(plan))
    if totals.errors:
        raise RuntimeError(f"embedded-llm episode failed: {totals.errors[0]}")
    calls = max(1, len(totals.walls))
    per_cycle = totals.prompt_tokens / calls
    share = totals.reused_tokens / totals.prompt_tokens if totals.prompt_tokens else 0.0
    details["mean_s_per_cycle"] = round(statistics.fmean(totals.walls or [0.0]), 3)
    name = "embedded-llm"
    return [
        summarize(name, "s_per_cycle", "s", totals.walls or [0.0], CYCLE_TARGET, details),
        summarize(name, "prompt_tokens_per_cycle", "tokens", [per_cycle]),
        summarize(name, "reused_share", "of prompt", [share]),
        summarize(name, "peak_rss", "GiB", [peak / 2**30], TARGET),
    ]
