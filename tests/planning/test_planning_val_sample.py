"""A sample of the generated val split: compiled problems parse with the ``pddl`` package,
and the oracle's plans succeed in the simulator (the whole split is ``cpartnr oracle val``)."""

from __future__ import annotations

import asyncio
import tempfile
from pathlib import Path

import pddl
import pytest

from cpartnr.planning import (
    DomainModel,
    OracleResult,
    PlanStatus,
    build_schedule,
    compile_task,
    solve_episode,
)
from cpartnr.planning.domain import domain_path
from cpartnr.planning.export import pddl_problem, problem_text, read_domain
from cpartnr.planning.solve import stage_problems
from cpartnr.runner.oracle import replay_schedule
from cpartnr.tasks.dataset import Dataset, load_dataset

SAMPLE = 12


@pytest.fixture(scope="module")
def val() -> Dataset:
    return load_dataset("val")


def _sample(dataset: Dataset) -> list[str]:
    """Every category combination once, then evenly spaced episodes, SAMPLE in all."""
    picked: dict[tuple[str, ...], str] = {}
    for e in dataset.episodes:
        picked.setdefault(e.categories, e.episode_id)
    ids = list(picked.values())
    step = max(len(dataset.episodes) // SAMPLE, 1)
    ids += [e.episode_id for e in dataset.episodes[::step] if e.episode_id not in ids]
    return ids[:SAMPLE]


@pytest.fixture(scope="module")
def solved(val: Dataset, domain: DomainModel) -> dict[str, OracleResult]:
    out = {}
    for episode_id in _sample(val):
        episode = val.episode(episode_id)
        out[episode_id] = solve_episode(val.scene_of(episode), episode, domain=domain)
    return out


def test_sampled_episodes_are_solved_and_succeed_in_the_simulator(
    val: Dataset, solved: dict[str, OracleResult]
) -> None:
    assert len(solved) == SAMPLE
    for episode_id, result in solved.items():
        episode = val.episode(episode_id)
        scene = val.scene_of(episode)
        assert result.status == PlanStatus.SOLVED, (episode_id, result.reason)
        schedule = build_schedule(compile_task(scene, episode), result.plan)
        outcome, failures = asyncio.run(replay_schedule(scene, episode, schedule))
        assert failures == [] and outcome.metrics.success, episode_id
        assert schedule.makespan <= (result.cost_steps or 0)


def test_compiled_stage_problems_parse_with_the_pddl_package(
    val: Dataset, solved: dict[str, OracleResult]
) -> None:
    parsed_domain = read_domain(domain_path())
    for episode_id, result in solved.items():
        episode = val.episode(episode_id)
        scene = val.scene_of(episode)
        task = compile_task(scene, episode)
        for sp in stage_problems(scene, episode, result):
            problem = pddl_problem(parsed_domain, task, list(sp.facts), list(sp.goals), episode_id)
            text = problem_text(problem)
            with tempfile.TemporaryDirectory() as tmp:
                path = Path(tmp) / "problem.pddl"
                path.write_text(text, encoding="utf-8")
                back = pddl.parse_problem(path)
            assert problem_text(back) == text, (episode_id, sp.stage)
            assert back.goal == problem.goal and set(back.init) == set(problem.init)
