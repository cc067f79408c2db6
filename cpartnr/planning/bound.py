"""A lower bound on an episode's ``sim_steps`` that no pair of agents can beat.

:func:`lower_bound` reads only the scene, the episode and the skill records; it runs no
planner, so its proof does not rest on a search being optimal, on the PDDL model, or on
the problem's small set of places. The argument (docs/semantics.md, "The oracle's lower
bound") uses only these rules of the simulator:

1. Walking: a walk of ``s`` steps moves an agent at most ``(s - 10) / 12`` m (10 steps of
   turning, then 1/12 m a step, along a path at least as long as the straight line), and
   every walk turns first; so getting ``d`` m closer to a point takes at least
   ``10 + 12 d`` steps (:func:`move_steps`). Nothing else moves an agent.
2. An object moves only while held: Pick needs the agent within ``REACH`` (2 m) of the
   object's furniture, Place within ``REACH`` of the target furniture; an in-place skill's
   effect happens at its start, and the skill then lasts its record's steps.
3. Object states change only by the human's state skills; Fill needs a faucet within
   ``REACH``, and so do Pour's filled source (unless an object is filled at the start)
   and Clean of a vessel.
4. ``sim_steps`` is the step at which both agents are Done: no earlier than the end of
   every action; an agent holds one object at a time; one agent does one thing at a time.
5. Success needs every proposition satisfied at some step.

From these, per proposition (:func:`_proposition`): the k-th smallest (``number`` k) of
its objects' earliest *finish* (the end of the action that satisfies it), 0 for an object
that satisfies it at the start. An object's earliest finish for a placement is the
quickest chain of carries from its furniture to a target: the first Pick no earlier than
the nearest agent can reach it, each carry a Pick plus a walk that must close the gap
between the two furniture points less the two reaches, the last Place's steps after it
(hand-overs on any furniture of the house are allowed, so the chain is a shortest path
over every furniture point). ``chain`` is the largest proposition finish.

And the work: every carry of an object is busy time of one agent, no matter who does it
(Pick, the carrying walk, Place); propositions on disjoint objects need disjoint
actions; the two agents' busy time is at most twice ``sim_steps``. ``work`` is half the
summed least busy time of a set of propositions with pairwise disjoint objects.

The bound is the larger of the two, rounded up. Temporal order adds at most one step per
edge (a child is satisfied strictly after its parent) and is not used; nor are
Open (a closed container's object), the faucet, or where a room is: leaving a rule out
only weakens the bound, it never makes it unsound.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from cpartnr.protocol.agent import HUMAN
from cpartnr.rules import FAUCET_TYPES, REACH, SKILLS
from cpartnr.rules.common import STEPS_PER_METRE, TURN_STEPS
from cpartnr.scene.geometry import Point, distance
from cpartnr.scene.models import Scene
from cpartnr.tasks.models import (
    AnyProposition,
    Episode,
    InRoom,
    Inside,
    NextTo,
    OnFloor,
    OnTop,
    StateProp,
)
from cpartnr.tasks.propositions import holds
from cpartnr.tasks.state import WorldState

PICK_STEPS = SKILLS["Pick"].steps
PLACE_STEPS = SKILLS["Place"].steps
STATE_STEPS = min(SKILLS[t].steps for t in ("Clean", "Fill", "Pour", "PowerOn", "PowerOff"))
PROOF = "relaxation"
"""How the bound is proven: a relaxation of the simulator's rules (module docs)."""


def move_steps(gap_m: float) -> float:
    """The fewest steps in which an agent can get ``gap_m`` metres closer to a point."""
    return 0.0 if gap_m <= 0 else TURN_STEPS + STEPS_PER_METRE * gap_m


@dataclass(frozen=True)
class LowerBound:
    """An episode's lower bound on ``sim_steps`` and its parts.

    Attributes:
        steps: the bound: ``max(chain, work)``.
        chain: the latest proposition's earliest finish.
        work: half the least busy time of both agents.
        proof: how it is proven (:data:`PROOF`).
    """

    steps: int
    chain: int
    work: int
    proof: str = PROOF

    @property
    def binding(self) -> str:
        """Which part gives the bound (``chain`` on a tie)."""
        return "chain" if self.chain >= self.work else "work"

    def to_json(self) -> dict[str, object]:
        """The result lines' ``lower_bound`` object."""
        return {
            "steps": self.steps,
            "chain": self.chain,
            "work": self.work,
            "binding": self.binding,
            "proof": self.proof,
        }


class Carries:
    """Least time and least busy time of carrying an object between furniture (all pairs).

    A carry from furniture ``a`` to ``b`` takes at least ``Pick + move(|ab| - 2 REACH)``
    steps from the Pick's start to the Place's start, and keeps its agent busy that long
    plus the Place. Both are shortest paths over every furniture point of the scene.
    """

    def __init__(self, scene: Scene) -> None:
        self.points: dict[str, Point] = {f.id: (f.x, f.y) for f in scene.all_furniture}
        self._time: dict[str, dict[str, float]] = {}
        self._busy: dict[str, dict[str, float]] = {}

    def _leg(self, a: str, b: str) -> float:
        return PICK_STEPS + move_steps(distance(self.points[a], self.points[b]) - 2 * REACH)

    def _paths(self, source: str, extra: float) -> dict[str, float]:
        best = {source: 0.0}
        queue = [(0.0, source)]
        done: set[str] = set()
        while queue:
            d, node = heapq.heappop(queue)
            if node in done:
                continue
            done.add(node)
            for nxt in self.points:
                if nxt in done:
                    continue
                w = d + self._leg(node, nxt) + extra
                if w < best.get(nxt, math.inf):
                    best[nxt] = w
                    heapq.heappush(queue, (w, nxt))
        return best

    def time(self, a: str, b: str) -> float:
        """From the first Pick's start at ``a`` to the last Place's start at ``b``."""
        if a not in self._time:
            self._time[a] = self._paths(a, 0.0)
        return self._time[a].get(b, math.inf) if a != b else 0.0

    def busy(self, a: str, b: str) -> float:
        """The busy steps of the carries from ``a`` to ``b``, every Place included."""
        if a not in self._busy:
            self._busy[a] = self._paths(a, PLACE_STEPS)
        return self._busy[a].get(b, math.inf) if a != b else 0.0


def lower_bound(scene: Scene, episode: Episode, carries: Carries | None = None) -> LowerBound:
    """The episode's lower bound on ``sim_steps`` (see the module docs).

    ``carries``: the scene's carry table, if one is at hand (one per scene serves all its
    episodes).
    """
    table = carries or Carries(scene)
    ctx = _Context(scene, episode, table)
    finishes: list[float] = []
    works: list[tuple[float, frozenset[str]]] = []
    actions: list[tuple[float, frozenset[str]]] = []
    for prop in episode.evaluation.propositions:
        finish, work, acts = _proposition(ctx, prop)
        finishes.append(finish)
        if work is not None:
            works.append((work, _handles(prop)))
            actions.append((acts, _handles(prop)))
    chain = max(finishes, default=0.0)
    busy, objects = _disjoint_sum(works)
    # An agent may also first carry an object the other placed on its way: no earlier
    # than that object's first Pick ended.
    firsts = [ctx.first_pick(agent, objects) for agent in sorted(ctx.starts)]
    starts = [min(r, min(firsts) + PICK_STEPS) for r in firsts]
    tour = _tour_walk(ctx, _forced_sites(ctx)) + _disjoint_sum(actions)[0]
    chain_steps = _steps(chain)
    work_steps = _steps(max(_share(busy, starts), tour / 2))
    return LowerBound(max(chain_steps, work_steps), chain_steps, work_steps)


def _forced_sites(ctx: _Context) -> set[str]:
    """Furniture some agent must stand within ``REACH`` of, whatever the plan.

    The first Pick of an object every satisfying set needs (a proposition that needs all
    its objects, some of which do not satisfy it at the start) is at its furniture; the
    last Place of such an object for a placement on a single receptacle is at it.
    """
    sites: set[str] = set()
    for prop in ctx.episode.evaluation.propositions:
        if isinstance(prop, StateProp | NextTo):
            continue
        handles = list(dict.fromkeys(prop.args.object_handles))
        if prop.args.number < len(handles):
            continue  # a choice of objects: none is forced
        moved = [h for h in handles if not ctx.satisfied(prop, h, "object_handles")]
        for obj in moved:
            source = ctx.furniture.get(obj)
            if source is not None:
                sites.add(source)
        targets = prop.args.receptacle_handles if isinstance(prop, OnTop | Inside) else []
        if moved and len(set(targets)) == 1 and targets[0] in ctx.carries.points:
            sites.add(targets[0])
    return sites


def _tour_walk(ctx: _Context, sites: set[str]) -> float:
    """The least walking of both agents that visits every site (a spanning-tree bound).

    Each agent's visits in order form a path from its start; their union spans the sites
    and the starts, and a walk between standing within ``REACH`` of ``u`` and of ``v``
    takes at least ``move(|uv| - 2 REACH)`` steps (one from a start: ``move(d - REACH)``).
    So the walking is at least a minimum spanning tree over the sites and one root (the
    two starts), built here with Prim's algorithm.
    """
    points = [ctx.carries.points[s] for s in sorted(sites)]
    if not points:
        return 0.0
    starts = list(ctx.starts.values())
    best = [min(move_steps(distance(s, p) - REACH) for s in starts) for p in points]
    left = set(range(len(points)))
    total = 0.0
    while left:
        i = min(left, key=lambda k: best[k])
        left.remove(i)
        total += best[i]
        for k in left:
            best[k] = min(best[k], move_steps(distance(points[i], points[k]) - 2 * REACH))
    return total


def _share(busy: float, starts: Sequence[float]) -> float:
    """The least ``t`` with ``sum(max(0, t - s) for s in starts) >= busy``.

    Agent ``a`` carries nothing before ``starts[a]`` (its earliest Pick of an object where
    it lies at the start, or the end of the other's first Pick, whichever comes first), so
    its busy time is at most ``t - starts[a]``; both together must reach ``busy``.
    """
    if busy <= 0:
        return 0.0
    finite = sorted(s for s in starts if math.isfinite(s))
    for n in range(len(finite), 0, -1):
        t = (busy + sum(finite[:n])) / n
        if t >= finite[n - 1]:
            return t
    return math.inf if not finite else busy + finite[0]


def _steps(value: float) -> int:
    """A bound in steps: the ceiling (steps are whole), tolerant of float noise."""
    if not math.isfinite(value):
        return 0
    return max(0, math.ceil(value - 1e-9))


@dataclass
class _Context:
    scene: Scene
    episode: Episode
    carries: Carries

    def __post_init__(self) -> None:
        self.world = WorldState.initial(self.scene, self.episode)
        self.furniture = {o.id: o.furniture for o in self.episode.objects}
        self.starts: dict[str, Point] = {a: (p.x, p.y) for a, p in self.episode.agents.items()}
        self.floors = [f.id for f in self.scene.all_furniture if f.is_floor]

    def point(self, obj: str) -> Point | None:
        furniture = self.furniture.get(obj)
        return None if furniture is None else self.carries.points.get(furniture)

    def reach(self, obj: str) -> float:
        """The earliest step any agent can start to Pick the object."""
        point = self.point(obj)
        if point is None:
            return math.inf
        return min(move_steps(distance(s, point) - REACH) for s in self.starts.values())

    def first_pick(self, agent: str, objects: Iterable[str]) -> float:
        """The earliest step ``agent`` can start to Pick any of the objects."""
        start = self.starts[agent]
        points = [p for p in (self.point(o) for o in objects) if p is not None]
        return min((move_steps(distance(start, p) - REACH) for p in points), default=math.inf)

    def at_faucet(self) -> float:
        """The earliest step the human can stand within ``REACH`` of a faucet."""
        human = self.starts.get(HUMAN)
        faucets = [(f.x, f.y) for f in self.scene.all_furniture if f.has_faucet]
        if human is None or not faucets:
            return math.inf
        return min(move_steps(distance(human, p) - REACH) for p in faucets)

    def needs_faucet(self, prop: StateProp, obj: str) -> bool:
        """Whether every way to make the state true has the human at a faucet.

        Fill needs one; Pour needs a filled held object, filled at one before unless some
        object is filled at the start; Clean of a vessel needs one. Other states (and
        emptying, powering) need none.
        """
        if prop.function == "is_filled":
            return not any(o.states.get("is_filled") for o in self.episode.objects)
        kind = next((o.type for o in self.episode.objects if o.id == obj), None)
        return prop.function == "is_clean" and kind in FAUCET_TYPES

    def satisfied(self, prop: AnyProposition, handle: str, field: str) -> bool:
        """Whether the proposition with only ``handle`` (number 1) holds at the start."""
        args = prop.args.model_copy(update={field: [handle], "number": 1})
        return holds(prop.model_copy(update={"args": args}), self.world)


def _proposition(ctx: _Context, prop: AnyProposition) -> tuple[float, float | None, float]:
    """(earliest finish, least busy time, least steps of its in-place actions).

    The busy time is None when it is not counted in the work; the in-place actions are
    its Picks and Places, no walking.
    """
    number = prop.args.number
    if isinstance(prop, NextTo):
        handles, field = prop.args.entity_handles_a, "entity_handles_a"
    else:
        handles, field = prop.args.object_handles, "object_handles"
    per: list[tuple[float, float]] = []
    for handle in dict.fromkeys(handles):
        if ctx.satisfied(prop, handle, field):
            per.append((0.0, 0.0))
        else:
            per.append(_object(ctx, prop, handle))
    if len(per) < number:
        return 0.0, None, 0.0  # cannot hold at all: the planner says so, not the bound
    finish = sorted(f for f, _ in per)[number - 1]
    if isinstance(prop, StateProp):
        return finish, None, 0.0  # one Pour may serve two state propositions
    moved = max(0, number - sum(1 for f, _ in per if f == 0.0))
    per_object = PICK_STEPS if isinstance(prop, InRoom) else PICK_STEPS + PLACE_STEPS
    return finish, sum(sorted(w for _, w in per)[:number]), moved * per_object


def _object(ctx: _Context, prop: AnyProposition, obj: str) -> tuple[float, float]:
    """One object's (earliest finish, least busy time) for the proposition."""
    if isinstance(prop, OnTop | Inside | OnFloor):
        targets = prop.args.receptacle_handles if not isinstance(prop, OnFloor) else ctx.floors
        source = ctx.furniture.get(obj)
        if source is None:
            return math.inf, math.inf
        time = min((ctx.carries.time(source, t) for t in targets), default=math.inf)
        busy = min((ctx.carries.busy(source, t) for t in targets), default=math.inf)
        return ctx.reach(obj) + time + PLACE_STEPS, busy
    if isinstance(prop, InRoom):
        # Picked (its holder may stand in the room), then carried in or placed: a Pick
        # comes first, and its agent is busy until it ends.
        return ctx.reach(obj) + PICK_STEPS, PICK_STEPS
    if isinstance(prop, NextTo):
        # One of the pair is picked and placed by the other.
        partners = [obj, *prop.args.entity_handles_b]
        first = min(ctx.reach(o) for o in partners)
        return first + PICK_STEPS + PLACE_STEPS, PICK_STEPS + PLACE_STEPS
    # A state: the human's skill. Where the human meets the object is not bounded here
    # (a Pick moves an object up to 2 m at once, a Place as much), only a faucet's walk.
    assert isinstance(prop, StateProp)
    start = ctx.at_faucet() if ctx.needs_faucet(prop, obj) else 0.0
    return start + STATE_STEPS, STATE_STEPS


def _handles(prop: AnyProposition) -> frozenset[str]:
    if isinstance(prop, NextTo):
        return frozenset(prop.args.entity_handles_a) | frozenset(prop.args.entity_handles_b)
    return frozenset(prop.args.object_handles)


def _disjoint_sum(
    works: Sequence[tuple[float, frozenset[str]]],
) -> tuple[float, frozenset[str]]:
    """The summed work of propositions with pairwise disjoint objects, largest first.

    Also the objects of the chosen propositions that have work.
    """
    used: set[str] = set()
    working: set[str] = set()
    total = 0.0
    for work, handles in sorted(works, key=lambda w: -w[0]):
        if not math.isfinite(work) or handles & used:
            continue
        used |= handles
        total += work
        if work > 0:
            working |= handles
    return total, frozenset(working)


def bounds_of(pairs: Iterable[tuple[Scene, Episode]]) -> dict[str, LowerBound]:
    """Episode id -> its lower bound, one carry table per scene."""
    tables: dict[str, Carries] = {}
    out: dict[str, LowerBound] = {}
    for scene, episode in pairs:
        table = tables.setdefault(scene.scene_id, Carries(scene))
        out[episode.episode_id] = lower_bound(scene, episode, table)
    return out
