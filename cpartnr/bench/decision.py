"""``decision``: the engine's overhead per decision, with agents that answer at once.

The scripted pair plays a sample of val episodes (every condition) once, and its actions
are recorded; then :class:`~cpartnr.bench.workload.ReplayAgent` s replay them, so the
agents cost nothing and the same trajectories are walked. The overhead of a decision is
the wall time the engine spends from one answer to the next request (perception, the
skill's effects, scoring, the event log, SimPy, the episode's set-up and close spread
over its decisions). Figures: median and p99 over all decisions of a repeat (median of
the repeats), the mean, the same median without the event log, and a breakdown by part
from one cProfile run (shares of the profiled time, scaled to the unprofiled mean).
"""

from __future__ import annotations

import asyncio
import statistics

from cpartnr.bench.core import Figure, Target, percentile, summarize
from cpartnr.bench.profile import Breakdown, profile
from cpartnr.bench.workload import DecisionClock, Recorded, Workload, record, replay

TARGET = Target(40.0, "max", "median <= 40 us per decision")
SIZES = {True: (10, 2), False: (200, 7)}
"""quick -> (episodes x conditions to replay, repeats)."""


def _once(workload: Workload, recorded: list[Recorded], record_events: bool) -> list[float]:
    """One replay of the sample: the overhead of every decision, in microseconds."""
    clock = DecisionClock()
    asyncio.run(replay(workload, recorded, clock, record_events))
    return [ns / 1000.0 for ns in clock.samples_ns]


def _figures(runs: list[list[float]], events: bool, n_episodes: int) -> list[Figure]:
    medians = [statistics.median(r) for r in runs]
    p99s = [percentile(r, 99) for r in runs]
    means = [statistics.fmean(r) for r in runs]
    details: dict[str, float | int | str] = {
        "decisions": len(runs[0]),
        "episodes": n_episodes,
        "event_log": "on" if events else "off",
    }
    if not events:
        return [summarize("decision", "overhead_median_no_events", "us", medians, details=details)]
    return [
        summarize("decision", "overhead_median", "us", medians, TARGET, details),
        summarize("decision", "overhead_p99", "us", p99s, details=details),
        summarize("decision", "overhead_mean", "us", means, details=details),
    ]


def _breakdown_figures(found: Breakdown, mean_us: float, decisions: int) -> list[Figure]:
    """One figure per part: its share of the profile times the unprofiled mean overhead."""
    out: list[Figure] = []
    for part, share in found.shares().items():
        us = share * mean_us
        out.append(
            summarize(
                "decision",
                f"breakdown_{part}",
                "us",
                [us],
                details={
                    "share_pct": round(100 * share, 1),
                    "profiled_us": round(1e6 * found.total_s * share / max(decisions, 1), 1),
                },
            )
        )
    top = "; ".join(f"{name} {1e6 * s / max(decisions, 1):.1f}" for name, s in found.top)
    out[-1].details["top_own_us_per_decision_profiled"] = top
    return out


def run(quick: bool) -> list[Figure]:
    """Record the sample, replay it with and without the event log, then profile it."""
    workload = Workload.load()
    n_jobs, repeats = SIZES[quick]
    recorded = asyncio.run(record(workload, workload.jobs(n_jobs)))
    figures: list[Figure] = []
    for events in (True, False):
        _once(workload, recorded, events)  # warm-up: path caches, imports
        runs = [_once(workload, recorded, events) for _ in range(repeats)]
        figures.extend(_figures(runs, events, len(recorded)))
    decisions = sum(r.decisions for r in recorded)
    found = profile(lambda: asyncio.run(replay(workload, recorded, None, True)))
    mean_us = figures[2].median
    figures.extend(_breakdown_figures(found, mean_us, decisions))
    return figures
