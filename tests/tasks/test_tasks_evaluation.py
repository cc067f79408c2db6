"""PARTNR evaluation with known answers on the tiny house, and incremental == from scratch."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cpartnr.scene.models import Scene, load_scene
from cpartnr.tasks.evaluation import (
    EvalResult,
    Evaluator,
    evaluate_states,
    holds,
    holds_initially,
)
from cpartnr.tasks.models import Episode, load_episodes
from cpartnr.tasks.propositions import compile_proposition, satisfying_values
from cpartnr.tasks.state import WorldState

DATA = Path(__file__).resolve().parents[1] / "data"
SCENE: Scene = load_scene(DATA / "tiny_scene.json")
EPISODES = {e.episode_id: e for e in load_episodes(DATA / "tiny_episodes.jsonl")}
BASE: dict[str, Any] = json.loads(EPISODES["tiny_move"].dump_line())
R, H = "agent_0", "agent_1"


def make_episode(props: list[dict[str, Any]], deps: Any = (), cons: Any = ()) -> Episode:
    data = dict(BASE)
    data["evaluation"] = {
        "propositions": props,
        "dependencies": list(deps),
        "constraints": list(cons),
    }
    return Episode.model_validate(data)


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


def test_is_in_room_and_a_held_object_is_in_no_room() -> None:
    s = initial()
    args: dict[str, Any] = {"object_handles": ["cup_0"], "room_ids": ["kitchen_1"]}
    prop = {"function": "is_in_room", "args": args}
    assert check(prop, s)
    s.pick("cup_0", R)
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

DEPENDENCY_CASES = {
    ("while_satisfied", "all"): 3,
    ("while_satisfied", "any"): 2,
    ("after_satisfied", "all"): 3,
    ("after_satisfied", "any"): 2,
    ("after_unsatisfied", "all"): None,
    ("after_unsatisfied", "any"): 4,
    ("before_satisfied", "all"): 2,
    ("before_satisfied", "any"): None,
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
    assert run.newly[-2:] == [[], [1]] and run.result().success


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
    # One value each: a tie, broken by the smallest value, shelf_4; the cup loses.
    assert run.result().counted == [False, True]
    run.move("cup_0", "shelf_4", 3)
    assert run.result().success
    run = Run(arg_episode("SameArgConstraint"))
    run.move("cup_0", "table_5", 1).move("plate_1", "table_5", 2)
    assert run.result().success


def test_different_arg_constraint() -> None:
    run = Run(arg_episode("DifferentArgConstraint"))
    run.move("cup_0", "table_5", 1).move("plate_1", "table_5", 2)
    assert run.result().counted == [True, False]  # the higher index loses
    run.move("plate_1", "shelf_4", 3)
    assert run.result().success  # the plate was on the shelf at some time
    # The cup took shelf_4 and table_5, the plate only shelf_4: a matching needs augmenting.
    run = Run(arg_episode("DifferentArgConstraint"))
    run.move("cup_0", "shelf_4", 1).move("cup_0", "table_5", 2).move("plate_1", "shelf_4", 3)
    assert run.result().success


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


# --- incremental == from scratch, over random episodes ---------------------------------

# Few objects and places, so that random changes often satisfy (and break) random propositions.
OBJECTS = ["cup_0", "plate_1", "book_2", "lamp_3"]
FURNITURE = ["cabinet_2", "shelf_4", "table_5", "floor_hallway_1"]
PLACES = [(f, rel) for f in FURNITURE for rel in SCENE.furniture_by_id[f].supports]
ROOMS = [r.id for r in SCENE.rooms]
STATE_FUNCS = ["is_clean", "is_dirty", "is_filled", "is_empty", "is_powered_on", "is_powered_off"]
handles = st.lists(st.sampled_from(OBJECTS), min_size=1, max_size=3)


@st.composite
def propositions(draw: st.DrawFn) -> dict[str, Any]:
    number = draw(st.sampled_from([1, 1, 2]))
    same = draw(st.booleans())
    kind = draw(st.sampled_from(["on", "in", "room", "floor", "next", "state"]))
    objs = draw(handles)
    if kind in ("on", "in"):
        recs = draw(st.lists(st.sampled_from(FURNITURE), min_size=1, max_size=3))
        args = {"object_handles": objs, "receptacle_handles": recs, "is_same_receptacle": same}
        function = "is_on_top" if kind == "on" else "is_inside"
    elif kind == "room":
        rooms = draw(st.lists(st.sampled_from(ROOMS), min_size=1, max_size=2))
        args = {"object_handles": objs, "room_ids": rooms, "is_same_room": same}
        function = "is_in_room"
    elif kind == "next":
        b = draw(handles)
        args = {"entity_handles_a": objs, "entity_handles_b": b, "is_same_b": same}
        function = "is_next_to"
    else:
        function = "is_on_floor" if kind == "floor" else draw(st.sampled_from(STATE_FUNCS))
        args = {"object_handles": objs}
    return {"function": function, "args": {**args, "number": number}}


@st.composite
def episodes(draw: st.DrawFn) -> Episode:
    props = draw(st.lists(propositions(), min_size=1, max_size=4))
    n = len(props)
    index = st.integers(0, n - 1)
    relation = st.sampled_from(
        ["while_satisfied", "after_satisfied", "after_unsatisfied", "before_satisfied"]
    )
    deps = draw(
        st.lists(
            st.fixed_dictionaries(
                {
                    "proposition_indices": st.lists(index, min_size=1, max_size=2),
                    "depends_on": st.lists(index, min_size=1, max_size=2),
                    "relation_type": relation,
                    "dependency_mode": st.sampled_from(["all", "any"]),
                }
            ),
            max_size=2,
        )
    )
    edges = draw(st.lists(st.tuples(index, index).filter(lambda e: e[0] < e[1]), max_size=3))
    cons: list[dict[str, Any]] = [{"type": "TemporalConstraint", "args": {"dag_edges": edges}}]
    terminal = draw(st.lists(index, min_size=1, max_size=2))
    cons.append(
        {"type": "TerminalSatisfactionConstraint", "args": {"proposition_indices": terminal}}
    )
    arg_names = st.sampled_from(["object_handles", "receptacle_handles", "entity_handles_b"])
    for kind in ("SameArgConstraint", "DifferentArgConstraint"):
        if n < 2 or not draw(st.booleans()):
            continue
        listed = draw(st.lists(index, min_size=2, max_size=3, unique=True))
        args = {"proposition_indices": listed, "arg_names": [draw(arg_names)]}
        cons.append({"type": kind, "args": args})
    return make_episode(props, deps, cons)


# One change: (kind, object, other object, place index, state index, actor, steps elapsed).
change = st.tuples(
    st.sampled_from(["move", "move", "pick", "state", "next"]),
    st.sampled_from(OBJECTS),
    st.sampled_from(OBJECTS),
    st.integers(0, len(PLACES) - 1),
    st.integers(0, 1),
    st.sampled_from([R, H]),
    st.integers(0, 2),
)
Change = tuple[str, str, str, int, int, str, int]


@settings(max_examples=200, deadline=None)
@given(episode=episodes(), changes=st.lists(change, min_size=5, max_size=30))
def test_incremental_equals_from_scratch(episode: Episode, changes: list[Change]) -> None:
    state = WorldState.initial(SCENE, episode)
    fast, full = Evaluator(episode, state), Evaluator(episode, state.copy())
    snapshots: list[tuple[int, WorldState, str | None]] = [(0, state.copy(), None)]
    step = 0
    for one in changes:
        step += one[-1]
        actor = one[5]
        for touched in apply_change(state, one):
            newly = fast.update(state, step, actor, touched)
            assert newly == full.update(state.copy(), step, actor)
            snapshots.append((step, state.copy(), actor))
    assert fast.result() == full.result() == evaluate_states(episode, snapshots)


def apply_change(state: WorldState, change: Change) -> Iterator[list[str]]:
    """Make a change as the simulator does, yielding the objects touched after each update."""
    kind, obj, other, place, key, actor, _ = change
    if kind == "state":
        afforded = sorted(state.states[obj])
        if afforded:
            name = afforded[key % len(afforded)]
            state.states[obj][name] = not state.states[obj][name]
        yield [obj]
        return
    if state.holder[obj] is None:
        state.pick(obj, actor)
        yield [obj]
    if kind == "pick":
        return
    target = state.furniture[other] if kind == "next" else None
    if target is not None and other != obj:
        # Place[obj, on, <other's furniture>, next_to, other]
        state.place(obj, target, state.relation[other] or "on")
        state.next_to.add(frozenset((obj, other)))
        yield [obj, other]
    else:
        state.place(obj, *PLACES[place])
        yield [obj]
