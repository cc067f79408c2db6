"""``ray-sweep``: the full scripted ablation on the Ray executor against the fork executor.

Both play val x the five conditions with two workers (two actors), through the same
runner and the same chunking, with no event logs, from the same process. The fork figure
is :func:`cpartnr.bench.sweep.run_sweep`'s; the Ray figure is the wall time of starting a
local Ray instance and its actors, playing every task and collecting every result line
(written to a results file as the sweep's driver does), then shutting Ray down. Its
details split that time: ``startup_s`` (``ray.init`` and the actors loading the split),
``play_s`` (chunks out, result lines back) and ``shutdown_s``; ``ratio`` is Ray's wall
over fork's.
"""

from __future__ import annotations

import asyncio
import statistics
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from cpartnr.bench.core import Figure, repeat, summarize
from cpartnr.bench.sweep import SIZES, ablation_request, run_sweep
from cpartnr.runner.ray_executor import RayExecutor, RunnerSpec
from cpartnr.runner.sweep import plan_tasks, select_episodes

WORKERS = 2


@dataclass(frozen=True)
class RayRun:
    """One timed Ray sweep: the wall time and its three parts."""

    wall_s: float
    startup_s: float
    play_s: float
    shutdown_s: float
    tasks: int


def run_ray_sweep(workers: int, limit: int | None) -> RayRun:
    """The ablation of :func:`~cpartnr.bench.sweep.ablation_request` on a fresh local Ray."""
    from cpartnr.tasks.dataset import load_dataset

    request = ablation_request(workers, limit)
    start = time.perf_counter()
    episodes = select_episodes(load_dataset(request.split).episodes, request.limit)
    tasks = plan_tasks(episodes, request.conditions)
    spec = RunnerSpec.for_sweep(request, episodes, "bench", None)
    executor = RayExecutor(spec, num_cpus=workers)
    errors = 0
    with tempfile.TemporaryDirectory(prefix="cpartnr-bench-") as tmp:
        try:
            executor.start()
            started = time.perf_counter()
            with (Path(tmp) / "results.jsonl").open("w", encoding="utf-8") as fh:

                async def drive() -> int:
                    bad = 0
                    async for finished in executor.results(tasks):
                        fh.write(finished.line + "\n")
                        bad += int(not finished.ok)
                    return bad

                errors = asyncio.run(drive())
            played = time.perf_counter()
        finally:
            executor.close()
    end = time.perf_counter()
    if errors:
        raise RuntimeError(f"the benchmark sweep had {errors} episode errors")
    return RayRun(end - start, started - start, played - started, end - played, len(tasks))


def run(quick: bool) -> list[Figure]:
    """Ray and fork, two workers each, ``repeats`` times after one warm-up of the fork sweep."""
    limit, repeats = SIZES[quick]
    fork_walls = repeat(lambda: run_sweep(WORKERS, limit).wall_s, repeats, warmup=1)
    runs: list[RayRun] = []

    def once() -> float:
        got = run_ray_sweep(WORKERS, limit)
        runs.append(got)
        return got.wall_s

    ray_walls = repeat(once, repeats, warmup=0)
    fork_med, ray_med = statistics.median(fork_walls), statistics.median(ray_walls)
    details: dict[str, float | int | str] = {
        "episodes": runs[-1].tasks,
        "startup_s_median": round(statistics.median(r.startup_s for r in runs), 2),
        "play_s_median": round(statistics.median(r.play_s for r in runs), 2),
        "shutdown_s_median": round(statistics.median(r.shutdown_s for r in runs), 2),
        "fork_wall_s_median": round(fork_med, 2),
        "ratio": round(ray_med / fork_med, 2),
    }
    return [
        summarize("ray-sweep", "wall_fork_2_workers", "s", fork_walls, None, {}),
        summarize("ray-sweep", "wall_ray_2_actors", "s", ray_walls, None, details),
    ]
