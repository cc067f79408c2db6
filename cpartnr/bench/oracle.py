"""``oracle``: the PDDL oracle's solve time per val episode, and the whole split from it.

An evenly spaced sample of val is solved with :func:`cpartnr.planning.solve_episode`
(Fast Downward, lama-first, the default) with its cache off, after one warm-up solve that
pays the planner's imports and the domain's parsing. Per repeat: the median, p90 and max
over the sample; the whole split is extrapolated as the sample's mean times the split's
size over two worker processes (2 cores, perfectly shared: a lower bound on its wall).
"""

from __future__ import annotations

import statistics
import time
from collections import Counter

from cpartnr.bench.core import Figure, Target, percentile, summarize
from cpartnr.bench.workload import Workload
from cpartnr.tasks.models import Episode

MEDIAN_TARGET = Target(0.5, "max", "median <= 0.5 s per episode")
SPLIT_TARGET = Target(300.0, "max", "whole val split <= 5 min on 2 cores")
CORES = 2
SIZES = {True: (2, 1), False: (40, 2)}
"""quick -> (sample size, repeats)."""


def sample(episodes: list[Episode], size: int) -> list[Episode]:
    """``size`` episodes evenly spaced over the split (the first one included)."""
    step = max(1, len(episodes) // size)
    return episodes[::step][:size]


def _solve_all(workload: Workload, chosen: list[Episode]) -> tuple[list[float], Counter[str]]:
    from cpartnr.planning import solve_episode

    times: list[float] = []
    statuses: Counter[str] = Counter()
    for episode in chosen:
        start = time.perf_counter()
        result = solve_episode(
            workload.scenes[episode.scene_id],
            episode,
            cache_dir=None,
            geometry=workload.geometries[episode.scene_id],
        )
        times.append(time.perf_counter() - start)
        statuses[result.status.value] += 1
    return times, statuses


def run(quick: bool) -> list[Figure]:
    """Solve the sample ``repeats`` times after a warm-up solve."""
    size, repeats = SIZES[quick]
    workload = Workload.load()
    chosen = sample(workload.episodes, size)
    _solve_all(workload, chosen[:1])
    runs = [_solve_all(workload, chosen) for _ in range(repeats)]
    statuses = ", ".join(f"{k} {v}" for k, v in sorted(runs[-1][1].items()))
    details: dict[str, float | int | str] = {"sample": len(chosen), "statuses": statuses}
    whole = [statistics.fmean(t) * len(workload.episodes) / CORES for t, _ in runs]
    return [
        summarize(
            "oracle",
            "solve_median",
            "s",
            [statistics.median(t) for t, _ in runs],
            MEDIAN_TARGET,
            details,
        ),
        summarize(
            "oracle", "solve_p90", "s", [percentile(t, 90) for t, _ in runs], details=details
        ),
        summarize("oracle", "solve_max", "s", [max(t) for t, _ in runs], details=details),
        summarize(
            "oracle",
            "whole_split_extrapolated",
            "s",
            whole,
            SPLIT_TARGET,
            {"episodes": len(workload.episodes), "cores": CORES, "sample": len(chosen)},
        ),
    ]
