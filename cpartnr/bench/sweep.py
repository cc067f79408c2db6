"""``sweep``: the full scripted ablation (val x the five conditions) with 1 and 2 workers.

It calls the runner's :func:`~cpartnr.runner.sweep.sweep` in-process, as ``cpartnr ablate
--agents scripted --no-oracle --no-report`` does, into a fresh temporary run directory
each time (so nothing is resumed). The figure is the wall time of that call: loading the
split, opening the run directory, forking the workers, playing every episode and writing
every result line (the CLI's interpreter start and summary table are not in it; the
``startup`` benchmark covers the former). Episodes per second come with it, and the CPU
seconds of the sweep and its workers: on a shared machine the wall time is noisy, the
CPU time much less so.
"""

from __future__ import annotations

import resource
import statistics
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from cpartnr.bench.core import Figure, Target, repeat, summarize
from cpartnr.runner.episode import AgentSpec
from cpartnr.runner.sweep import SweepRequest, SweepStats, sweep
from cpartnr.sim.config import CONDITIONS

TARGET = Target(15.0, "max", "full scripted ablation <= 15 s with 2 workers")
FULL_EPISODES = 1000
SIZES = {True: (4, 1), False: (None, 3)}
"""quick -> (episode limit, repeats); None: the whole val split."""


def ablation_request(workers: int, limit: int | None) -> SweepRequest:
    """The scripted ablation of ``cpartnr ablate``: val, every condition, no event logs."""
    scripted = AgentSpec("scripted")
    return SweepRequest(
        split="val",
        conditions=CONDITIONS,
        robot=scripted,
        human=scripted,
        limit=limit,
        save_events=False,
        workers=workers,
    )


@dataclass(frozen=True)
class SweepRun:
    """One timed sweep: wall seconds, CPU seconds (this process and its workers), its stats."""

    wall_s: float
    cpu_s: float
    stats: SweepStats


def cpu_seconds() -> float:
    """CPU time of this process and of its finished child processes so far."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def run_sweep(workers: int, limit: int | None) -> SweepRun:
    """One sweep into a new temporary run directory."""
    request = ablation_request(workers, limit)
    with tempfile.TemporaryDirectory(prefix="cpartnr-bench-") as tmp:
        cpu0, start = cpu_seconds(), time.perf_counter()
        outcome = sweep(request, Path(tmp) / "run")
        wall, cpu = time.perf_counter() - start, cpu_seconds() - cpu0
    if outcome.stats.errors:
        raise RuntimeError(f"the benchmark sweep had {outcome.stats.errors} episode errors")
    return SweepRun(wall, cpu, outcome.stats)


def _measure(workers: int, limit: int | None, repeats: int, warmup: int) -> Figure:
    runs: list[SweepRun] = []

    def once() -> float:
        got = run_sweep(workers, limit)
        runs.append(got)
        return got.wall_s

    walls = repeat(once, repeats, warmup)
    kept = runs[warmup:]
    tasks = kept[-1].stats.ran
    target = TARGET if workers == 2 and limit is None else None
    details: dict[str, float | int | str] = {
        "episodes": tasks,
        "episodes_per_s": round(tasks / statistics.median(walls), 1),
        "cpu_s_median": round(statistics.median(r.cpu_s for r in kept), 2),
        "cpu_ms_per_episode": round(1000 * statistics.median(r.cpu_s for r in kept) / tasks, 3),
    }
    name = f"wall_{workers}_worker" + ("s" if workers > 1 else "")
    return summarize("sweep", name, "s", walls, target, details)


def run(quick: bool) -> list[Figure]:
    """The ablation with 1 and with 2 workers, ``repeats`` times each after one warm-up."""
    limit, repeats = SIZES[quick]
    # One warm-up in all: it fills the OS file cache and the imports both counts share.
    return [_measure(1, limit, repeats, warmup=1), _measure(2, limit, repeats, warmup=0)]
