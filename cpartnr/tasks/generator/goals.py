"""The goals of a generated task, and their compilation to a PARTNR evaluation.

A task is a list of *steps*, each a list of *goals*. Every goal compiles to one or more
propositions (and maybe a Same- or DifferentArgConstraint); placement propositions get a
TerminalSatisfactionConstraint; when the task is temporal, every proposition of a step
gets a DAG edge to every proposition of the next one. An object moved again in a later
step ("put the cup on the table, then put it in the sink") leaves its earlier placement
out of the terminal constraint, and its later placement depends on the earlier one
(``after_satisfied``), as PARTNR's tasks of that shape do. The same goals are rendered into
words by :mod:`cpartnr.tasks.generator.language`, so the instruction and the evaluation
come from one source.

Targets are *sets* named by a furniture type and optionally a room type ("a table in
the living room" is every table of every living room), so a phrase means exactly the
handles it compiles to.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal

from cpartnr.jsontypes import JSONLike
from cpartnr.scene.models import Furniture, Relation, Scene
from cpartnr.tasks.generator.catalogue import OBJECTS

JSON = dict[str, JSONLike]
PLACEMENT_FUNCTIONS = frozenset(
    ("is_on_top", "is_inside", "is_in_room", "is_on_floor", "is_next_to")
)
"""Propositions about where things are; they must still hold at the end."""


class SceneIndex:
    """Lookups over one scene: furniture sets by (type, room type), rooms by type."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        self.room_type = {r.id: r.type for r in scene.rooms}
        self._sets: dict[tuple[str, str | None], tuple[Furniture, ...]] = {}
        self._homes: dict[str, list[tuple[Furniture, Relation]]] = {}

    @cached_property
    def rooms_of_type(self) -> dict[str, tuple[str, ...]]:
        """Room ids per room type, in file order."""
        out: dict[str, list[str]] = {}
        for r in self.scene.rooms:
            out.setdefault(r.type, []).append(r.id)
        return {k: tuple(v) for k, v in out.items()}

    def furniture_set(self, ftype: str, room_type: str | None) -> tuple[Furniture, ...]:
        """Every furniture of ``ftype`` (floors included), in rooms of ``room_type`` if given."""
        key = (ftype, room_type)
        if key not in self._sets:
            self._sets[key] = tuple(
                f
                for f in self.scene.all_furniture
                if f.type == ftype and (room_type is None or self.room_type[f.room] == room_type)
            )
        return self._sets[key]

    def homes(self, otype: str) -> list[tuple[Furniture, Relation]]:
        """Where an object of ``otype`` plausibly stands in this house, in file order."""
        if otype not in self._homes:
            kind = OBJECTS[otype]
            self._homes[otype] = [
                (f, rel)
                for f in self.scene.all_furniture
                if self.room_type[f.room] in kind.rooms
                for ftype, rel in kind.homes
                if f.type == ftype
            ]
        return self._homes[otype]

    def room_type_of(self, furniture: Furniture) -> str:
        """The type of the room a furniture stands in."""
        return self.room_type[furniture.room]


@dataclass(eq=False)
class Obj:
    """A movable object of an episode being built; its id is given when the episode is final."""

    type: str
    furniture: Furniture
    relation: Relation
    states: dict[str, bool] = field(default_factory=dict)
    id: str = ""


@dataclass(frozen=True)
class Target:
    """Where objects go: a set of furniture (``on``/``within``), of rooms, or any floor.

    ``kind`` is ``furniture`` (``ftype`` set, ``room_type`` optional), ``room``
    (``room_type`` set) or ``floor`` (any floor at all: ``is_on_floor``).
    """

    kind: Literal["furniture", "room", "floor"]
    relation: Relation
    ftype: str | None
    room_type: str | None
    handles: tuple[str, ...]


@dataclass(frozen=True)
class Move:
    """Put each of some objects (of any types) at one target; one proposition each."""

    objects: tuple[Obj, ...]
    target: Target


@dataclass(frozen=True)
class MoveSome:
    """Put ``number`` of a group of same-type objects at a target (one proposition)."""

    objects: tuple[Obj, ...]
    number: int
    target: Target


@dataclass(frozen=True)
class MoveTogether:
    """Put two objects on one furniture of a set, or on two different ones.

    ``same_arg``: a SameArgConstraint; ``same_receptacle``: is_same_receptacle;
    ``different_arg``: a DifferentArgConstraint.
    """

    objects: tuple[Obj, Obj]
    target: Target
    style: Literal["same_arg", "same_receptacle", "different_arg"]


@dataclass(frozen=True)
class NextToSome:
    """Put ``number`` of a group of same-type objects next to ``b`` (one proposition)."""

    objects: tuple[Obj, ...]
    number: int
    b: Obj


@dataclass(frozen=True)
class Pour:
    """Pour from a filled ``source`` into ``obj``: ``is_filled`` of ``obj``."""

    source: Obj
    obj: Obj


@dataclass(frozen=True)
class NextTo:
    """Put ``a`` next to ``b``: on ``target`` if given, moving ``b`` there too if ``both``."""

    a: Obj
    b: Obj
    target: Target | None = None
    both: bool = False


StateFunction = Literal["is_clean", "is_filled", "is_powered_on", "is_powered_off"]


@dataclass(frozen=True)
class State:
    """Bring an object to a state: ``is_clean``, ``is_filled``, ``is_powered_on``/``off``."""

    obj: Obj
    function: StateFunction


Goal = Move | MoveSome | MoveTogether | NextTo | NextToSome | State | Pour


def goal_objects(goal: Goal) -> tuple[Obj, ...]:
    """Every object a goal mentions, in the order the instruction names them."""
    if isinstance(goal, NextTo):
        return (goal.a, goal.b)
    if isinstance(goal, NextToSome):
        return (*goal.objects, goal.b)
    if isinstance(goal, State):
        return (goal.obj,)
    if isinstance(goal, Pour):
        return (goal.source, goal.obj)
    return tuple(goal.objects)


def _placement(objs: Sequence[Obj], target: Target, number: int = 1, same: bool = False) -> JSON:
    handles = [o.id for o in objs]
    if target.kind == "room":
        args: JSON = {"object_handles": handles, "room_ids": list(target.handles)}
        function = "is_in_room"
    elif target.kind == "floor":
        args, function = {"object_handles": handles}, "is_on_floor"
    else:
        args = {"object_handles": handles, "receptacle_handles": list(target.handles)}
        function = "is_on_top" if target.relation == "on" else "is_inside"
        if same:
            args["is_same_receptacle"] = True
    if number != 1:
        args["number"] = number
    return {"function": function, "args": args}


def _next_to(a: Obj, b: Obj) -> JSON:
    return {
        "function": "is_next_to",
        "args": {"entity_handles_a": [a.id], "entity_handles_b": [b.id]},
    }


Pairs = list[tuple[str, int, int]]
"""(constraint type, index, index) of Same/DifferentArg pairs on ``receptacle_handles``."""


def compile_goal(goal: Goal) -> tuple[list[JSON], Pairs]:
    """The propositions of one goal, and index pairs constrained on their receptacle."""
    if isinstance(goal, NextToSome):
        args: JSON = {
            "entity_handles_a": [o.id for o in goal.objects],
            "entity_handles_b": [goal.b.id],
            "number": goal.number,
        }
        return [{"function": "is_next_to", "args": args}], []
    if isinstance(goal, Pour):
        return [{"function": "is_filled", "args": {"object_handles": [goal.obj.id]}}], []
    if isinstance(goal, Move):
        return [_placement([o], goal.target) for o in goal.objects], []
    if isinstance(goal, MoveSome):
        return [_placement(goal.objects, goal.target, number=goal.number)], []
    if isinstance(goal, MoveTogether):
        if goal.style == "same_receptacle":
            return [_placement(goal.objects, goal.target, number=2, same=True)], []
        kind = "DifferentArgConstraint" if goal.style == "different_arg" else "SameArgConstraint"
        return [_placement([o], goal.target) for o in goal.objects], [(kind, 0, 1)]
    if isinstance(goal, NextTo):
        props = []
        if goal.target is not None:
            props.append(_placement([goal.a], goal.target))
            if goal.both:
                props.append(_placement([goal.b], goal.target))
        return [*props, _next_to(goal.a, goal.b)], []
    return [{"function": goal.function, "args": {"object_handles": [goal.obj.id]}}], []


def _moved_again(steps: Sequence[Sequence[Goal]], step_indices: list[list[int]]) -> dict[int, int]:
    """Later placement index -> the earlier one of the same single object (moved twice)."""
    last: dict[int, int] = {}  # id(object) -> index of its latest single-object placement
    out: dict[int, int] = {}
    for step, indices in zip(steps, step_indices, strict=True):
        here: dict[int, int] = {}
        for goal, index in zip(step, indices, strict=False):
            if isinstance(goal, Move) and len(goal.objects) == 1:
                key = id(goal.objects[0])
                if key in last:
                    out[index] = last[key]
                here[key] = index
        last.update(here)
    return out


def compile_steps(steps: Sequence[Sequence[Goal]], temporal: bool) -> JSON:
    """The evaluation of a task (a JSON dict in the episode format)."""
    props: list[JSON] = []
    pairs: Pairs = []
    step_indices: list[list[int]] = []
    starts: list[list[int]] = []
    for step in steps:
        indices: list[int] = []
        firsts: list[int] = []
        for goal in step:
            base = len(props)
            goal_props, goal_pairs = compile_goal(goal)
            props += goal_props
            pairs += [(kind, base + i, base + j) for kind, i, j in goal_pairs]
            indices += range(base, len(props))
            firsts.append(base)
        step_indices.append(indices)
        starts.append(firsts)
    again = _moved_again(steps, starts) if temporal else {}
    constraints: list[JSON] = []
    if temporal:
        edges = [
            [a, b]
            for earlier, later in itertools.pairwise(step_indices)
            for a in earlier
            for b in later
        ]
        constraints.append({"type": "TemporalConstraint", "args": {"dag_edges": edges}})
    for kind, i, j in pairs:
        names = ["receptacle_handles", "receptacle_handles"]
        constraints.append(
            {"type": kind, "args": {"proposition_indices": [i, j], "arg_names": names}}
        )
    left = set(again.values())
    terminal = [
        i for i, p in enumerate(props) if p["function"] in PLACEMENT_FUNCTIONS and i not in left
    ]
    if terminal:
        constraints.append(
            {"type": "TerminalSatisfactionConstraint", "args": {"proposition_indices": terminal}}
        )
    dependencies: list[JSON] = [
        {
            "proposition_indices": [later],
            "depends_on": [earlier],
            "relation_type": "after_satisfied",
        }
        for later, earlier in sorted(again.items())
    ]
    return {"propositions": props, "dependencies": dependencies, "constraints": constraints}
