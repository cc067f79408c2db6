"""PARTNR evaluation with known answers on the tiny house, and incremental == from scratch."""

from __future__ import annotations

from typing import Any

import pytest

from cpartnr.tasks.evaluation import (
    EvalResult,
    Evaluator,
    evaluate_states,
    holds,
    holds_initially,
)
from cpartnr.tasks.models import Episode
from cpartnr.tasks.propositions import (
    compile_proposition,
    satisfying_values,
)
from cpartnr.tasks.state import WorldState
from tests.tasks.tiny import EPISODES, SCENE, H, R, make_episode


def on(objs: list[str], recs: list[str], **kw: Any) -> dict[str, Any]:
    args = {"object_handles": objs, "receptacle_handles": recs, **kw}
    return {"function": "is_on_top", "args": args}


def lamp_on() -> dict[str, Any]:
    return {"function": "is_powered_on", "args": {"object_handles": ["lamp_3"]}}


class Run:
    """Drives a WorldState by hand, feeding the Evaluator and keeping snapshots."""

    def __init__(self, episode: Episode) -> None:
        self.episode = episode
        self.state = WorldState.initial(SCENE, episode)
        self.ev = Evaluator(episode, self.state)
        self.snapshots: list[tuple[int, WorldState, str | None]] = [(0, self.state.copy(), None)]
        self.newly: list[list[int]] = []

    def _update(self, step: int, actor: str | None, changed: list[str]) -> Run:
        self.newly.append(self.ev.update(self.state, step, actor, changed))
        self.snapshots.append((step, self.state.copy(), actor))
        return self

    def move(self, obj: str, furniture: str, step: int, actor: str = R, rel: str = "on") -> Run:
        self.state.pick(obj, actor)
        self._update(step, actor, [obj])
        self.state.place(obj, furniture, rel)  # type: ignore[arg-type]
        return self._update(step, actor, [obj])

    def pick(self, obj: str, step: int, actor: str = R) -> Run:
        self.state.pick(obj, actor)
        return self._update(step, actor, [obj])

    def next_to(self, a: str, b: str, step: int, actor: str = R) -> Run:
        self.state.next_to.add(frozenset((a, b)))
        return self._update(step, actor, [a, b])

    def set(self, obj: str, key: str, value: bool, step: int, actor: str = H) -> Run:
        self.state.states[obj][key] = value
        return self._update(step, actor, [obj])

    def result(self) -> EvalResult:
        incremental = self.ev.result()
        assert incremental == evaluate_states(self.episode, self.snapshots)
        return incremental


def initial() -> WorldState:
    return WorldState.initial(SCENE, EPISODES["tiny_move"])


# --- propositions, true and false ----------------------------------------------------


def check(prop: dict[str, Any], state: WorldState) -> bool:
    model = make_episode([prop]).evaluation.propositions[0]
    fast = compile_proposition(model).count(state) >= model.args.number
    assert fast == holds(model, state)
    return holds(model, state)


def test_is_on_top_and_is_inside_read_the_relation() -> None:
    s = initial()
    assert not check(on(["cup_0"], ["table_5"]), s)
    s.place("cup_0", "table_5", "on")
    assert check(on(["cup_0"], ["table_5"]), s)
    assert check(on(["cup_0", "plate_1"], ["shelf_4", "table_5"]), s)  # lists mean "any of"
    args = {"object_handles": ["plate_1"], "receptacle_handles": ["cabinet_2"]}
    inside = {"function": "is_inside", "args": args}
    assert check(inside, s)
    s.place("plate_1", "cabinet_2", "on")  # on the cabinet is not inside it
    assert not check(inside, s)
    assert check(on(["plate_1"], ["cabinet_2"]), s)


def test_is_in_room_and_a_held_object_is_in_its_holders_room() -> None:
    s = initial()
    args: dict[str, Any] = {"object_handles": ["cup_0"], "room_ids": ["kitchen_1"]}
    prop = {"function": "is_in_room", "args": args}
    assert check(prop, s)
    s.pick("cup_0", R)
    assert not check(prop, s)  # the holder's room is not known yet
    s.agent_room[R] = "kitchen_1"
    assert check(prop, s)
    s.agent_room[R] = "hallway_1"
    assert not check(prop, s)
    s.place("cup_0", "floor_living_room_1", "on")
    assert not check(prop, s)
    args["room_ids"] = ["bedroom_1", "living_room_1"]
    assert check(prop, s)


def test_is_on_floor() -> None:
    s = initial()
    prop = {"function": "is_on_floor", "args": {"object_handles": ["cup_0"]}}
    assert not check(prop, s)
    s.place("cup_0", "floor_hallway_1", "on")
    assert check(prop, s)


def test_is_next_to_needs_the_pair_and_the_same_furniture() -> None:
    s = initial()
    prop = {
        "function": "is_next_to",
        "args": {"entity_handles_a": ["vase_5"], "entity_handles_b": ["book_2"]},
    }
    assert not check(prop, s)
    s.next_to.add(frozenset(("vase_5", "book_2")))
    assert not check(prop, s)  # vase on the sofa, book on the table
    s.place("vase_5", "table_5", "on")
    assert check(prop, s)
    s.pick("book_2", R)
    assert not check(prop, s)


@pytest.mark.parametrize(
    ("function", "key", "wanted"),
    [
        ("is_clean", "is_clean", True),
        ("is_dirty", "is_clean", False),
        ("is_filled", "is_filled", True),
        ("is_empty", "is_filled", False),
        ("is_powered_on", "is_powered_on", True),
        ("is_powered_off", "is_powered_on", False),
    ],
)
def test_state_propositions(function: str, key: str, wanted: bool) -> None:
    s = initial()
    obj = "lamp_3" if key == "is_powered_on" else "cup_0"
    prop = {"function": function, "args": {"object_handles": [obj]}}
    for value in (True, False):
        s.states[obj][key] = value
        assert check(prop, s) == (value == wanted)
    # An object that does not afford the state never satisfies it, either way round.
    assert not check({"function": function, "args": {"object_handles": ["book_2"]}}, s)


def test_holds_initially() -> None:
    for episode in EPISODES.values():
        assert holds_initially(episode, SCENE) == []
    episode = make_episode([on(["cup_0"], ["table_5"]), on(["book_2"], ["table_5"])])
    assert holds_initially(episode, SCENE) == [1]


# --- units and number ----------------------------------------------------------------


def test_number_two_gives_partial_credit() -> None:
    run = Run(make_episode([on(["cup_0", "plate_1", "apple_4"], ["shelf_4"], number=2)]))
    run.move("cup_0", "shelf_4", 5)
    res = run.result()
    assert (res.units_total, res.units_counted, res.percent_complete) == (2, 1, 0.5)
    assert res.counted == [False] and res.first_satisfied == [None] and not res.success
    run.move("plate_1", "shelf_4", 9, actor=H)
    res = run.result()
    assert res.success and res.first_satisfied == [9] and res.satisfied_by == [H]
    assert res.robot_share == 0.5


def test_units_are_recorded_once_and_need_n_at_once() -> None:
    run = Run(make_episode([on(["cup_0", "plate_1"], ["shelf_4"], number=2)]))
    run.move("cup_0", "shelf_4", 5).pick("cup_0", 6).move("plate_1", "shelf_4", 7)
    res = run.result()
    assert res.units_counted == 1  # never two on the shelf at once
    run.move("cup_0", "shelf_4", 8)
    assert run.newly[-1] == [0]
    assert run.result().success


def test_is_same_receptacle() -> None:
    for same, expected in ((False, 1.0), (True, 0.5)):
        prop = on(["cup_0", "plate_1"], ["shelf_4", "table_5"], number=2, is_same_receptacle=same)
        run = Run(make_episode([prop]))
        run.move("cup_0", "shelf_4", 3).move("plate_1", "table_5", 4)
        assert run.result().percent_complete == expected
    run.move("plate_1", "shelf_4", 6)
    assert run.result().first_satisfied == [6]


def test_is_same_room() -> None:
    args = {"object_handles": ["cup_0", "vase_5"], "room_ids": ["kitchen_1", "living_room_1"]}
    for same, expected in ((False, 1.0), (True, 0.5)):
        prop = {"function": "is_in_room", "args": {**args, "number": 2, "is_same_room": same}}
        run = Run(make_episode([prop]))
        assert (
            run.result().percent_complete == expected
        )  # cup in the kitchen, vase in the living room
    run.move("vase_5", "counter_0", 2)
    assert run.result().success


def test_is_same_b() -> None:
    args = {"entity_handles_a": ["cup_0", "plate_1"], "entity_handles_b": ["book_2", "vase_5"]}
    for same, expected in ((False, 1.0), (True, 0.5)):
        prop = {"function": "is_next_to", "args": {**args, "number": 2, "is_same_b": same}}
        run = Run(make_episode([prop]))
        run.move("vase_5", "table_5", 1).move("cup_0", "table_5", 2).move("plate_1", "table_5", 3)
        run.next_to("cup_0", "book_2", 4).next_to("plate_1", "vase_5", 5)
        assert run.result().percent_complete == expected
    run.next_to("plate_1", "book_2", 6)
    assert run.result().success


# --- dependencies --------------------------------------------------------------------

# A gate reads the evaluated states before the update (a one-step lag), and
# before_satisfied joins the negations by the mode: PARTNR's answers (run on its own code,
# see test_tasks_partnr.py).
DEPENDENCY_CASES = {
    ("while_satisfied", "all"): 4,
    ("while_satisfied", "any"): 2,
    ("after_satisfied", "all"): 4,
    ("after_satisfied", "any"): 2,
    ("after_unsatisfied", "all"): None,
    ("after_unsatisfied", "any"): 5,
    ("before_satisfied", "all"): None,
    ("before_satisfied", "any"): 2,
}


@pytest.mark.parametrize(("relation", "mode"), sorted(DEPENDENCY_CASES))
def test_dependencies(relation: str, mode: str) -> None:
    dep = {"proposition_indices": [2], "depends_on": [0, 1], "relation_type": relation}
    dep["dependency_mode"] = mode
    props = [on(["cup_0"], ["table_5"]), on(["plate_1"], ["table_5"]), lamp_on()]
    run = Run(make_episode(props, deps=[dep]))
    run.move("cup_0", "table_5", 1)  # proposition 0 holds from step 1
    run.set("lamp_3", "is_powered_on", True, 2)  # the gated proposition holds from step 2
    run.move("plate_1", "table_5", 3)  # proposition 1 holds from step 3
    run.pick("cup_0", 4)  # proposition 0 stops holding at step 4
    assert run.result().first_satisfied[2] == DEPENDENCY_CASES[(relation, mode)]


def test_while_satisfied_closes_again() -> None:
    dep = {"proposition_indices": [1], "depends_on": [0], "relation_type": "while_satisfied"}
    run = Run(make_episode([on(["cup_0"], ["table_5"]), lamp_on()], deps=[dep]))
    run.move("cup_0", "table_5", 1).pick("cup_0", 2).set("lamp_3", "is_powered_on", True, 3)
    assert run.result().first_satisfied == [1, None]
    run.move("cup_0", "table_5", 4)
    # The gate reads step 4's pick (the cup held): closed; it opens one step later.
    assert run.newly[-2:] == [[], []]
    res = run.result()
    assert res.success and res.first_satisfied == [1, 5]


# --- constraints ---------------------------------------------------------------------


def temporal_run(book_step: int, lamp_step: int) -> Run:
    run = Run(EPISODES["tiny_temporal"])
    for step in sorted({book_step, lamp_step}):
        if step == book_step:
            run.move("book_2", "shelf_4", step, actor=R)
        if step == lamp_step:
            run.set("lamp_3", "is_powered_on", True, step, actor=H)
    return run


def test_temporal_order_kept_and_violated() -> None:
    kept = temporal_run(10, 20).result()
    assert kept.success and kept.robot_share == 0.5 and kept.satisfied_by == [R, H]
    violated = temporal_run(20, 10).result()
    assert violated.counted == [True, False] and violated.percent_complete == 0.5
    assert violated.first_satisfied == [20, 10]
    same_step = temporal_run(10, 10).result()  # strictly after
    assert same_step.counted == [True, False]


def test_temporal_ancestor_never_satisfied_and_transitive() -> None:
    run = Run(EPISODES["tiny_temporal"]).set("lamp_3", "is_powered_on", True, 5)
    assert run.result().percent_complete == 0.0
    props = [on(["cup_0"], ["table_5"]), on(["plate_1"], ["table_5"]), lamp_on()]
    con = {"type": "TemporalConstraint", "args": {"dag_edges": [[0, 1], [1, 2]]}}
    run = Run(make_episode(props, cons=[con]))
    run.move("plate_1", "table_5", 1).set("lamp_3", "is_powered_on", True, 3)
    run.move("cup_0", "table_5", 5)
    assert run.result().counted == [True, False, False]  # 2 is before its ancestor 0


def test_terminal_constraint_undoes_an_earlier_success() -> None:
    con = {"type": "TerminalSatisfactionConstraint", "args": {"proposition_indices": [0]}}
    run = Run(make_episode([on(["cup_0"], ["table_5"])], cons=[con]))
    run.move("cup_0", "table_5", 4)
    assert run.result().success
    run.pick("cup_0", 8)
    res = run.result()
    assert not res.success and res.first_satisfied == [4] and res.robot_share is None
    run = temporal_run(10, 20).pick("book_2", 30)
    assert run.result().counted == [False, True]


def arg_episode(kind: str, arg: str = "receptacle_handles") -> Episode:
    recs = ["shelf_4", "table_5"]
    con = {"type": kind, "args": {"proposition_indices": [0, 1], "arg_names": [arg]}}
    return make_episode([on(["cup_0"], recs), on(["plate_1"], recs)], cons=[con])


def test_same_arg_constraint() -> None:
    run = Run(arg_episode("SameArgConstraint"))
    run.move("cup_0", "table_5", 1).move("plate_1", "shelf_4", 2)
    # The first satisfied (the cup, on table_5) gives the pivot; the plate differs.
    assert run.result().counted == [True, False]
    run.move("plate_1", "table_5", 3)  # the plate's first satisfaction was on shelf_4
    assert run.result().counted == [True, False]
    run = Run(arg_episode("SameArgConstraint"))
    run.move("cup_0", "table_5", 1).move("plate_1", "table_5", 2)
    assert run.result().success


def test_different_arg_constraint() -> None:
    run = Run(arg_episode("DifferentArgConstraint"))
    run.move("cup_0", "table_5", 1).move("plate_1", "table_5", 2)
    assert run.result().counted == [True, False]  # the later one loses
    run.move("plate_1", "shelf_4", 3)
    assert run.result().counted == [True, False]  # its first satisfaction is what counts
    run = Run(arg_episode("DifferentArgConstraint"))
    run.move("plate_1", "shelf_4", 1).move("cup_0", "table_5", 2)
    assert run.result().success
    # The order is the order of first satisfaction, not of the indices.
    run = Run(arg_episode("DifferentArgConstraint"))
    run.move("plate_1", "table_5", 1).move("cup_0", "table_5", 2)
    assert run.result().counted == [False, True]


def test_arg_values_by_role() -> None:
    s = initial()
    s.place("plate_1", "table_5", "on")
    model = make_episode([on(["cup_0", "plate_1"], ["table_5", "shelf_4"])])
    prop = model.evaluation.propositions[0]
    compiled = compile_proposition(prop)
    expected = {"object_handles": {"plate_1"}, "receptacle_handles": {"table_5"}, "number": {"1"}}
    for arg, values in expected.items():
        assert satisfying_values(prop, s, arg) == values == set(compiled.values(s, arg))
    assert satisfying_values(prop, s, "room_ids") == set()
