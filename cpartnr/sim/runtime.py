"""The true state of a running episode: the world, where each agent stands, what it holds.

:class:`WorldState` (from ``cpartnr.tasks.state``) is what the evaluator reads; the
:class:`Runtime` adds the agents' bodies, their world graphs and the SimPy clock. A walking
agent's position and room are defined at every instant (the channel needs them): it turns
for ``TURN_STEPS`` steps, then moves along its path at 1/12 m per step (the walk rule of
:mod:`cpartnr.rules`, docs/semantics.md).

Per-scene work (furniture points, paths between points) lives in :class:`SceneGeometry`,
a :class:`~cpartnr.scene.geometry.Geometry` that memoises paths: build it once per scene
and hand it to every episode of that scene.
"""

from __future__ import annotations

from collections.abc import Callable, Sized
from dataclasses import dataclass, field

import simpy

from cpartnr.rules import STEPS_PER_METRE, TURN_STEPS, walk_steps
from cpartnr.scene.geometry import Geometry, Point, WalkPath, distance
from cpartnr.scene.models import Scene
from cpartnr.scene.worldgraph import WorldGraph
from cpartnr.sim.config import SimConfig
from cpartnr.sim.events import EventLog, NullEventLog
from cpartnr.tasks.models import Episode
from cpartnr.tasks.state import WorldState

_PATH_CACHE_LIMIT = 50_000


class SceneGeometry(Geometry):
    """A :class:`Geometry` that memoises paths and knows furniture points and room centres.

    Share one instance across all episodes of a scene: agents mostly walk between the
    same points (furniture, room centres), so most paths are computed once per scene.
    """

    def __init__(self, scene: Scene) -> None:
        super().__init__(scene)
        self.furniture_point: dict[str, Point] = {f.id: (f.x, f.y) for f in scene.all_furniture}
        self.furniture_room: dict[str, str] = {f.id: f.room for f in scene.all_furniture}
        self.room_centre: dict[str, Point] = {r.id: r.centre for r in scene.rooms}
        self.placed_point: dict[str, Point] = {
            f.id: (f.x, f.y) for f in scene.all_furniture if not f.is_floor
        }
        """The points of the furniture that is not a floor (floors have no position)."""
        self._paths: dict[tuple[Point, str, Point, str], WalkPath] = {}
        self._views: dict[tuple[Point, str, float], frozenset[str]] = {}
        self._tours: dict[tuple[Point, str, tuple[str, ...]], int] = {}
        self._rooms: dict[Point, str] = {}

    def room_of(self, point: Point) -> str:
        """The room containing the point (memoised: agents start at the same few points)."""
        found = self._rooms.get(point)
        if found is None:
            if len(self._rooms) >= _PATH_CACHE_LIMIT:
                self._rooms.clear()
            found = super().room_of(point)
            self._rooms[point] = found
        return found

    def path(
        self, a: Point, b: Point, a_room: str | None = None, b_room: str | None = None
    ) -> WalkPath:
        """The shortest walk from ``a`` to ``b`` (memoised per pair of points and rooms)."""
        ra = a_room or self.room_of(a)
        rb = b_room or self.room_of(b)
        key = (a, ra, b, rb)
        found = self._paths.get(key)
        if found is None:
            if len(self._paths) >= _PATH_CACHE_LIMIT:
                # Interrupted walks leave odd start points; keep the cache bounded.
                self._paths.clear()
            found = super().path(a, b, ra, rb)
            self._paths[key] = found
        return found

    def tour_steps(self, point: Point, room: str, furniture: tuple[str, ...]) -> int:
        """Steps of the walks from ``point`` in ``room`` to each furniture in turn (Explore's plan).

        Memoised: Explore starts from the same few points toward the same tours.
        """
        key = (point, room, furniture)
        found = self._tours.get(key)
        if found is None:
            if len(self._tours) >= _PATH_CACHE_LIMIT:
                self._tours.clear()
            found = 0
            for f in furniture:
                to, to_room = self.furniture_point[f], self.furniture_room[f]
                found += walk_steps(self.path(point, to, room, to_room).length)
                point, room = to, to_room
            self._tours[key] = found
        return found

    def furniture_in_view(self, point: Point, room: str, radius: float) -> frozenset[str]:
        """The furniture of ``room`` within ``radius`` of ``point``.

        Memoised: agents look from the same few points (furniture, doors) again and again.
        """
        key = (point, room, radius)
        found = self._views.get(key)
        if found is None:
            if len(self._views) >= _PATH_CACHE_LIMIT:
                self._views.clear()
            found = frozenset(
                f
                for f in self.scene.furniture_of_room[room]
                if distance(point, self.furniture_point[f]) <= radius
            )
            self._views[key] = found
        return found


def scene_geometry(scene: Scene, geometry: Geometry | None) -> SceneGeometry:
    """The given geometry if it already is a :class:`SceneGeometry`, else a new one."""
    if isinstance(geometry, SceneGeometry) and geometry.scene is scene:
        return geometry
    return SceneGeometry(scene)


@dataclass
class Body:
    """Where one agent is: a point and a room, or a walk in progress.

    While walking, ``walk`` is the path and ``move_start`` the instant the agent starts
    moving along it (after turning); :meth:`position_at` and :meth:`room_at` give its
    place at any instant.
    """

    agent_id: str
    position: Point
    room: str
    walk: WalkPath | None = None
    move_start: float = 0.0

    def walked(self, now: float) -> float:
        """Metres walked along the current path by ``now`` (0 when standing)."""
        if self.walk is None:
            return 0.0
        metres = (now - self.move_start) / STEPS_PER_METRE
        return min(max(metres, 0.0), self.walk.length)

    def position_at(self, now: float) -> Point:
        """The agent's point at ``now``."""
        if self.walk is None:
            return self.position
        return self.walk.point_at(self.walked(now))

    def room_at(self, now: float) -> str:
        """The agent's true room at ``now``."""
        if self.walk is None:
            return self.room
        return self.walk.room_at(self.walked(now))

    def start_walk(self, path: WalkPath, now: float) -> None:
        """Begin a walk at ``now``: turning first, then moving."""
        self.walk = path
        self.move_start = now + TURN_STEPS

    def stop_walk(self, now: float, arrived: bool) -> None:
        """End the walk: at its goal if ``arrived``, else wherever the agent is at ``now``."""
        path = self.walk
        if path is None:
            return
        if arrived:
            self.position, self.room = path.points[-1], path.rooms[-1]
        else:
            walked = self.walked(now)
            self.position, self.room = path.point_at(walked), path.room_at(walked)
        self.walk = None


def keyframes(
    path: WalkPath, move_start: float, now: float
) -> tuple[list[float], list[Point], list[str]]:
    """A walk of ``path`` whose moving starts at ``move_start``, up to ``now``, as keyframes.

    The steps, points and rooms of: the start (standing), the end of turning, each corner
    reached before ``now``, then the place at ``now``; the body moves straight at its
    speed between two (the ``walk`` event, :meth:`Body.position_at` at every instant).
    """
    start, moved = move_start - TURN_STEPS, min(move_start, now)
    times, points, rooms = [start, moved], [path.points[0]] * 2, [path.rooms[0]] * 2
    cumulative = path.cumulative
    for i in range(1, len(path.points)):
        at = move_start + STEPS_PER_METRE * cumulative[i]
        if at >= now:
            break
        times.append(at)
        points.append(path.points[i])
        rooms.append(path.rooms[i - 1])  # a corner is reached at the end of its leg
    if times[-1] < now:
        walked = min(max((now - move_start) / STEPS_PER_METRE, 0.0), path.length)
        times.append(now)
        points.append(path.point_at(walked))
        rooms.append(path.room_at(walked))
    return times, points, rooms


ChangeHook = Callable[[str, tuple[str, ...]], None]


@dataclass
class Runtime:
    """Everything true about a running episode, shared by skills, perception and engine.

    Attributes:
        env: the SimPy clock (in sim steps).
        scene: the house.
        geo: its (shared) geometry.
        episode: the task.
        config: the episode's options.
        state: the true world state (what the evaluator reads).
        bodies: each agent's body.
        graphs: each agent's world graph (its belief).
        held: what each agent holds (None for an empty gripper).
        object_type: each object's type.
        on_change: called with the actor and the objects concerned after every change of
            ``state`` (the engine's evaluator update).
        probe: an optional observer called on every change and look (tests use it).
        version: counts the changes of ``state`` (a look repeated at the same instant,
            place and version sees nothing new and is skipped).
        last_look: per agent, (instant, point, room, version) of its last look.
        log: the episode's event log (the skills log their walks and phases in it).
        asking: the decision requests waiting at this instant (an agent that waits for its
            answer acts without a clock event first: Explore's quiet stops wait for it).
        voters: the channel's cache of the robot's furniture voters (see
            :func:`~cpartnr.sim.delivery.robot_estimated_room`).
    """

    env: simpy.Environment
    scene: Scene
    geo: SceneGeometry
    episode: Episode
    config: SimConfig
    state: WorldState
    bodies: dict[str, Body]
    graphs: dict[str, WorldGraph]
    held: dict[str, str | None]
    object_type: dict[str, str]
    on_change: ChangeHook = field(default=lambda actor, objects: None)
    probe: Callable[[str, Runtime, str], None] | None = None
    version: int = 0
    last_look: dict[str, tuple[float, Point, str, int]] = field(default_factory=dict)
    log: EventLog = field(default_factory=NullEventLog)
    asking: Sized = ()
    """The decisions the agents wait for at this instant (the engine's request list)."""
    voters: tuple[dict[str, str], int, tuple[tuple[Point, str | None], ...]] | None = None
    """The robot's graph's furniture as the room estimate's voters (built at the first send)."""

    @classmethod
    def create(
        cls,
        env: simpy.Environment,
        scene: Scene,
        geo: SceneGeometry,
        episode: Episode,
        config: SimConfig,
    ) -> Runtime:
        """The runtime at step 0: initial state, agents at their starts, empty graphs."""
        bodies: dict[str, Body] = {}
        graphs: dict[str, WorldGraph] = {}
        for agent_id, start in episode.agents.items():
            point = (start.x, start.y)
            bodies[agent_id] = Body(agent_id, point, geo.room_of(point))
            graphs[agent_id] = WorldGraph.from_scene(scene, agent_id)
        return cls(
            env=env,
            scene=scene,
            geo=geo,
            episode=episode,
            config=config,
            state=WorldState.initial(scene, episode, {a: b.room for a, b in bodies.items()}),
            bodies=bodies,
            graphs=graphs,
            held={agent_id: None for agent_id in bodies},
            object_type={o.id: o.type for o in episode.objects},
        )

    @property
    def now(self) -> int:
        """The current sim step."""
        return int(self.env.now)

    def position(self, agent_id: str) -> Point:
        """The agent's point now."""
        return self.bodies[agent_id].position_at(self.env.now)

    def room(self, agent_id: str) -> str:
        """The agent's true room now."""
        return self.bodies[agent_id].room_at(self.env.now)

    def object_point(self, obj: str) -> Point:
        """Where an object is now: its furniture's point, or its holder's position."""
        holder = self.state.holder.get(obj)
        if holder is not None:
            return self.position(holder)
        furniture = self.state.furniture[obj]
        assert furniture is not None, f"{obj} is neither placed nor held"
        return self.geo.furniture_point[furniture]

    def object_room(self, obj: str) -> str:
        """The true room of an object now (its holder's room while held)."""
        holder = self.state.holder.get(obj)
        if holder is not None:
            return self.room(holder)
        furniture = self.state.furniture[obj]
        assert furniture is not None
        return self.geo.furniture_room[furniture]

    def distance_to(self, agent_id: str, point: Point) -> float:
        """Euclidean metres from the agent to a point."""
        return distance(self.position(agent_id), point)

    def in_closed(self, obj: str) -> bool:
        """Whether the object is inside a closed articulated furniture."""
        if self.state.relation.get(obj) != "within":
            return False
        furniture = self.state.furniture[obj]
        assert furniture is not None
        return self.state.is_open.get(furniture, True) is False

    def changed(self, actor: str, objects: tuple[str, ...]) -> None:
        """Report a change of the true state: ``objects`` moved or changed (evaluator, probe)."""
        self.version += 1
        if objects:
            self.on_change(actor, objects)
        if self.probe is not None:
            self.probe("change", self, actor)

    def entered(self, agent_id: str, room: str) -> None:
        """An agent entered a room: what it holds is there now (``is_in_room`` re-checks)."""
        self.state.agent_room[agent_id] = room
        held = self.held[agent_id]
        if held is not None:
            self.on_change(agent_id, (held,))

    def notify(self, kind: str, agent_id: str) -> None:
        """Tell the probe (if any) about a non-state event such as a look."""
        if self.probe is not None:
            self.probe(kind, self, agent_id)
