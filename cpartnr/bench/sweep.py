"""``sweep``: the full scripted ablation (val x the five conditions) with 1 and 2 workers.

It calls the runner's :func:`~cpartnr.runner.sweep.sweep` in-process, as ``cpartnr ablate
--agents scripted --no-oracle --no-report`` does, into a fresh temporary run directory
each time (so nothing is resumed). The figure is the wall time of that call: loading the
split, opening the run directory, forking the workers, playing every episode and writing
every result line (the CLI's interpreter start and summary table are not in it; the
``startup`` benchmark covers the former). Episodes per second come with it.
"""

from __future__ import annotations

import statistics
import tempfile
import time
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


def run_sweep(workers: int, limit: int | None) -> tuple[float, SweepStats]:
    """One sweep into a new temporary run directory: its wall seconds and its stats."""
    request = ablation_request(workers, limit)
    with tempfile.TemporaryDirectory(prefix="cpartnr-bench-") as tmp:
        start = time.perf_counter()
        outcome = sweep(request, Path(tmp) / "run")
        wall = time.perf_counter() - start
    if outcome.stats.errors:
        raise RuntimeError(f"the benchmark sweep had {outcome.stats.errors} episode errors")
    return wall, outcome.stats


def _measure(workers: int, limit: int | None, repeats: int, warmup: int) -> Figure:
    stats: list[SweepStats] = []

    def once() -> float:
        wall, got = run_sweep(workers, limit)
        stats.append(got)
        return wall

    walls = repeat(once, repeats, warmup)
    kept = stats[warmup:]
    tasks = kept[-1].ran
    target = TARGET if workers == 2 and limit is None else None
    details: dict[str, float | int | str] = {
        "episodes": tasks,
        "episodes_per_s": round(tasks / statistics.median(walls), 1),
        "played_s_median": round(statistics.median(s.wall_s for s in kept), 3),
    }
    name = f"wall_{workers}_worker" + ("s" if workers > 1 else "")
    return summarize("sweep", name, "s", walls, target, details)


def run(quick: bool) -> list[Figure]:
    """The ablation with 1 and with 2 workers, ``repeats`` times each after one warm-up."""
    limit, repeats = SIZES[quick]
    # One warm-up in all: it fills the OS file cache and the imports both counts share.
    return [_measure(1, limit, repeats, warmup=1), _measure(2, limit, repeats, warmup=0)]
