"""cpartnr's Fast Downward engine, asked for through unified-planning's engine factory."""

from __future__ import annotations

import io
import os

import pytest
import unified_planning.shortcuts as up
from unified_planning.engines import PlanGenerationResultStatus as S
from unified_planning.engines import ValidationResultStatus
from unified_planning.model import Problem

from cpartnr.planning import DomainModel, compile_task
from cpartnr.planning.compile import build_problem, state_facts
from cpartnr.planning.engine import (
    ENGINE,
    OPTIMAL_ENGINE,
    FastDownwardEngine,
    OptimalFastDownwardEngine,
    register,
    search_binary,
    translate,
)
from cpartnr.planning.solve import _StagedRun
from cpartnr.scene.models import Scene
from cpartnr.tasks.models import Episode
from cpartnr.tasks.state import WorldState


def _corridor(goal_reachable: bool) -> Problem:
    """A robot walks a one-way corridor a -> b -> c (with costs) to c, or to c and back to a.

    Going back is impossible, but only a search finds out: with deletes ignored both
    goals are reachable, and they are not mutually exclusive.
    """
    loc = up.UserType("Loc")
    at = up.Fluent("at", up.BoolType(), l=loc)
    edge = up.Fluent("edge", up.BoolType(), x=loc, y=loc)
    seen = up.Fluent("seen", up.BoolType(), l=loc)
    move = up.InstantaneousAction("move", x=loc, y=loc)
    x, y = move.parameters
    move.add_precondition(at(x))
    move.add_precondition(edge(x, y))
    move.add_effect(at(x), False)
    move.add_effect(at(y), True)
    move.add_effect(seen(y), True)
    problem = Problem("corridor")
    problem.add_fluent(at, default_initial_value=False)
    problem.add_fluent(edge, default_initial_value=False)
    problem.add_fluent(seen, default_initial_value=False)
    problem.add_action(move)
    a, b, c = (up.Object(n, loc) for n in "abc")
    problem.add_objects([a, b, c])
    problem.set_initial_value(at(a), True)
    problem.set_initial_value(edge(a, b), True)
    problem.set_initial_value(edge(b, c), True)
    problem.add_goal(at(c) if goal_reachable else up.And(seen(c), at(a)))
    problem.add_quality_metric(up.MinimizeActionCosts({move: up.Int(3)}))
    return problem


@pytest.fixture(scope="module", autouse=True)
def _registered() -> None:
    up.get_environment().credits_stream = None
    register()


def test_both_engines_are_in_the_factory_and_registering_again_changes_nothing() -> None:
    engines = up.get_environment().factory.engines
    register()
    assert up.get_environment().factory.engines == engines
    assert {ENGINE, OPTIMAL_ENGINE} <= set(engines)
    with up.OneshotPlanner(name=ENGINE) as planner:
        assert type(planner) is FastDownwardEngine and planner.name == ENGINE
    with up.OneshotPlanner(name=OPTIMAL_ENGINE) as planner:
        assert type(planner) is OptimalFastDownwardEngine


def test_a_plan_from_the_factory_engine_is_valid_and_labelled_by_its_guarantee() -> None:
    problem = _corridor(goal_reachable=True)
    for name, status in ((ENGINE, S.SOLVED_SATISFICING), (OPTIMAL_ENGINE, S.SOLVED_OPTIMALLY)):
        with up.OneshotPlanner(name=name) as planner:
            result = planner.solve(problem, timeout=30.0)
        assert result.status == status and result.engine_name == name
        assert [str(a) for a in result.plan.actions] == ["move(a, b)", "move(b, c)"]
        with up.PlanValidator(problem_kind=problem.kind) as validator:
            assert validator.validate(problem, result.plan).status == ValidationResultStatus.VALID


def test_only_a_complete_search_proves_that_no_plan_exists() -> None:
    problem = _corridor(goal_reachable=False)
    with up.OneshotPlanner(name=OPTIMAL_ENGINE) as planner:
        assert planner.solve(problem, timeout=30.0).status == S.UNSOLVABLE_PROVEN
    # Enforced hill-climbing gives up without a proof.
    with up.OneshotPlanner(name=ENGINE, params={"searches": [("ehc(ff())", None)]}) as planner:
        result = planner.solve(problem, timeout=30.0)
    assert result.status == S.UNSOLVABLE_INCOMPLETELY and result.plan is None


def test_the_timeout_is_honoured_and_a_capped_search_hands_over() -> None:
    problem = _corridor(goal_reachable=True)
    with up.OneshotPlanner(name=ENGINE) as planner:
        assert planner.solve(problem, timeout=0.0).status == S.TIMEOUT
    chain = [("astar(blind())", 0.0), ("astar(lmcut())", None)]
    with up.OneshotPlanner(name=ENGINE, params={"searches": chain}) as planner:
        out = io.StringIO()
        result = planner.solve(problem, timeout=30.0, output_stream=out)
    assert result.status == S.SOLVED_SATISFICING and len(result.plan.actions) == 2
    assert "Solution found" in out.getvalue()


def test_a_search_fast_downward_rejects_is_an_error_not_a_verdict() -> None:
    bad = [("no_such_search()", None)]
    with up.OneshotPlanner(name=ENGINE, params={"searches": bad}) as planner:
        result = planner.solve(_corridor(goal_reachable=True), timeout=30.0)
    assert result.status == S.INTERNAL_ERROR and result.plan is None
    assert "no_such_search" in result.log_messages[0].message


def test_unknown_parameters_and_no_search_are_refused() -> None:
    with pytest.raises(ValueError, match="unknown engine parameters: depth"):
        FastDownwardEngine(depth=3)
    with pytest.raises(ValueError, match="at least one search"):
        FastDownwardEngine(searches=())


def test_the_search_binary_is_the_drivers_and_runs() -> None:
    binary = search_binary()
    assert binary.is_file() and os.access(binary, os.X_OK)
    assert binary.parent.parent.name == "release"


def test_translation_depends_only_on_its_input() -> None:
    from unified_planning.io import PDDLWriter

    texts = []
    for reachable in (True, False, True):
        writer = PDDLWriter(_corridor(goal_reachable=reachable))
        texts.append(translate(writer.get_domain(), writer.get_problem()))
    assert texts[0] == texts[2] != texts[1]
    assert texts[0].startswith("begin_version")


@pytest.mark.parametrize("episode_id", ["cat_move", "cat_temporal", "cat_two_of_three"])
def test_every_oracle_problem_is_of_a_kind_the_engine_supports(
    episode_id: str, tiny_scene: Scene, catalogue: dict[str, Episode], domain: DomainModel
) -> None:
    # The oracle skips the kind check; this is the check it relies on, with and without costs.
    episode = catalogue[episode_id]
    task = compile_task(tiny_scene, episode)
    run = _StagedRun(task, WorldState.initial(tiny_scene, episode))
    goals = task.spec.stage_goal(0, run.recorded())
    facts = state_facts(task, run.world, run.positions)
    for costs in (True, False):
        problem = build_problem(domain, task, facts, goals, "stage-0", True, costs)
        assert FastDownwardEngine.supports(problem.kind), problem.kind
    with up.OneshotPlanner(name=ENGINE) as planner:
        assert planner.solve(problem, timeout=30.0).status == S.SOLVED_SATISFICING
