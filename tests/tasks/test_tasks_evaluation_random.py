"""Incremental evaluation == from scratch, over random episodes, changes and rules."""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from typing import Any

from hypothesis import given, settings
from hypothesis import strategies as st

from cpartnr.tasks.evaluation import EvaluationRules, Evaluator, evaluate_states
from cpartnr.tasks.models import Episode
from cpartnr.tasks.propositions import compile_proposition, last_pair_holds, satisfying_value
from cpartnr.tasks.state import WorldState
from tests.tasks.tiny import SCENE, H, R, make_episode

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
    # Dependencies must be acyclic: each one's depends_on lie before its propositions.
    split = st.integers(1, n - 1) if n > 1 else st.nothing()
    dependency = split.flatmap(
        lambda k: st.fixed_dictionaries(
            {
                "proposition_indices": st.lists(st.integers(k, n - 1), min_size=1, max_size=2),
                "depends_on": st.lists(st.integers(0, k - 1), min_size=1, max_size=2),
                "relation_type": relation,
                "dependency_mode": st.sampled_from(["all", "any"]),
            }
        )
    )
    deps = draw(st.lists(dependency, max_size=3 if n > 1 else 0))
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
        names = [draw(arg_names) for _ in listed]
        args = {"proposition_indices": listed, "arg_names": names}
        cons.append({"type": kind, "args": args})
    return make_episode(props, deps, cons)


# One change: (kind, object, other object, place index, state index, actor, steps elapsed).
# "room": the actor enters room ``ROOMS[place]`` (with what it holds).
change = st.tuples(
    st.sampled_from(["move", "move", "pick", "state", "next", "room"]),
    st.sampled_from(OBJECTS),
    st.sampled_from(OBJECTS),
    st.integers(0, len(PLACES) - 1),
    st.integers(0, 1),
    st.sampled_from([R, H]),
    st.integers(0, 4),
)
Change = tuple[str, str, str, int, int, str, int]


rules = st.builds(
    EvaluationRules,
    samearg_char_sets=st.booleans(),
    unroll_index=st.booleans(),
    last_pair_result=st.booleans(),
    count_pairs=st.booleans(),
)


@settings(max_examples=200, deadline=None)
@given(episode=episodes(), changes=st.lists(change, min_size=5, max_size=30), rules=rules)
def test_incremental_equals_from_scratch(
    episode: Episode, changes: list[Change], rules: EvaluationRules
) -> None:
    state = WorldState.initial(SCENE, episode, {R: "kitchen_1", H: "living_room_1"})
    fast = Evaluator(episode, state, rules=rules)
    full = Evaluator(episode, state.copy(), rules=rules)
    snapshots: list[tuple[int, WorldState, str | None]] = [(0, state.copy(), None)]
    step = 0
    for one in changes:
        step += one[-1]
        actor = one[5]
        for touched in apply_change(state, one):
            newly = fast.update(state, step, actor, touched)
            assert newly == full.update(state.copy(), step, actor)
            snapshots.append((step, state.copy(), actor))
            check_values(episode, state)
    assert fast.result() == full.result() == evaluate_states(episode, snapshots, rules)


def check_values(episode: Episode, state: WorldState) -> None:
    """The compiled first-satisfaction values agree with the reference ones."""
    args = ("object_handles", "receptacle_handles", "room_ids", "entity_handles_b", "number")
    for prop in episode.evaluation.propositions:
        compiled = compile_proposition(prop)
        assert last_pair_holds(prop, state) == compiled.last_holds(state)
        for need, arg, last in itertools.product(range(1, prop.args.number + 1), args, (0, 1)):
            expected = satisfying_value(prop, state, need, arg, bool(last))
            assert expected == compiled.value(state, need, arg, bool(last))


def apply_change(state: WorldState, change: Change) -> Iterator[list[str]]:
    """Make a change as the simulator does, yielding the objects touched after each update."""
    kind, obj, other, place, key, actor, _ = change
    if kind == "room":
        state.agent_room[actor] = ROOMS[place % len(ROOMS)]
        yield [o for o, holder in state.holder.items() if holder == actor]
        return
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
