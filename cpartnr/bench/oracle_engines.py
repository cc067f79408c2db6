"""The oracle's planner three ways, on the stage problems of ``bench oracle``'s val sample.

``python -m cpartnr.bench.oracle_engines [SIZE]`` solves every stage problem of the sample
(the oracle's own, rebuilt from its solved results) with, in turn per problem:

- ``cpartnr``: cpartnr's engine as the oracle runs it (one per process, kind check skipped);
- ``cpartnr-checked``: the same engine with unified-planning's problem-kind check;
- ``up_fast_downward``: ``up_fast_downward``'s own engine (``name="fast-downward"``, the same
  ``lama-first`` configuration), which runs Fast Downward's driver and its translator in
  new interpreters; its kind check refuses the oracle's bounded integer walking times, so
  it is skipped.

It prints the planner time per episode (its stages summed) and how many plans equal the
oracle's. Not one of ``cpartnr bench``'s figures: it measures a design choice
(docs/architecture.md, "The oracle's planner"), not a target.
"""

from __future__ import annotations

import statistics
import sys
import time
import warnings
from typing import TYPE_CHECKING

from cpartnr.bench.oracle import sample
from cpartnr.bench.workload import Workload

if TYPE_CHECKING:
    from unified_planning.engines import Engine
    from unified_planning.model import Problem


def _engines() -> dict[str, Engine]:
    import unified_planning.shortcuts as up

    from cpartnr.planning.engine import ENGINE, register
    from cpartnr.planning.searches import SEARCHES

    up.get_environment().credits_stream = None
    register()
    lama = SEARCHES["lama-first"]
    ours: Engine = up.OneshotPlanner(name=ENGINE, params={"searches": [(lama, None)]})
    ours.skip_checks = True
    checked: Engine = up.OneshotPlanner(name=ENGINE, params={"searches": [(lama, None)]})
    theirs: Engine = up.OneshotPlanner(
        name="fast-downward",
        params={"fast_downward_search_config": lama, "log_level": "warning"},
    )
    theirs.skip_checks = True
    return {"cpartnr": ours, "cpartnr-checked": checked, "up_fast_downward": theirs}


def _stage_problems(workload: Workload, size: int) -> list[list[Problem]]:
    """Each sampled episode's stage problems, as the oracle built them."""
    from cpartnr.planning import compile_task, load_domain, solve_episode
    from cpartnr.planning.compile import build_problem
    from cpartnr.planning.solve import stage_problems

    domain = load_domain()
    out = []
    for episode in sample(workload.episodes, size):
        scene = workload.scenes[episode.scene_id]
        result = solve_episode(scene, episode, cache_dir=None, domain=domain)
        task = compile_task(scene, episode)
        out.append(
            [
                build_problem(
                    domain, task, list(sp.facts), list(sp.goals), f"stage-{sp.stage}", True
                )
                for sp in stage_problems(scene, episode, result)
                if sp.goals
            ]
        )
    return out


def main(size: int = 40) -> None:
    """Solve the sample's stage problems with each engine in turn; print the figures."""
    from cpartnr.planning.planners import _steps

    engines = _engines()
    episodes = _stage_problems(Workload.load(), size)
    seconds: dict[str, list[float]] = {name: [] for name in engines}
    same: dict[str, int] = dict.fromkeys(engines, 0)
    for problems in episodes:
        spent = dict.fromkeys(engines, 0.0)
        plans: dict[str, list[object]] = {name: [] for name in engines}
        for problem in problems:
            for name, engine in engines.items():
                start = time.perf_counter()
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    result = engine.solve(problem, timeout=60.0)
                spent[name] += time.perf_counter() - start
                plans[name].append(None if result.plan is None else _steps(result.plan))
        for name in engines:
            seconds[name].append(spent[name])
            same[name] += plans[name] == plans["cpartnr"]
    print(f"{len(episodes)} episodes, {sum(map(len, episodes))} stage problems")
    for name, values in seconds.items():
        print(
            f"{name}: median {statistics.median(values):.3f} s, mean "
            f"{statistics.fmean(values):.3f} s, max {max(values):.3f} s per episode; "
            f"plans equal to cpartnr's: {same[name]}/{len(values)}"
        )


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:2]))
