"""Goal formulas against the evaluator: a formula holds on the PDDL atoms of a world exactly
when the evaluator says the proposition (or the constrained pair) holds in that world."""

from __future__ import annotations

from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cpartnr.planning.compile import AGENTS, compile_task, start_name, state_facts
from cpartnr.planning.formula import FALSE, TRUE, Atom, conj, disj, evaluate, neg
from cpartnr.planning.goals import GoalError, stages_of
from cpartnr.scene.models import Scene
from cpartnr.tasks.evaluation import evaluate_states
from cpartnr.tasks.models import Episode, Evaluation
from cpartnr.tasks.propositions import holds
from cpartnr.tasks.state import WorldState

OBJECTS: list[dict[str, Any]] = [
    {
        "id": "cup_0",
        "type": "cup",
        "on": "counter_0",
        "states": {"is_clean": False, "is_filled": False},
    },
    {"id": "book_1", "type": "book", "on": "table_5", "states": {}},
    {"id": "lamp_2", "type": "lamp", "within": "cabinet_2", "states": {"is_powered_on": True}},
]
NAMES: list[str] = [str(o["id"]) for o in OBJECTS]
FURNITURE = ["counter_0", "sink_1", "cabinet_2", "shelf_4", "table_5", "floor_kitchen_1"]
ROOMS = ["kitchen_1", "hallway_1", "living_room_1"]
STATES = ["is_clean", "is_dirty", "is_filled", "is_empty", "is_powered_on", "is_powered_off"]
SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _episode(props: list[dict[str, Any]], constraints: list[dict[str, Any]] = ()) -> Episode:  # type: ignore[assignment]
    return Episode.model_validate(
        {
            "episode_id": "goal_test",
            "scene_id": "tiny_house",
            "instruction": "test",
            "objects": OBJECTS,
            "agents": {"agent_0": {"x": 2.0, "y": 2.5}, "agent_1": {"x": 12.0, "y": 3.0}},
            "evaluation": {"propositions": props, "constraints": list(constraints)},
        }
    )


def _subset(items: list[str]) -> st.SearchStrategy[list[str]]:
    return st.lists(st.sampled_from(items), min_size=1, max_size=len(items), unique=True)


@st.composite
def propositions(draw: st.DrawFn) -> dict[str, Any]:
    function = draw(
        st.sampled_from(
            ["is_on_top", "is_inside", "is_in_room", "is_on_floor", "is_next_to", *STATES]
        )
    )
    if function == "is_next_to":
        a, b = draw(_subset(NAMES)), draw(_subset(NAMES))
        args: dict[str, Any] = {
            "entity_handles_a": a,
            "entity_handles_b": b,
            "number": draw(st.integers(1, len(a))),
        }
        args["is_same_b"] = draw(st.booleans())
        return {"function": function, "args": args}
    handles = draw(_subset(NAMES))
    args = {"object_handles": handles, "number": draw(st.integers(1, len(handles)))}
    if function in ("is_on_top", "is_inside"):
        args["receptacle_handles"] = draw(_subset(FURNITURE))
        args["is_same_receptacle"] = draw(st.booleans())
    elif function == "is_in_room":
        args["room_ids"] = draw(_subset(ROOMS))
        args["is_same_room"] = draw(st.booleans())
    return {"function": function, "args": args}


@st.composite
def worlds(
    draw: st.DrawFn, scene: Scene, episode: Episode, furniture: tuple[str, ...]
) -> WorldState:
    """A world with the episode's objects anywhere on the problem's furniture, or held."""
    world = WorldState.initial(scene, episode)
    free_hands = list(AGENTS)
    for name in NAMES:
        if free_hands and draw(st.integers(0, 4)) == 0:
            world.pick(name, free_hands.pop(0))
        else:
            world.place(
                name, draw(st.sampled_from(furniture)), draw(st.sampled_from(["on", "within"]))
            )
        for key in world.states[name]:
            world.states[name][key] = draw(st.booleans())
    pairs = draw(st.lists(st.tuples(st.sampled_from(NAMES), st.sampled_from(NAMES)), max_size=3))
    world.next_to = {frozenset(p) for p in pairs if p[0] != p[1]}
    return world


def _truth(task: Any, world: WorldState) -> Any:
    facts = set(state_facts(task, world, {a: start_name(a) for a in AGENTS}))
    return lambda atom: atom in facts


@SETTINGS
@given(data=st.data())
def test_a_proposition_formula_holds_exactly_when_the_evaluator_says_so(
    tiny_scene: Scene, data: st.DataObject
) -> None:
    props = data.draw(st.lists(propositions(), min_size=1, max_size=3))
    episode = _episode(props)
    task = compile_task(tiny_scene, episode)
    world = data.draw(worlds(tiny_scene, episode, task.furniture))
    truth = _truth(task, world)
    for i, prop in enumerate(episode.evaluation.propositions):
        assert evaluate(task.spec.holds(i), truth) == holds(prop, world), prop


@st.composite
def constrained(draw: st.DrawFn) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    kind = draw(st.sampled_from(["SameArgConstraint", "DifferentArgConstraint"]))
    arg = draw(st.sampled_from(["receptacle_handles", "object_handles"]))
    props = [
        {
            "function": "is_on_top",
            "args": {
                "object_handles": draw(_subset(NAMES)),
                "receptacle_handles": draw(_subset(FURNITURE)),
            },
        }
        for _ in range(draw(st.integers(2, 3)))
    ]
    con = {
        "type": kind,
        "args": {"proposition_indices": list(range(len(props))), "arg_names": [arg]},
    }
    return props, [con]


@SETTINGS
@given(data=st.data())
def test_same_and_different_arg_goals_hold_wherever_the_evaluator_succeeds(
    tiny_scene: Scene, data: st.DataObject
) -> None:
    """The goal is necessary for success, not sufficient.

    PARTNR judges Same/DifferentArg by the value each proposition was first satisfied
    with, the (handle, target) pair where its count is reached in the listed order; the
    planner's goal asks only that some common (or distinct) value exists. A state the
    evaluator accepts therefore satisfies the goal; a plan the goal accepts is checked
    by the evaluator when it is replayed (the oracle's rows say so).
    """
    props, constraints = data.draw(constrained())
    episode = _episode(props, constraints)
    task = compile_task(tiny_scene, episode)
    world = data.draw(worlds(tiny_scene, episode, task.furniture))
    goal = conj(task.spec.stage_goal(0, {}))
    success = evaluate_states(episode, [(0, world, None)]).success
    assert evaluate(goal, _truth(task, world)) or not success


def test_formula_constructors_simplify() -> None:
    a, b = Atom("on", ("cup_0", "table_5")), Atom("clean", ("cup_0",))
    assert conj([]) == TRUE and disj([]) == FALSE
    assert conj([a, TRUE, a]) == a and disj([a, FALSE]) == a
    assert conj([a, FALSE]) == FALSE and disj([b, TRUE]) == TRUE
    assert neg(neg(a)) == a and neg(TRUE) == FALSE
    assert str(conj([a, b])) == "(and (on cup_0 table_5) (clean cup_0))"


def _evaluation(edges: list[list[int]], deps: list[dict[str, Any]] = ()) -> Evaluation:  # type: ignore[assignment]
    prop = {"function": "is_clean", "args": {"object_handles": ["cup_0"]}}
    return Evaluation.model_validate(
        {
            "propositions": [prop] * 4,
            "dependencies": list(deps),
            "constraints": [{"type": "TemporalConstraint", "args": {"dag_edges": edges}}],
        }
    )


def test_stages_follow_the_longest_path_of_the_dag() -> None:
    assert stages_of(_evaluation([[0, 1], [1, 2], [0, 3]])) == (0, 1, 2, 1)
    assert stages_of(_evaluation([])) == (0, 0, 0, 0)
    deps = [{"proposition_indices": [0], "depends_on": [3], "relation_type": "after_satisfied"}]
    assert stages_of(_evaluation([[0, 1]], deps)) == (0, 1, 0, 0)
    before = [{"proposition_indices": [2], "depends_on": [0], "relation_type": "before_satisfied"}]
    assert stages_of(_evaluation([], before)) == (1, 0, 0, 0)
    cycle = [{"proposition_indices": [0], "depends_on": [1], "relation_type": "after_unsatisfied"}]
    with pytest.raises(GoalError):
        stages_of(_evaluation([[0, 1]], cycle))


def test_a_same_arg_constraint_across_stages_uses_the_recorded_value(tiny_scene: Scene) -> None:
    import asyncio

    from cpartnr.planning import PlanStatus, build_schedule, solve_episode
    from cpartnr.runner.oracle import replay_schedule

    places = ["shelf_4", "sofa_6"]
    props = [
        {"function": "is_on_top", "args": {"object_handles": [o], "receptacle_handles": places}}
        for o in ("cup_0", "book_1")
    ]
    constraints = [
        {"type": "TemporalConstraint", "args": {"dag_edges": [[0, 1]]}},
        {
            "type": "SameArgConstraint",
            "args": {"proposition_indices": [0, 1], "arg_names": ["receptacle_handles"]},
        },
        {"type": "TerminalSatisfactionConstraint", "args": {"proposition_indices": [0, 1]}},
    ]
    episode = _episode(props, constraints)
    task = compile_task(tiny_scene, episode)
    assert task.spec.stage_goal(0, {}) == [task.spec.holds(0)]
    (goal, *_) = task.spec.stage_goal(1, {0: {"receptacle_handles": frozenset({"sofa_6"})}})
    assert goal == Atom("on", ("book_1", "sofa_6"))
    result = solve_episode(tiny_scene, episode)
    assert result.status == PlanStatus.SOLVED and result.stages == 2, result.reason
    outcome, failures = asyncio.run(
        replay_schedule(tiny_scene, episode, build_schedule(task, result.plan))
    )
    assert failures == [] and outcome.metrics.success
    final = outcome.final_state
    assert final.furniture["cup_0"] == final.furniture["book_1"] in places
