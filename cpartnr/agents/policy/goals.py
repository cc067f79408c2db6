"""The structured evaluation as an ordered list of subgoals, and their status in a belief.

The scripted agents are a structured-goal baseline: they read the episode's evaluation
(propositions, dependencies, constraints), not the instruction. Each proposition becomes
one :class:`Subgoal`; the order respects every ``TemporalConstraint`` edge (and the
orderings that dependencies and next-to references imply). Argument constraints
(``SameArgConstraint`` / ``DifferentArgConstraint``) are resolved once, here, so both
agents agree on the same receptacles without talking.

Whether a subgoal holds is judged on an agent's own world graph, never on the true state.
"""

from __future__ import annotations

import dataclasses
import heapq
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal

from cpartnr.scene.models import Scene
from cpartnr.scene.worldgraph import ObjectBelief
from cpartnr.tasks.models import (
    STATE_FUNCTIONS,
    DifferentArgConstraint,
    Evaluation,
    Proposition,
    SameArgConstraint,
    TemporalConstraint,
    TerminalSatisfactionConstraint,
)

SKILL_OF_STATE = {
    ("is_clean", True): "Clean",
    ("is_filled", True): "Fill",
    ("is_powered_on", True): "PowerOn",
    ("is_powered_on", False): "PowerOff",
}
"""The human skill that makes a state true; is_dirty and is_empty have none."""
STATE_OF_SKILL = {skill: key for key, skill in SKILL_OF_STATE.items()}
"""What each state skill sets: skill -> (state, value)."""

_RELATION = {"is_on_top": "on", "is_inside": "within", "is_in_room": "on", "is_on_floor": "on"}
_LIST_ARGS = (
    "object_handles",
    "receptacle_handles",
    "room_ids",
    "entity_handles_a",
    "entity_handles_b",
)

NextTo = Callable[[str, str], bool]
"""Whether the agent believes two objects are next to each other."""
Lookup = Callable[[str], ObjectBelief | None]
"""An agent's belief about one object (None if it knows nothing of it)."""

Kind = Literal["place", "state", "next_to"]


@dataclass(frozen=True)
class Subgoal:
    """What one proposition asks of the agents.

    Attributes:
        index: the proposition's index in the evaluation.
        function: the proposition's function name.
        kind: ``place`` (move objects to receptacles, rooms or the floor), ``state``
            (a human skill on objects) or ``next_to`` (place an object beside another).
        objects: the candidate objects ("any of").
        number: how many of them must satisfy it.
        relation: ``on`` or ``within`` for placements.
        targets: the allowed furniture; empty for ``next_to`` (the reference's furniture).
        rooms: for ``is_in_room``: any furniture of these rooms counts.
        same_target: all counted objects must share one target.
        refs: per object, the references it must be placed next to.
        state: the state a ``state`` subgoal reads, and ``value`` the value it asks for.
        skill: the human tool that achieves it (None: no skill can, e.g. is_dirty).
        after: the subgoals that must first hold before this one may be worked on.
        terminal: whether it must still hold at the end (TerminalSatisfactionConstraint).
    """

    index: int
    function: str
    kind: Kind
    objects: tuple[str, ...]
    number: int = 1
    relation: str = "on"
    targets: tuple[str, ...] = ()
    rooms: tuple[str, ...] = ()
    same_target: bool = False
    refs: tuple[tuple[str, tuple[str, ...]], ...] = ()
    state: str = ""
    value: bool = True
    skill: str | None = None
    after: tuple[int, ...] = ()
    terminal: bool = False

    def refs_of(self, obj: str) -> tuple[str, ...]:
        """The references ``obj`` must be placed next to (empty if none)."""
        for name, refs in self.refs:
            if name == obj:
                return tuple(r for r in refs if r != obj)
        return ()

    @property
    def human_only(self) -> bool:
        """Whether only the human has the skill for it."""
        return self.kind == "state"

    def satisfies(self, obj: str, belief: ObjectBelief | None, scene: Scene) -> str | None:
        """The target ``obj`` stands on for this placement, or None if it does not count."""
        if belief is None or belief.furniture is None or self.kind == "state":
            return None
        furniture = belief.furniture
        if self.function == "is_in_room":
            room = scene.furniture_by_id[furniture].room
            return furniture if room in self.rooms else None
        if self.function == "is_on_floor":
            return furniture if scene.furniture_by_id[furniture].is_floor else None
        if self.kind == "next_to":
            return furniture
        if furniture in self.targets and belief.relation == self.relation:
            return furniture
        return None


@dataclass(frozen=True)
class GoalSet:
    """The subgoals of one episode, by proposition index, and the order to work on them."""

    goals: tuple[Subgoal, ...]
    order: tuple[int, ...]
    successors: dict[int, tuple[int, ...]] = field(default_factory=dict)

    def ordered(self) -> list[Subgoal]:
        """The subgoals in working order."""
        return [self.goals[i] for i in self.order]

    def has_successors(self, index: int) -> bool:
        """Whether another subgoal waits for this one (a prerequisite worth announcing)."""
        return bool(self.successors.get(index))


class GoalCache:
    """Compiled subgoals of the last few evaluations, shared by agents of one process.

    Both agents of an episode, in every condition, compile the same evaluation; sharing
    the result saves that work. An entry is used only for the very same evaluation object.
    """

    def __init__(self, size: int = 16) -> None:
        self.size = size
        self._entries: dict[int, tuple[Evaluation, Scene, GoalSet]] = {}

    def get(self, evaluation: Evaluation, scene: Scene) -> GoalSet:
        """The evaluation's subgoals, compiled once."""
        key = id(evaluation)
        found = self._entries.get(key)
        if found is not None and found[0] is evaluation and found[1] is scene:
            return found[2]
        goals = compile_goals(evaluation, scene)
        if len(self._entries) >= self.size:
            del self._entries[next(iter(self._entries))]
        self._entries[key] = (evaluation, scene, goals)
        return goals


def compile_goals(evaluation: Evaluation, scene: Scene) -> GoalSet:
    """Turn an evaluation into ordered subgoals (deterministic: ties break by index)."""
    args = _resolved_args(evaluation)
    edges = _explicit_edges(evaluation)
    terminal = {
        i
        for c in evaluation.constraints
        if isinstance(c, TerminalSatisfactionConstraint)
        for i in c.args.proposition_indices
    }
    goals = [
        _subgoal(i, p, args[i], scene, i in terminal) for i, p in enumerate(evaluation.propositions)
    ]
    implicit = _merge_next_to(goals)
    order = _toposort(len(goals), edges, implicit)
    preds: dict[int, set[int]] = {i: set() for i in range(len(goals))}
    succs: dict[int, set[int]] = {i: set() for i in range(len(goals))}
    for a, b in edges:
        preds[b].add(a)
        succs[a].add(b)
    final = tuple(dataclasses.replace(g, after=tuple(sorted(preds[g.index]))) for g in goals)
    return GoalSet(final, order, {k: tuple(sorted(v)) for k, v in succs.items()})


def _subgoal(
    index: int, prop: Proposition, args: dict[str, list[str]], scene: Scene, terminal: bool
) -> Subgoal:
    fn = prop.function
    number = prop.args.number
    if fn in STATE_FUNCTIONS:
        state, value = STATE_FUNCTIONS[fn]
        return Subgoal(
            index,
            fn,
            "state",
            tuple(args["object_handles"]),
            number,
            state=state,
            value=value,
            skill=SKILL_OF_STATE.get((state, value)),
            terminal=terminal,
        )
    if fn == "is_next_to":
        a = tuple(args["entity_handles_a"])
        refs = tuple((obj, tuple(args["entity_handles_b"])) for obj in a)
        return Subgoal(index, fn, "next_to", a, number, refs=refs, terminal=terminal)
    objects = tuple(args["object_handles"])
    if fn == "is_in_room":
        rooms = tuple(args["room_ids"])
        targets = tuple(f for r in rooms for f in _room_targets(scene, r))
        return Subgoal(index, fn, "place", objects, number, "on", targets, rooms, terminal=terminal)
    if fn == "is_on_floor":
        floors = tuple(f.id for f in scene.all_furniture if f.is_floor)
        return Subgoal(index, fn, "place", objects, number, "on", floors, terminal=terminal)
    same = bool(getattr(prop.args, "is_same_receptacle", False))
    targets = tuple(args["receptacle_handles"])
    if same:
        targets = targets[:1]
    return Subgoal(
        index, fn, "place", objects, number, _RELATION[fn], targets, (), same, terminal=terminal
    )


def _room_targets(scene: Scene, room: str) -> tuple[str, ...]:
    """Furniture of a room that takes an object ``on`` it: open surfaces first, the floor last."""
    out = []
    for fid in scene.furniture_of_room.get(room, ()):
        f = scene.furniture_by_id[fid]
        if "on" in f.supports and not f.articulated:
            out.append(fid)
    return tuple(out)


def _resolved_args(evaluation: Evaluation) -> list[dict[str, list[str]]]:
    """Each proposition's list arguments, narrowed by Same/DifferentArg constraints."""
    args: list[dict[str, list[str]]] = []
    for p in evaluation.propositions:
        args.append({k: list(getattr(p.args, k)) for k in _LIST_ARGS if hasattr(p.args, k)})
    for con in evaluation.constraints:
        if isinstance(con, SameArgConstraint):
            _narrow_same(args, con.args.proposition_indices, con.args.arg_for)
        elif isinstance(con, DifferentArgConstraint):
            _narrow_different(args, con.args.proposition_indices, con.args.arg_for)
    return args


def _narrow_same(
    args: list[dict[str, list[str]]], indices: list[int], arg_for: Callable[[int], str]
) -> None:
    lists = [args[i].get(arg_for(k)) for k, i in enumerate(indices)]
    if any(values is None for values in lists):
        return
    common = [v for v in lists[0] or [] if all(v in (other or []) for other in lists[1:])]
    if common:
        for k, i in enumerate(indices):
            args[i][arg_for(k)] = [common[0]]


def _narrow_different(
    args: list[dict[str, list[str]]], indices: list[int], arg_for: Callable[[int], str]
) -> None:
    used: set[str] = set()
    for k, i in enumerate(indices):
        values = args[i].get(arg_for(k))
        if not values:
            continue
        free = [v for v in values if v not in used]
        if free:
            args[i][arg_for(k)] = [free[0]]
            used.add(free[0])


def _explicit_edges(evaluation: Evaluation) -> list[tuple[int, int]]:
    """Ordering edges (a before b) from temporal constraints and dependencies."""
    edges: list[tuple[int, int]] = []
    for con in evaluation.constraints:
        if isinstance(con, TemporalConstraint):
            edges.extend((a, b) for a, b in con.args.dag_edges)
    for dep in evaluation.dependencies:
        for p in dep.proposition_indices:
            for d in dep.depends_on:
                if dep.relation_type in ("after_satisfied", "while_satisfied"):
                    edges.append((d, p))
                elif dep.relation_type == "before_satisfied":
                    edges.append((p, d))
    return [(a, b) for a, b in edges if a != b]


def _merge_next_to(goals: list[Subgoal]) -> list[tuple[int, int]]:
    """Fold each next-to into the placement of its object; return implied orderings.

    A placement of object ``a`` that must end next to ``b`` is done in one ``Place``
    with ``next_to b``, after ``b``'s own placement (if it has one).
    """
    implied: list[tuple[int, int]] = []
    for k, goal in enumerate(goals):
        if goal.kind != "next_to":
            continue
        refs = dict(goal.refs)
        for p, place in enumerate(goals):
            if place.kind != "place" or not set(place.objects) & set(refs):
                continue
            merged = dict(place.refs)
            for obj in place.objects:
                if obj in refs:
                    merged[obj] = tuple(dict.fromkeys(merged.get(obj, ()) + refs[obj]))
            goals[p] = dataclasses.replace(place, refs=tuple(merged.items()))
            for q, other in enumerate(goals):
                ref_objs = {r for rs in refs.values() for r in rs}
                if q != p and other.kind == "place" and set(other.objects) & ref_objs:
                    implied.append((q, p))
            implied.append((p, k))
    return implied


def _toposort(
    n: int, edges: Sequence[tuple[int, int]], implied: Sequence[tuple[int, int]]
) -> tuple[int, ...]:
    """Kahn's order, smallest index first; implied edges are kept only if acyclic."""
    children: dict[int, set[int]] = {i: set() for i in range(n)}
    for a, b in edges:
        children[a].add(b)
    for a, b in implied:
        if a != b and not _reaches(children, b, a):
            children[a].add(b)
    indegree = [0] * n
    for kids in children.values():
        for b in kids:
            indegree[b] += 1
    ready = [i for i in range(n) if indegree[i] == 0]
    heapq.heapify(ready)
    order: list[int] = []
    while ready:
        i = heapq.heappop(ready)
        order.append(i)
        for b in sorted(children[i]):
            indegree[b] -= 1
            if indegree[b] == 0:
                heapq.heappush(ready, b)
    return tuple(order)


def _reaches(children: dict[int, set[int]], start: int, goal: int) -> bool:
    stack, seen = [start], {start}
    while stack:
        node = stack.pop()
        if node == goal:
            return True
        for nxt in children[node]:
            if nxt not in seen:
                seen.add(nxt)
                stack.append(nxt)
    return False


def count_holding(goal: Subgoal, lookup: Lookup, scene: Scene, next_to: NextTo) -> int:
    """How many of the goal's objects the agent believes satisfy it."""
    if goal.kind == "state":
        count = 0
        for obj in goal.objects:
            belief = lookup(obj)
            if belief is not None and belief.states.get(goal.state) == goal.value:
                count += 1
        return count
    per_target: dict[str, int] = {}
    for obj in goal.objects:
        target = goal.satisfies(obj, lookup(obj), scene)
        if target is None:
            continue
        refs = goal.refs_of(obj)
        if refs and not any(next_to(obj, r) for r in refs):
            continue
        per_target[target] = per_target.get(target, 0) + 1
    if not per_target:
        return 0
    return max(per_target.values()) if goal.same_target else sum(per_target.values())


def holds(goal: Subgoal, lookup: Lookup, scene: Scene, next_to: NextTo) -> bool:
    """Whether the agent believes the subgoal holds now."""
    if goal.kind == "state" and goal.skill is None:
        return True  # no skill can change it: nothing to do, believe it
    return count_holding(goal, lookup, scene, next_to) >= goal.number
