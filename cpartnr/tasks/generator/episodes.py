"""One generated episode: a task family drawn for its categories, objects, words, JSON.

A *combo* is the set of PARTNR categories an episode must have (``()`` for
constraint-free). Each family below builds the goal steps of one kind of task in a
:class:`Draft`; :func:`draw_episode` then adds distractors, names every object, puts
the agents in two different rooms and compiles the evaluation from the same goals the
instruction was rendered from.
"""

from __future__ import annotations

import random
from collections.abc import Callable
from typing import TYPE_CHECKING, Literal

from cpartnr.scene.models import Furniture, Relation, Scene
from cpartnr.tasks.generator.catalogue import OBJECTS
from cpartnr.tasks.generator.draft import GOAL_START, Draft, Retry
from cpartnr.tasks.generator.goals import (
    Goal,
    Move,
    MoveSome,
    MoveTogether,
    NextTo,
    NextToSome,
    Obj,
    Pour,
    SceneIndex,
    State,
    StateFunction,
    Target,
    compile_steps,
    goal_objects,
)
from cpartnr.tasks.generator.language import Renderer, reference_options
from cpartnr.tasks.models import Episode

if TYPE_CHECKING:
    from cpartnr.jsontypes import JSONObject

Steps = list[list[Goal]]
Family = Callable[[Draft], Steps]
MAX_OBJECTS = 15
MIN_OBJECTS = 3
MAX_SAME_TYPE = 3  # distractors stop adding a type that has this many objects
ATTEMPTS = 200
STATE_GOALS: tuple[StateFunction, ...] = (
    "is_clean",
    "is_clean",
    "is_filled",
    "is_powered_on",
    "is_powered_off",
)
"""State goals, cleaning twice as often as the others."""
POWER: tuple[StateFunction, ...] = ("is_powered_on", "is_powered_off")
TOGETHER: tuple[Literal["same_arg", "same_receptacle"], ...] = ("same_arg", "same_receptacle")
"""How "on the same table" is evaluated: a SameArgConstraint, or is_same_receptacle."""

# --- building blocks ------------------------------------------------------------------


def _move(d: Draft, otype: str | None = None) -> Move:
    otype = otype or d.pick_type()
    target = d.target(otype)
    return Move((d.place(otype, target),), target)


def _state_goal(
    d: Draft, obj: Obj | None = None, only: tuple[StateFunction, ...] = STATE_GOALS
) -> State:
    """A state goal on ``obj`` (or on a new object that affords one); sets its start state."""
    if obj is None:
        function = d.choose(only)
        return State(d.place(d.pick_type(state=function), goal_state=function), function)
    options = [f for f in only if GOAL_START[f][0] in obj.states]
    function = d.choose(sorted(set(options)))
    key, start = GOAL_START[function]
    obj.states[key] = start
    return State(obj, function)


def _on_homes(d: Draft, otype: str, other: str) -> list[tuple[Furniture, Relation]]:
    """Homes of ``otype`` with ``on`` where an ``other`` object plausibly stands too."""
    kind = OBJECTS[other]
    ftypes = {ft for ft, rel in kind.homes if rel == "on" and ft != "floor"}
    return [
        (f, r)
        for f, r in d.homes(otype)
        if r == "on" and f.type in ftypes and d.index.room_type_of(f) in kind.rooms
    ]


def _next_to(d: Draft) -> NextTo:
    a_type = d.pick_type()
    b_type = d.pick_type(exclude=[a_type])
    shape = d.rng.random()
    if 0.4 <= shape < 0.75:  # both move to one furniture
        target = d.furniture_target([a_type, b_type], relation="on")
        return NextTo(d.place(a_type, target), d.place(b_type, target), target, both=True)
    b = d.place(b_type, at=d.choose(_on_homes(d, b_type, a_type)))
    if shape >= 0.4:  # a joins b wherever b is
        a = d.place(a_type, allowed=lambda f: f.id != b.furniture.id)
        return NextTo(a, b)
    # "put a on <b's furniture> next to b": b stays, a joins it there
    rt = None if d.rng.random() < 0.25 else d.index.room_type_of(b.furniture)
    members = d.index.furniture_set(b.furniture.type, rt)
    target = Target("furniture", "on", b.furniture.type, rt, tuple(f.id for f in members))
    return NextTo(d.place(a_type, target), b, target)


def _next_to_some(d: Draft) -> NextToSome:
    """Two or three of a group next to ``b``, which stays where it is."""
    a_type = d.pick_type()
    b_type = d.pick_type(exclude=[a_type])
    b = d.place(b_type, at=d.choose(_on_homes(d, b_type, a_type)))
    size = d.rng.choice([2, 3])
    objs = d.group(a_type, size, None, allowed=lambda f: f.id != b.furniture.id)
    return NextToSome(objs, d.rng.randint(2, size), b)


def _pour(d: Draft) -> Pour:
    """Pour from a filled container into an empty one."""
    source = d.place(d.pick_type(state="is_filled"))
    source.states["is_filled"] = True
    return Pour(source, d.place(d.pick_type(state="is_filled"), goal_state="is_filled"))


def _move_twice(d: Draft) -> Steps:
    """One object to a first target, then on to a second (a dependency in PARTNR's data)."""
    otype = d.pick_type()
    first = d.furniture_target([otype])
    obj = d.place(otype, first)
    second = d.furniture_target([otype])
    if set(second.handles) & set(first.handles) or not d.outside(second)(obj.furniture):
        raise Retry
    return [[Move((obj,), first)], [Move((obj,), second)]]


def _some(d: Draft) -> MoveSome:
    otype = d.pick_type()
    target = d.furniture_target([otype]) if d.rng.random() < 0.8 else d.room_target(otype)
    size = d.rng.choice([2, 2, 3])
    objs = d.group(otype, size, target)
    return MoveSome(objs, d.rng.randint(2, size), target)


def _together(d: Draft, apart: bool = False) -> MoveTogether:
    a_type = d.pick_type()
    b_type = d.pick_type(exclude=[a_type])
    target = d.furniture_target([a_type, b_type], min_members=2)
    if apart and target.ftype == "floor":
        raise Retry
    style = "different_arg" if apart else d.rng.choice(TOGETHER)
    pair = (d.place(a_type, target), d.place(b_type, target))
    return MoveTogether(pair, target, style)


def _many(d: Draft, k: int) -> Move:
    types = [d.pick_type()]
    while len(types) < k:
        types.append(d.pick_type(exclude=types))
    target = d.furniture_target(types)
    return Move(tuple(d.place(t, target) for t in types), target)


def _placement(d: Draft) -> Goal:
    r = d.rng.random()
    if r < 0.55:
        return _move(d)
    if r < 0.75:
        return _many(d, d.rng.choice([2, 3]))
    if r < 0.88:
        return _some(d)
    return _together(d, apart=r >= 0.96)


# --- families per category combo ---------------------------------------------------------


def constraint_free(d: Draft) -> Steps:
    """One to three placement goals, no order, no next-to, no state."""
    goals = [_placement(d) for _ in range(d.rng.choice([1, 1, 2, 2, 3]))]
    return [goals]


def spatial(d: Draft) -> Steps:
    """A next-to goal (sometimes ``number`` of a group next to one object), maybe a placement."""
    goals: list[Goal] = [_next_to_some(d) if d.rng.random() < 0.12 else _next_to(d)]
    if d.rng.random() < 0.35:
        goals.append(_placement(d))
    return [goals]


def temporal(d: Draft) -> Steps:
    """Two or three steps of placements, in order; sometimes one object moved twice."""
    if d.rng.random() < 0.12:
        return _move_twice(d)
    return [[_placement(d)] for _ in range(d.rng.choice([2, 2, 2, 3]))]


def heterogeneous(d: Draft) -> Steps:
    """State goals (sometimes pouring into an empty container), alone or with a placement."""
    r = d.rng.random()
    if r < 0.08:
        return [[_pour(d)]]
    if r < 0.35:
        return [[_state_goal(d)]]
    if r < 0.55:
        return [[_state_goal(d), _state_goal(d)]]
    if r < 0.8:
        move = _move(d, d.pick_type(state="is_clean") if d.rng.random() < 0.5 else None)
        obj = move.objects[0]
        if not obj.states:
            return [[move, _state_goal(d)]]
        return (
            [[move, _state_goal(d, obj)]] if d.rng.random() < 0.5 else [[_state_goal(d, obj), move]]
        )
    return [[_placement(d), _state_goal(d)]]


def spatial_temporal(d: Draft) -> Steps:
    """A next-to goal and a placement, in either order."""
    steps: Steps = [[_next_to(d)], [_placement(d)]]
    return steps if d.rng.random() < 0.5 else steps[::-1]


def temporal_heterogeneous(d: Draft) -> Steps:
    """A state change before or after a placement: "wash the plate, then put it away"."""
    r = d.rng.random()
    if r < 0.4:
        state = _state_goal(d)
        target = d.target(state.obj.type)
        if not d.outside(target)(state.obj.furniture):
            raise Retry
        return [[state], [Move((state.obj,), target)]]
    if r < 0.7:
        move = _move(d, d.pick_type(state="is_powered_on"))
        return [[move], [_state_goal(d, move.objects[0], only=POWER)]]
    steps: Steps = [[_placement(d)], [_state_goal(d)]]
    return steps if d.rng.random() < 0.5 else steps[::-1]


def spatial_heterogeneous(d: Draft) -> Steps:
    """A next-to goal and a state goal, no order."""
    goals: list[Goal] = [_next_to(d), _state_goal(d)]
    return [goals[::-1] if d.rng.random() < 0.5 else goals]


FAMILIES: dict[tuple[str, ...], Family] = {
    (): constraint_free,
    ("spatial",): spatial,
    ("temporal",): temporal,
    ("heterogeneous",): heterogeneous,
    ("spatial", "temporal"): spatial_temporal,
    ("heterogeneous", "temporal"): temporal_heterogeneous,
    ("heterogeneous", "spatial"): spatial_heterogeneous,
}
"""The family for each combo (categories sorted; ``()`` is constraint-free)."""


# --- the episode ----------------------------------------------------------------------


def _described(steps: Steps) -> list[Obj]:
    out: list[Obj] = []
    for step in steps:
        for goal in step:
            if isinstance(goal, MoveSome):
                continue
            if isinstance(goal, NextToSome):
                out += [goal.b] if goal.b not in out else []
                continue
            out += [o for o in goal_objects(goal) if o not in out]
    return out


def _beside(steps: Steps) -> list[Obj]:
    """Objects named after "next to" in a clause that names their furniture already."""
    return [g.b for s in steps for g in s if isinstance(g, NextTo) and g.target and not g.both]


def _nameable(d: Draft, described: list[Obj], beside: list[Obj]) -> bool:
    for o in described:
        options = reference_options(o, d.objects, d.index)
        if o in beside:
            options = [r for r in options if r.kind != "furniture"]
        if not options:
            return False
    return True


def _add_distractors(d: Draft, steps: Steps) -> None:
    """Objects no goal mentions, some of a goal object's type; every goal object stays nameable."""
    described = _described(steps)
    beside = _beside(steps)
    if not _nameable(d, described, beside):
        raise Retry
    n_goal = len(d.objects)
    if n_goal + 1 > MAX_OBJECTS:
        raise Retry
    total = d.rng.randint(max(MIN_OBJECTS, n_goal + 1), MAX_OBJECTS)
    goal_types = sorted({o.type for o in described})
    for _ in range(4 * MAX_OBJECTS):
        if len(d.objects) >= total:
            break
        pool = goal_types if goal_types and d.rng.random() < 0.2 else sorted(OBJECTS)
        otype = d.rng.choice(pool)
        crowded = sum(o.type == otype for o in d.objects) >= MAX_SAME_TYPE
        if crowded or otype in d.group_types or not d.homes(otype):
            continue
        obj = d.place(otype)
        if not _nameable(d, described, beside):
            d.objects.remove(obj)
    if len(d.objects) < MIN_OBJECTS or len(d.objects) == n_goal:
        raise Retry


def _agents(rng: random.Random, scene: Scene) -> dict[str, dict[str, float]]:
    out = {}
    for agent, room in zip(("agent_0", "agent_1"), rng.sample(list(scene.rooms), 2), strict=True):
        if rng.random() < 0.5:
            x, y = room.centre
        else:
            x = rng.uniform(room.x + 0.3, room.x + room.width - 0.3)
            y = rng.uniform(room.y + 0.3, room.y + room.depth - 0.3)
        out[agent] = {"x": round(x, 2), "y": round(y, 2)}
    return out


def _next_to_pairs(d: Draft, steps: Steps) -> list[list[str]]:
    """Some initial next-to pairs among objects sharing a furniture, never a goal pair."""
    goal_pairs = {frozenset((g.a.id, g.b.id)) for s in steps for g in s if isinstance(g, NextTo)}
    goal_pairs |= {
        frozenset((o.id, g.b.id))
        for s in steps
        for g in s
        if isinstance(g, NextToSome)
        for o in g.objects
    }
    pairs = []
    for f in sorted({o.furniture.id for o in d.objects}):
        here = sorted(o.id for o in d.objects if o.furniture.id == f and o.relation == "on")
        if len(here) >= 2 and d.rng.random() < 0.3:
            a, b = d.rng.sample(here, 2)
            if frozenset((a, b)) not in goal_pairs:
                pairs.append(sorted((a, b)))
    return pairs


def _object_json(o: Obj) -> JSONObject:
    return {"id": o.id, "type": o.type, o.relation: o.furniture.id, "states": dict(o.states)}


def draw_episode(
    rng: random.Random, scene: Scene, combo: tuple[str, ...], episode_id: str, index: SceneIndex
) -> Episode:
    """One episode of the given categories in the given house (drawn until it fits)."""
    family = FAMILIES[combo]
    for _ in range(ATTEMPTS):
        d = Draft(rng, scene, index)
        try:
            steps = family(d)
            _add_distractors(d, steps)
        except Retry:
            continue
        return _finish(d, steps, combo, episode_id)
    raise RuntimeError(f"no {combo or 'constraint-free'} episode fits {scene.scene_id}")


def _finish(d: Draft, steps: Steps, combo: tuple[str, ...], episode_id: str) -> Episode:
    rng = d.rng
    rng.shuffle(d.objects)
    for k, o in enumerate(d.objects):
        o.id = f"{o.type}_{k}"
    temporal_task = "temporal" in combo
    renderer = Renderer(rng, d.index, d.objects, _beside(steps))
    instruction = renderer.instruction(steps, temporal_task)
    articulated = sorted({o.furniture.id for o in d.objects if o.furniture.articulated})
    data = {
        "episode_id": episode_id,
        "scene_id": d.scene.scene_id,
        "instruction": instruction,
        "objects": [_object_json(o) for o in d.objects],
        "next_to": _next_to_pairs(d, steps),
        "open": {f: True for f in articulated if rng.random() < 0.25},
        "agents": _agents(rng, d.scene),
        "evaluation": compile_steps(steps, temporal_task),
    }
    return Episode.model_validate(data)
