"""The planner's status says no more than the planner knows, and only proofs are cached."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from unified_planning.engines import PlanGenerationResultStatus as S
from unified_planning.shortcuts import (
    BoolType,
    Fluent,
    InstantaneousAction,
    Object,
    Problem,
    UserType,
)

from cpartnr.planning import DomainModel, PlanStatus, planners, solve_episode
from cpartnr.planning.engine import exit_status
from cpartnr.planning.planners import PlannerRun, PlannerSettings, run_planner
from cpartnr.scene.models import Scene
from cpartnr.tasks.models import Episode

INCOMPLETE = "ehc(ff())"
"""Enforced hill-climbing: a search that gives up without proving anything."""


def _one_way_problem() -> Any:
    """A robot must end where it started with a key, but the corridor goes one way only.

    Every goal fact is reachable while deletes are ignored, so neither the translator
    nor the initial state's heuristic tells it apart from a solvable task; only search.
    """
    loc = UserType("Loc")
    at = Fluent("at", BoolType(), l=loc)
    edge = Fluent("edge", BoolType(), x=loc, y=loc)
    key_at = Fluent("key_at", BoolType(), l=loc)
    has = Fluent("has", BoolType())
    move = InstantaneousAction("move", x=loc, y=loc)
    x, y = move.parameters
    move.add_precondition(at(x))
    move.add_precondition(edge(x, y))
    move.add_effect(at(x), False)
    move.add_effect(at(y), True)
    pick = InstantaneousAction("pick", l=loc)
    (here,) = pick.parameters
    pick.add_precondition(at(here))
    pick.add_precondition(key_at(here))
    pick.add_effect(has, True)
    pick.add_effect(key_at(here), False)
    problem = Problem("one_way")
    for fluent in (at, edge, key_at, has):
        problem.add_fluent(fluent, default_initial_value=False)
    problem.add_action(move)
    problem.add_action(pick)
    a, b, c, d = (Object(n, loc) for n in "abcd")
    problem.add_objects([a, b, c, d])
    problem.set_initial_value(at(a), True)
    for u, v in ((a, b), (b, c), (c, d), (d, b)):
        problem.set_initial_value(edge(u, v), True)
    problem.set_initial_value(key_at(c), True)
    problem.add_goal(has)
    problem.add_goal(at(a))
    return problem


@pytest.fixture()
def ehc(monkeypatch: pytest.MonkeyPatch) -> PlannerSettings:
    """Settings of an incomplete Fast Downward search (registered for this test only)."""
    monkeypatch.setitem(planners.SEARCHES, "ehc", INCOMPLETE)
    return PlannerSettings("fast-downward", "ehc", 30.0)  # type: ignore[arg-type]


@pytest.mark.parametrize("search", ["lmcut", "lama-first"])
def test_a_complete_search_proves_an_unsolvable_task_unsolvable(search: str) -> None:
    run = run_planner(_one_way_problem(), PlannerSettings(search=search), 30.0)  # type: ignore[arg-type]
    assert run.status == PlanStatus.UNSOLVABLE and run.steps == ()
    assert "proved" in run.reason


def test_an_incomplete_search_that_gives_up_leaves_the_task_unsolved(
    ehc: PlannerSettings,
) -> None:
    run = run_planner(_one_way_problem(), ehc, 30.0)
    assert run.status == PlanStatus.UNSOLVED and run.steps == () and not run.optimal
    assert "incomplete" in run.reason


def test_an_incomplete_search_is_not_cached_as_unsolvable(
    tmp_path: Path,
    tiny_scene: Scene,
    catalogue: dict[str, Episode],
    domain: DomainModel,
    ehc: PlannerSettings,
) -> None:
    # Hill-climbing gives up on this solvable episode: no proof, so nothing is stored.
    episode = catalogue["cat_two_of_three"]
    gave_up = solve_episode(tiny_scene, episode, search="ehc", domain=domain, cache_dir=tmp_path)
    assert gave_up.status == PlanStatus.UNSOLVED and gave_up.plan == ()
    assert list(tmp_path.glob("*.json")) == []
    again = solve_episode(tiny_scene, episode, search="ehc", domain=domain, cache_dir=tmp_path)
    assert not again.cached and again.status == PlanStatus.UNSOLVED
    assert solve_episode(tiny_scene, episode, domain=domain).status == PlanStatus.SOLVED


def test_a_proven_unsolvable_episode_is_cached(
    tmp_path: Path, tiny_scene: Scene, catalogue: dict[str, Episode], domain: DomainModel
) -> None:
    episode = catalogue["cat_unsolvable_within_table"]
    proven = solve_episode(tiny_scene, episode, search="lmcut", domain=domain, cache_dir=tmp_path)
    assert proven.status == PlanStatus.UNSOLVABLE and not proven.optimal
    assert len(list(tmp_path.glob("*.json"))) == 1
    again = solve_episode(tiny_scene, episode, search="lmcut", domain=domain, cache_dir=tmp_path)
    assert again.cached and again.status == PlanStatus.UNSOLVABLE


def test_unsolved_and_timed_out_solves_are_tried_again(
    tmp_path: Path,
    tiny_scene: Scene,
    catalogue: dict[str, Episode],
    domain: DomainModel,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    episode = catalogue["cat_move"]

    def gives_up(problem: Any, settings: PlannerSettings, timeout: float) -> PlannerRun:
        return PlannerRun(PlanStatus.UNSOLVED, (), 0.01, "the search ended without a plan")

    real = planners.run_planner
    monkeypatch.setattr("cpartnr.planning.solve.run_planner", gives_up)
    first = solve_episode(tiny_scene, episode, domain=domain, cache_dir=tmp_path)
    assert first.status == PlanStatus.UNSOLVED and first.plan == () and not first.status.proven
    assert list(tmp_path.glob("*.json")) == []
    monkeypatch.setattr("cpartnr.planning.solve.run_planner", real)
    late = solve_episode(tiny_scene, episode, domain=domain, cache_dir=tmp_path, time_limit=1e-9)
    assert late.status == PlanStatus.TIMEOUT and list(tmp_path.glob("*.json")) == []
    solved = solve_episode(tiny_scene, episode, domain=domain, cache_dir=tmp_path)
    assert solved.status == PlanStatus.SOLVED and not solved.cached
    assert len(list(tmp_path.glob("*.json"))) == 1


def test_lmcut_plans_are_labelled_optimal_and_lama_plans_not(
    tiny_scene: Scene, catalogue: dict[str, Episode], domain: DomainModel, tmp_path: Path
) -> None:
    episode = catalogue["cat_move"]
    optimal = solve_episode(tiny_scene, episode, search="lmcut", domain=domain, cache_dir=tmp_path)
    lama = solve_episode(tiny_scene, episode, search="lama-first", domain=domain)
    assert optimal.status == lama.status == PlanStatus.SOLVED
    assert optimal.optimal and not lama.optimal
    assert optimal.cost_steps is not None and lama.cost_steps is not None
    assert optimal.cost_steps <= lama.cost_steps
    cached = solve_episode(tiny_scene, episode, search="lmcut", domain=domain, cache_dir=tmp_path)
    assert cached.cached and cached.optimal


@pytest.mark.parametrize(
    ("code", "optimal", "status"),
    [
        (0, False, S.UNSOLVABLE_INCOMPLETELY),  # "success" without a plan proves nothing...
        (0, True, S.UNSOLVABLE_PROVEN),  # ... unless the search is complete
        (10, False, S.UNSOLVABLE_PROVEN),
        (11, False, S.UNSOLVABLE_PROVEN),
        (12, False, S.UNSOLVABLE_INCOMPLETELY),
        (13, False, S.UNSOLVABLE_INCOMPLETELY),
        (21, False, S.TIMEOUT),
        (23, True, S.TIMEOUT),
        (22, False, S.MEMOUT),
        (34, False, S.UNSUPPORTED_PROBLEM),
        (35, False, S.INTERNAL_ERROR),
    ],
)
def test_fast_downward_exit_codes_map_as_in_up_fast_downward(
    code: int, optimal: bool, status: Any
) -> None:
    assert exit_status(code, optimal) == status


def test_a_plan_exists_exactly_when_solved() -> None:
    with pytest.raises(ValueError, match="carries no plan"):
        PlannerRun(PlanStatus.UNSOLVED, (), 0.0, optimal=True)
    assert [s for s in PlanStatus if s.proven] == [PlanStatus.SOLVED, PlanStatus.UNSOLVABLE]
