"""A scene and an episode compiled into planning problems, one per stage.

The problem is kept small: its items are the objects the evaluation names (plus, when
something must be filled, every fillable object, as a possible source to pour from); its
furniture is where those items stand, the goal receptacles, the furniture of goal rooms,
every floor when a floor is a goal, and the faucets when water is needed. Navigation is
a complete graph between these locations and the agents' start points, weighted by the
simulator's walking time; a walk longer than the simulator's 600-step limit is split
into shorter hops through other furniture (:class:`NavTable`).

The initial state of every stage is read off a :class:`WorldState` (the true state the
evaluator reads), so stage ``k + 1`` starts exactly where stage ``k`` left the world.
"""

from __future__ import annotations

import heapq
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from cpartnr.planning.domain import DomainModel
from cpartnr.planning.formula import And as FAnd
from cpartnr.planning.formula import Atom, Formula, Not, is_literal_conjunction
from cpartnr.planning.goals import GoalContext, GoalError, GoalSpec, stages_of
from cpartnr.planning.steps import NAVIGATE_LIMIT
from cpartnr.rules import FAUCET_TYPES, walk_steps
from cpartnr.scene.geometry import Geometry, Point, distance
from cpartnr.scene.models import Scene, floor_id
from cpartnr.tasks.models import Episode, NextTo, StateProp
from cpartnr.tasks.propositions import compile_proposition
from cpartnr.tasks.state import WorldState

if TYPE_CHECKING:
    from unified_planning.model import Fluent, FNode, Object, Problem, Type

HUMAN = "agent_1"
AGENTS = ("agent_0", "agent_1")
STATE_FACTS = {
    "is_clean": ("clean", "dirty"),
    "is_filled": ("filled", "empty"),
    "is_powered_on": ("powered-on", "powered-off"),
}
"""Afforded state -> the predicates for its true and false values."""
GOAL_ACTION_PREFIX = "reach-goal-"
"""Names of the solver's goal actions (dropped from plans)."""
AFFORD = {"is_clean": "cleanable", "is_filled": "fillable", "is_powered_on": "powerable"}


def start_name(agent_id: str) -> str:
    """The location name of an agent's start point."""
    return f"start_{agent_id}"


@dataclass(frozen=True)
class NavTable:
    """Walking times between the problem's locations, and the legs of long walks.

    ``cost[(a, b)]`` is the number of steps from location ``a`` to furniture ``b``;
    ``hops[(a, b)]`` the Navigate targets and steps of that walk (one leg if direct).
    """

    cost: dict[tuple[str, str], int]
    hops: dict[tuple[str, str], tuple[tuple[str, int], ...]]
    points: dict[str, tuple[Point, str]] = field(default_factory=dict)
    geo: Geometry | None = None

    def legs(self, a: str, b: str) -> tuple[tuple[str, int], ...]:
        """The (target, steps) of each Navigate of the walk from ``a`` to ``b``."""
        if a == b:
            return ((b, walk_steps(0.0)),)
        return self.hops[(a, b)]

    def room_of(self, place: str) -> str | None:
        """The room of a location (None: not known to the table)."""
        known = self.points.get(place)
        return known[1] if known else None

    def entries(self, a: str, b: str) -> tuple[tuple[int, str], ...]:
        """The rooms one Navigate from ``a`` to ``b`` enters, and when.

        Each as (steps from the walk's start, room), reported at each door point as the
        simulator's walk does.
        """
        if a == b or self.geo is None:
            return ()
        (pa, ra), (pb, rb) = self.points[a], self.points[b]
        path = self.geo.path(pa, pb, ra, rb)
        return tuple(
            (walk_steps(path.cumulative[i]), path.rooms[i])
            for i in range(1, len(path.points) - 1)
            if path.rooms[i] != path.rooms[i - 1]
        )


@dataclass(frozen=True)
class CompiledTask:
    """An episode ready for planning: its objects, locations, walks and goals."""

    scene: Scene
    episode: Episode
    items: tuple[str, ...]
    furniture: tuple[str, ...]
    nav: NavTable
    spec: GoalSpec

    @property
    def next_to_goals(self) -> tuple[tuple[str, str], ...]:
        """The (a, b) pairs of the problem's items that some is_next_to names."""
        items = set(self.items)
        pairs: dict[tuple[str, str], None] = {}
        for prop in self.episode.evaluation.propositions:
            if isinstance(prop, NextTo):
                for a in prop.args.entity_handles_a:
                    for b in prop.args.entity_handles_b:
                        if a in items and b in items and a != b:
                            pairs[(a, b)] = None
        return tuple(pairs)

    @property
    def locations(self) -> tuple[str, ...]:
        """Every location: the agents' start points, then the furniture."""
        return tuple(start_name(a) for a in AGENTS) + self.furniture


def compile_task(scene: Scene, episode: Episode, geometry: Geometry | None = None) -> CompiledTask:
    """Choose the problem's items and furniture, measure the walks, build the goal spec.

    Raises:
        GoalError: if the evaluation cannot be turned into goals.
    """
    geo = geometry or Geometry(scene)
    items = _relevant_items(episode)
    furniture = _relevant_furniture(scene, episode, items)
    by_id = scene.furniture_by_id
    room_furniture: dict[str, list[str]] = {}
    for f in furniture:
        room_furniture.setdefault(by_id[f].room, []).append(f)
    ctx = GoalContext(
        items=frozenset(items),
        furniture=frozenset(furniture),
        room_furniture={r: tuple(fs) for r, fs in room_furniture.items()},
        floors=tuple(f for f in furniture if by_id[f].is_floor),
    )
    evaluation = episode.evaluation
    spec = GoalSpec(
        evaluation=evaluation,
        compiled=tuple(compile_proposition(p) for p in evaluation.propositions),
        stage_of=stages_of(evaluation),
        ctx=ctx,
    )
    nav = _nav_table(scene, episode, geo, furniture)
    return CompiledTask(scene, episode, items, furniture, nav, spec)


def _relevant_items(episode: Episode) -> tuple[str, ...]:
    names: dict[str, None] = {}
    fill = False
    for prop in episode.evaluation.propositions:
        if isinstance(prop, NextTo):
            names.update(dict.fromkeys(prop.args.entity_handles_a + prop.args.entity_handles_b))
        else:
            names.update(dict.fromkeys(prop.args.object_handles))
        fill = fill or (isinstance(prop, StateProp) and prop.function == "is_filled")
    if fill:
        names.update(dict.fromkeys(o.id for o in episode.objects if "is_filled" in o.states))
    known = episode.object_by_id
    return tuple(n for n in names if n in known)


def _relevant_furniture(scene: Scene, episode: Episode, items: Iterable[str]) -> tuple[str, ...]:
    by_id = scene.furniture_by_id
    wanted: dict[str, None] = {}
    water = floor = False
    for oid in items:
        wanted[episode.object_by_id[oid].furniture] = None
    for prop in episode.evaluation.propositions:
        if prop.function in ("is_on_top", "is_inside"):
            wanted.update(dict.fromkeys(prop.args.receptacle_handles))
        elif prop.function == "is_in_room":
            for room in prop.args.room_ids:
                wanted.update(dict.fromkeys(_room_spots(scene, room)))
        floor = floor or prop.function == "is_on_floor"
        water = water or prop.function in ("is_clean", "is_filled")
    if water:
        wanted.update(dict.fromkeys(f.id for f in scene.all_furniture if f.has_faucet))
    if floor:
        # Any floor will do; the ones worth walking to are in rooms the plan visits anyway.
        rooms = [by_id[f].room for f in wanted if f in by_id]
        rooms += [_room_of(scene, (p.x, p.y)) for p in episode.agents.values()]
        wanted.update(dict.fromkeys(floor_id(r) for r in rooms if r))
    return tuple(f for f in wanted if f in by_id)


def _room_of(scene: Scene, point: Point) -> str:
    for room in scene.rooms:
        if room.contains(*point):
            return room.id
    return ""


def _room_spots(scene: Scene, room: str) -> list[str]:
    """Where to put an object that must be in ``room``.

    Its floor, and by each of its doors the nearest furniture to put things on (a walk
    into the room is shortest there); the rest of the room's furniture is left out.
    """
    if room not in scene.room_by_id:
        return []
    spots = [floor_id(room)]
    by_id = scene.furniture_by_id
    candidates = [f for f in scene.furniture_of_room[room] if "on" in by_id[f].supports]
    for door in scene.doors:
        if room in door.rooms and candidates:
            spots.append(
                min(candidates, key=lambda f: distance((by_id[f].x, by_id[f].y), (door.x, door.y)))
            )
    return list(dict.fromkeys(spots))


# --- walking --------------------------------------------------------------------------


def _nav_table(
    scene: Scene, episode: Episode, geo: Geometry, furniture: tuple[str, ...]
) -> NavTable:
    points: dict[str, tuple[Point, str]] = {f.id: ((f.x, f.y), f.room) for f in scene.all_furniture}
    for agent_id, start in episode.agents.items():
        point = (start.x, start.y)
        points[start_name(agent_id)] = (point, geo.room_of(point))

    def steps(a: str, b: str) -> int:
        (pa, ra), (pb, rb) = points[a], points[b]
        return walk_steps(geo.path_length(pa, pb, ra, rb))

    cost: dict[tuple[str, str], int] = {}
    hops: dict[tuple[str, str], tuple[tuple[str, int], ...]] = {}
    sources = [start_name(a) for a in AGENTS] + list(furniture)
    for a in sources:
        for b in furniture:
            if a == b:
                continue
            direct = steps(a, b)
            chain = ((b, direct),) if direct <= NAVIGATE_LIMIT else _split_walk(a, b, steps, scene)
            hops[(a, b)] = chain
            cost[(a, b)] = sum(s for _, s in chain)
    return NavTable(cost, hops, points, geo)


def _split_walk(
    source: str, goal: str, steps: Callable[[str, str], int], scene: Scene
) -> tuple[tuple[str, int], ...]:
    """The quickest chain of walks of at most 600 steps each, through any furniture.

    Raises:
        GoalError: if no such chain exists (a house too large to cross in 600-step walks).
    """
    nodes = [f.id for f in scene.all_furniture]
    best: dict[str, int] = {source: 0}
    prev: dict[str, str] = {}
    queue = [(0, source)]
    while queue:
        d, node = heapq.heappop(queue)
        if node == goal:
            chain = [goal]
            while prev.get(chain[-1], source) != source:
                chain.append(prev[chain[-1]])
            chain.reverse()
            legs = zip([source, *chain[:-1]], chain, strict=True)
            return tuple((b, steps(a, b)) for a, b in legs)
        if d > best.get(node, d):
            continue
        for nxt in nodes:
            w = steps(node, nxt) if nxt != node else NAVIGATE_LIMIT + 1
            if w <= NAVIGATE_LIMIT and d + w < best.get(nxt, 1 << 60):
                best[nxt], prev[nxt] = d + w, node
                heapq.heappush(queue, (d + w, nxt))
    raise GoalError(f"no chain of walks of at most {NAVIGATE_LIMIT} steps from {source} to {goal}")


# --- the initial state of a stage ------------------------------------------------------


def state_facts(task: CompiledTask, world: WorldState, positions: dict[str, str]) -> list[Atom]:
    """The true atoms of a stage's initial state.

    Args:
        task: the compiled episode.
        world: the true state where the stage starts.
        positions: each agent's location (a start point or a furniture).
    """
    facts: list[Atom] = []
    held = {h: o for o, h in world.holder.items() if h is not None}
    for agent_id in AGENTS:
        facts.append(Atom("at", (agent_id, positions[agent_id])))
        obj = held.get(agent_id)
        facts.append(Atom("holding", (agent_id, obj)) if obj else Atom("hand-empty", (agent_id,)))
    facts.append(Atom("state-skills", (HUMAN,)))
    facts += _furniture_facts(task, world)
    for oid in task.items:
        facts += _item_facts(task, world, oid)
    items = set(task.items)
    for a, b in task.next_to_goals:
        facts += [Atom("next-to-goal", (a, b)), Atom("next-to-goal", (b, a))]
    for pair in sorted(tuple(sorted(p)) for p in world.next_to):
        a, b = pair
        if a in items and b in items and world.are_next_to(a, b):
            facts += [Atom("next-to", (a, b)), Atom("next-to", (b, a))]
    return facts


def _furniture_facts(task: CompiledTask, world: WorldState) -> list[Atom]:
    out: list[Atom] = []
    by_id = task.scene.furniture_by_id
    for fid in task.furniture:
        f = by_id[fid]
        for relation, pred in (("on", "supports-on"), ("within", "supports-within")):
            if relation in f.supports:
                out.append(Atom(pred, (fid,)))
        if f.has_faucet:
            out.append(Atom("has-faucet", (fid,)))
        closed = f.articulated and not world.is_open.get(fid, False)
        out.append(Atom("closed" if closed else "accessible", (fid,)))
        if f.articulated:
            out.append(Atom("articulated", (fid,)))
    return out


def _item_facts(task: CompiledTask, world: WorldState, oid: str) -> list[Atom]:
    out: list[Atom] = []
    place = world.furniture.get(oid)
    if place is not None:
        out.append(Atom("inside" if world.relation[oid] == "within" else "on", (oid, place)))
    spec = task.episode.object_by_id[oid]
    for key, value in world.states.get(oid, {}).items():
        yes, no = STATE_FACTS[key]
        out.append(Atom(AFFORD[key], (oid,)))
        out.append(Atom(yes if value else no, (oid,)))
        if key == "is_clean" and spec.type not in FAUCET_TYPES:
            out.append(Atom("dry-cleanable", (oid,)))
    return out


# --- the unified-planning problem ------------------------------------------------------


def build_problem(
    domain: DomainModel,
    task: CompiledTask,
    facts: list[Atom],
    goals: list[Formula],
    name: str = "stage",
    goal_actions: bool = False,
    with_costs: bool = True,
) -> Problem:
    """The unified-planning problem of one stage: objects, initial state, goals, walks.

    With ``goal_actions``, each goal conjunct that is not a plain conjunction of literals
    gets a zero-cost action ``reach-goal-<k>`` that has it as precondition and sets an
    atom ``goal-<k>`` which every domain action clears, so all of them are checked on the
    final state. This keeps Fast Downward's translator from turning a disjunctive goal
    into axioms (which LM-cut cannot handle) and lets each conjunct stay its own small
    disjunction (one goal action per conjunct, not the product of all of them).
    ``with_costs=False`` leaves out the walking times and the metric (for pyperplan).
    """
    import unified_planning.shortcuts as up

    complex_goals = [g for g in goals if goal_actions and not is_literal_conjunction(g)]
    flags = tuple(up.Fluent(f"goal-{k}") for k in range(len(complex_goals)))
    problem = domain.new_problem(name, flags, with_costs)
    types = domain.types
    objects = _objects(task, types)
    for obj in objects.values():
        problem.add_object(obj)
    fluents = domain.fluents
    for fact in facts:
        problem.set_initial_value(fluents[fact.predicate](*(objects[a] for a in fact.args)), True)
    if with_costs:
        _set_walks(problem, task, fluents["nav-cost"], objects)
    for goal in goals:
        if goal not in complex_goals:
            problem.add_goal(to_fnode(goal, fluents, objects))
    added = []
    for k, (goal, flag) in enumerate(zip(complex_goals, flags, strict=True)):
        action = up.InstantaneousAction(f"{GOAL_ACTION_PREFIX}{k}")
        action.add_precondition(to_fnode(goal, fluents, objects))
        action.add_effect(flag, True)
        problem.add_action(action)
        problem.add_goal(flag)
        added.append(action)
    if added and with_costs:
        costs = dict(problem.quality_metrics[0].costs)
        costs.update({action: up.Int(0) for action in added})
        problem.clear_quality_metrics()
        problem.add_quality_metric(up.MinimizeActionCosts(costs))
    return problem


def _set_walks(
    problem: Problem, task: CompiledTask, nav_cost: Fluent, objects: dict[str, Object]
) -> None:
    from unified_planning.shortcuts import Int

    for (a, b), steps in task.nav.cost.items():
        problem.set_initial_value(nav_cost(objects[a], objects[b]), Int(steps))
    for b in task.furniture:
        # Walking to where one stands is a turn on the spot (never useful, but defined).
        problem.set_initial_value(nav_cost(objects[b], objects[b]), Int(walk_steps(0.0)))


def _objects(task: CompiledTask, types: dict[str, Type]) -> dict[str, Object]:
    from unified_planning.model import Object

    out: dict[str, Object] = {}
    for agent_id in AGENTS:
        out[agent_id] = Object(agent_id, types["agent"])
        out[start_name(agent_id)] = Object(start_name(agent_id), types["start"])
    for fid in task.furniture:
        out[fid] = Object(fid, types["furniture"])
    for oid in task.items:
        out[oid] = Object(oid, types["item"])
    return out


def to_fnode(f: Formula, fluents: dict[str, Fluent], objects: dict[str, Object]) -> FNode:
    """A formula as a unified-planning boolean expression."""
    import unified_planning.shortcuts as up

    if isinstance(f, Atom):
        return fluents[f.predicate](*(objects[a] for a in f.args))
    if isinstance(f, Not):
        return up.Not(to_fnode(f.arg, fluents, objects))
    parts = [to_fnode(p, fluents, objects) for p in f.args]
    if isinstance(f, FAnd):
        return up.And(*parts) if parts else up.TRUE()
    return up.Or(*parts) if parts else up.FALSE()
