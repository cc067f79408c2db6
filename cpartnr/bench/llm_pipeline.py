"""``llm-pipeline``: LLM decisions per second against a stub server, vs. the ideal C / L.

The stub (:mod:`cpartnr.bench.stub_server`, its own process on 127.0.0.1) answers every
completion after L ms with ``Wait[]``. C val episodes run at once in one event loop, both
agents of each an :class:`~cpartnr.agents.llm.agent.LLMAgent` on one shared
:class:`~cpartnr.llm.client.LLMClient` (no cache, ``max_in_flight`` = C), through the real
prompt rendering, HTTP client and engine. Both agents of an episode wait 600 steps per
decision from step 0, so they always decide at the same instant, and the engine's driver
has both their calls in flight together: C episodes in flight are 2C calls in flight
(``max_in_flight`` = 2C), and the ideal is 2C / L decisions per second (what a server that
takes exactly L per call allows). The figure is decisions per wall second over the ideal;
the stub reports the most calls it held at once, to show the 2C was reached.

The step limit is set so each agent makes about as many decisions as the paper's agents
(R 13.67 / H 13.62 planning cycles).
"""

from __future__ import annotations

import asyncio
import statistics
import time
from dataclasses import dataclass

from cpartnr.agents.llm.agent import LLMAgent
from cpartnr.agents.llm.prompt import PromptSet
from cpartnr.bench.core import Figure, Target, summarize
from cpartnr.bench.stub_server import StubProcess
from cpartnr.bench.workload import Job, Workload, decisions
from cpartnr.llm.client import LLMClient
from cpartnr.llm.options import LLMOptions
from cpartnr.protocol.agent import AGENT_IDS, Agent
from cpartnr.runner.heap import frozen_heap
from cpartnr.sim.engine import run_episode

TARGET_C, TARGET_L_MS = 64, 200.0
TARGET = Target(0.9, "min", f">= 90% of ideal 2C/L at C={TARGET_C}, L={TARGET_L_MS:.0f} ms")
CALLS_PER_EPISODE = len(AGENT_IDS)
"""Calls in flight per episode: both agents decide at every instant of this workload."""


@dataclass(frozen=True)
class Plan:
    """The sizes of one benchmark run."""

    delay_ms: float
    concurrency: tuple[int, ...]
    step_limit: int
    repeats: int


FULL = Plan(TARGET_L_MS, (1, 8, 64, 256), 8400, 3)
QUICK = Plan(20.0, (1, 8), 1800, 1)


@dataclass(frozen=True)
class Sample:
    """One measurement at one C: decisions, wall and CPU seconds, the stub's peak in flight."""

    decisions: int
    wall_s: float
    cpu_s: float
    server_peak: int

    @property
    def rate(self) -> float:
        """Decisions per wall second."""
        return self.decisions / self.wall_s


async def _episodes(
    workload: Workload, jobs: list[Job], url: str, step_limit: int, prompts: PromptSet
) -> int:
    in_flight = max(1, CALLS_PER_EPISODE * len(jobs))
    options = LLMOptions(urls=[url], model="stub", max_in_flight=in_flight, cache_path=None)
    async with LLMClient(options) as client:

        async def one(job: Job) -> int:
            episode, condition = job
            agents: dict[str, Agent] = {
                aid: LLMAgent(aid, client=client, prompts=prompts) for aid in AGENT_IDS
            }
            config = workload.configs[condition].replace(step_limit=step_limit)
            outcome = await run_episode(
                workload.scenes[episode.scene_id],
                episode,
                agents,
                config,
                geometry=workload.geometries[episode.scene_id],
                record_events=True,
            )
            if outcome.error is not None:
                raise RuntimeError(f"llm-pipeline episode failed: {outcome.error}")
            return decisions(outcome)

        counts = await asyncio.gather(*(one(job) for job in jobs))
    return sum(counts)


def _measure(
    workload: Workload, stub: StubProcess, c: int, plan: Plan, prompts: PromptSet
) -> Sample:
    jobs = workload.jobs(c)
    stub.stats(reset=True)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    n = asyncio.run(_episodes(workload, jobs, stub.url, plan.step_limit, prompts))
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    return Sample(n, wall, cpu, stub.stats()["max_in_flight"])


def _figure(c: int, samples: list[Sample], plan: Plan) -> Figure:
    ideal = CALLS_PER_EPISODE * c / (plan.delay_ms / 1000.0)
    ratios = [s.rate / ideal for s in samples]
    target = TARGET if (c, plan.delay_ms) == (TARGET_C, TARGET_L_MS) else None
    details: dict[str, float | int | str] = {
        "decisions_per_s": round(statistics.median(s.rate for s in samples), 1),
        "ideal_per_s": round(ideal, 1),
        "latency_ms": plan.delay_ms,
        "episodes_in_flight": c,
        "server_peak_in_flight": max(s.server_peak for s in samples),
        "decisions": samples[0].decisions,
        "cpu_us_per_decision": round(
            1e6 * statistics.median(s.cpu_s / s.decisions for s in samples), 1
        ),
    }
    return summarize("llm-pipeline", f"efficiency_C{c}", "of ideal", ratios, target, details)


def run(quick: bool) -> list[Figure]:
    """Start the stub, warm up, then measure each C ``repeats`` times."""
    plan = QUICK if quick else FULL
    workload = Workload.load()
    prompts = PromptSet.load()
    figures: list[Figure] = []
    # The stub stops by itself after an hour: far beyond a healthy run, short for an orphan.
    # The loaded split is frozen out of the collector's passes, as a sweep does.
    with StubProcess(plan.delay_ms, lifetime_s=3600.0) as stub, frozen_heap():
        _measure(workload, stub, min(plan.concurrency[-1], 8), plan, prompts)  # warm-up
        for c in plan.concurrency:
            samples = [_measure(workload, stub, c, plan, prompts) for _ in range(plan.repeats)]
            figures.append(_figure(c, samples, plan))
    return figures
