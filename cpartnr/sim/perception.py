"""What an agent sees, and how it changes its world graph.

The rules of docs/semantics.md, "Partial observability".

An agent sees the objects in its own room, within ``view_radius`` of it, and not inside a
closed articulated furniture, plus what it holds, plus what an agent it can see holds.
What it sees replaces what it believed about those objects; an object out of view stays
where it was last seen, as the original's merge replaces only the edges of the objects in
view (O world_model/graph.py:307-347). An object seen for the first time enters with its
true states, as the original's new node is the ground truth's copy (O graph.py:316-327);
after that, states reach a graph only through :func:`record_state`, called by the agent's
own successful actions. With ``robot_sees_human`` the robot's graph receives everything
the human sees and the states the human's actions set.

No agent looks at step 0: the original updates its graphs only in ``env.step`` (O
agent/env/environment_interface.py:745-765), and its first planner call comes before any
step (O evaluation/evaluation_runner.py:596-617), so every first decision sees
``No objects found yet``. Here an agent's first look is the first one after step 0: a room
entered on the way, an Explore stop, or the decision after its first action that took a
step (a call failure takes none, so the decision after it sees nothing either).
``look_at_start`` restores a look before the first decision.

Looking costs a pass over the episode's objects (a dozen or so), no geometry beyond one
distance per object of the room.
"""

from __future__ import annotations

from cpartnr.protocol.agent import HUMAN, ROBOT
from cpartnr.scene.geometry import Point, distance
from cpartnr.scene.worldgraph import ObjectBelief, WorldGraph
from cpartnr.sim.runtime import Runtime

Sighting = tuple[str | None, str | None, str | None]
"""(furniture, relation, holder) of a seen object: a placement or a holder."""


def _listeners(rt: Runtime, agent_id: str) -> tuple[WorldGraph, ...]:
    """The graphs an agent's perception and action results reach."""
    own = rt.graphs[agent_id]
    if agent_id == HUMAN and rt.config.perception.robot_sees_human and ROBOT in rt.graphs:
        return (own, rt.graphs[ROBOT])
    return (own,)


def visible_objects(rt: Runtime, agent_id: str, point: Point, room: str) -> dict[str, Sighting]:
    """Every object the agent sees from ``point`` in ``room`` now, with where it is."""
    return _visible(rt, agent_id, point, room, _view(rt, point, room), rt.env.now)


def _view(rt: Runtime, point: Point, room: str) -> frozenset[str]:
    return rt.geo.furniture_in_view(point, room, rt.config.perception.view_radius)


def _visible(
    rt: Runtime, agent_id: str, point: Point, room: str, view: frozenset[str], now: float
) -> dict[str, Sighting]:
    st = rt.state
    is_open = st.is_open
    relation_of = st.relation
    seen: dict[str, Sighting] = {}
    for obj, furniture in st.furniture.items():
        if furniture is None:
            holder = st.holder[obj]
            assert holder is not None
            if holder == agent_id or _sees_agent(rt, holder, point, room, now):
                seen[obj] = (None, None, holder)
            continue
        if furniture not in view:
            continue
        relation = relation_of[obj]
        if relation == "within" and is_open.get(furniture) is False:
            continue
        seen[obj] = (furniture, relation, None)
    return seen


def _sees_agent(rt: Runtime, other: str, point: Point, room: str, now: float) -> bool:
    body = rt.bodies[other]
    if body.room_at(now) != room:
        return False
    return distance(point, body.position_at(now)) <= rt.config.perception.view_radius


def _apply(rt: Runtime, graph: WorldGraph, seen: dict[str, Sighting], step: int) -> None:
    objects = graph.objects
    for obj, (furniture, relation, holder) in seen.items():
        belief = objects.get(obj)
        if belief is None:
            states = dict(rt.state.states[obj])
            objects[obj] = ObjectBelief(
                rt.object_type[obj], furniture, relation, holder, False, states, step
            )
            continue
        belief.furniture, belief.relation, belief.held_by = furniture, relation, holder
        belief.unknown = False
        belief.last_seen = step


def look(
    rt: Runtime,
    agent_id: str,
    point: Point | None = None,
    room: str | None = None,
    now: float | None = None,
) -> None:
    """The agent looks around from ``point`` in ``room`` (default: where it stands now).

    Never at step 0 unless ``look_at_start`` (see the module's docstring). ``now`` is the
    instant of the look (default: the clock's); Explore passes the instant of a stop it
    reached between two clock events (:func:`~cpartnr.sim.skills_move.explore`).
    """
    if now is None:
        now = rt.env.now
    config = rt.config.perception
    if now == 0 and not config.look_at_start:
        return
    if point is None or room is None:
        body = rt.bodies[agent_id]
        point, room = body.position_at(now), body.room_at(now)
    key = (now, point, room, rt.version)
    last_look = rt.last_look
    if last_look.get(agent_id) == key:
        # Explore's last stop and the decision after it look from one place at one instant.
        return
    last_look[agent_id] = key
    seen = _visible(
        rt, agent_id, point, room, rt.geo.furniture_in_view(point, room, config.view_radius), now
    )
    step = int(now)
    graphs = rt.graphs
    _apply(rt, graphs[agent_id], seen, step)
    if agent_id == HUMAN and config.robot_sees_human and ROBOT in graphs:
        _apply(rt, graphs[ROBOT], seen, step)
    if rt.probe is not None:
        rt.probe("look", rt, agent_id)


def record_state(rt: Runtime, agent_id: str, obj: str, state: str, value: bool) -> None:
    """An agent's own successful action set an object's state: it now knows it."""
    for graph in _listeners(rt, agent_id):
        belief = graph.objects.get(obj)
        if belief is None:
            belief = ObjectBelief(rt.object_type[obj], unknown=True, last_seen=rt.now)
            graph.objects[obj] = belief
        belief.states[state] = value


def reveal_all(rt: Runtime) -> None:
    """Full observability (the oracle's view): every graph starts with every object."""
    st = rt.state
    for graph in rt.graphs.values():
        for obj, otype in rt.object_type.items():
            graph.objects[obj] = ObjectBelief(
                otype, st.furniture[obj], st.relation[obj], st.holder[obj], False,
                dict(st.states[obj]), 0,
            )  # fmt: skip
