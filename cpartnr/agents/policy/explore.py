"""Where an agent believes it stands, and which room or container to search next.

An agent knows the house (rooms, furniture, doors) from the start, so it can measure
walking distances; it does not know its exact position, only the room it stands in and
the end points of its own successful moves. Rooms are explored nearest first and never
twice; when every room is explored, closed containers are opened, nearest first.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from weakref import WeakKeyDictionary

from cpartnr.scene.geometry import Geometry, Point
from cpartnr.scene.models import Scene
from cpartnr.scene.worldgraph import WorldGraph

_ROOM_ORDERS: WeakKeyDictionary[Geometry, dict[tuple[Point, str], tuple[str, ...]]] = (
    WeakKeyDictionary()
)
"""Per scene geometry: the rooms nearest first from a place (see :meth:`Explorer.next_room`)."""


@dataclass
class Explorer:
    """One agent's position estimate and its search memory for one episode."""

    scene: Scene
    geometry: Geometry
    here: Point = (0.0, 0.0)
    here_room: str = ""
    explored: set[str] = field(default_factory=set)
    opened: set[str] = field(default_factory=set)
    _dist: dict[tuple[Point, str, Point, str], float] = field(default_factory=dict)

    def point_of(self, name: str, world: WorldGraph) -> tuple[Point, str] | None:
        """The point and room of a room, a furniture, or an object (its believed furniture)."""
        places = self.scene.places
        found = places.get(name)
        if found is not None:
            return found
        belief = world.objects.get(name)
        if belief is not None and belief.furniture is not None:
            return self.point_of(belief.furniture, world)
        return None

    def set_room(self, room: str) -> None:
        """The agent sees which room it is in; a different room resets the estimate."""
        if room and room != self.here_room:
            self.here_room = room
            self.here = self.scene.room_by_id[room].centre

    def moved_to(self, name: str, world: WorldGraph) -> None:
        """A successful move ended at ``name`` (a room, furniture or object)."""
        found = self.point_of(name, world)
        if found is not None:
            self.here, self.here_room = found

    def distance_to(self, name: str, world: WorldGraph) -> float:
        """Walking distance from here to ``name`` (cached per episode; inf if unknown)."""
        found = self.point_of(name, world)
        if found is None:
            return float("inf")
        return self._length(self.here, self.here_room, *found)

    def _length(self, a: Point, a_room: str, b: Point, b_room: str) -> float:
        # Keyed by points, not names: an object's point changes when it is moved.
        key = (a, a_room, b, b_room)
        cached = self._dist.get(key)
        if cached is None:
            # ``path`` rather than ``path_length``: the engine's scene geometry memoises
            # paths across all episodes of a scene.
            cached = self.geometry.path(a, b, a_room, b_room).length
            self._dist[key] = cached
        return cached

    def nearest(self, names: list[str], world: WorldGraph) -> str | None:
        """The nearest of ``names`` (ties keep list order), None if the list is empty."""
        best: tuple[float, int, str] | None = None
        for k, name in enumerate(names):
            cand = (self.distance_to(name, world), k, name)
            if best is None or cand < best:
                best = cand
        return None if best is None else best[2]

    def nearest_from(self, origin: str | None, names: list[str], world: WorldGraph) -> str | None:
        """The one of ``names`` nearest to ``origin`` (a furniture or room; None: from here)."""
        start = None if origin is None else self.point_of(origin, world)
        if start is None:
            return self.nearest(names, world)
        best: tuple[float, int, str] | None = None
        for k, name in enumerate(names):
            found = self.point_of(name, world)
            if found is None:
                continue
            d = self._length(start[0], start[1], found[0], found[1])
            if best is None or (d, k, name) < best:
                best = (d, k, name)
        return None if best is None else best[2]

    def next_room(self, world: WorldGraph) -> str | None:
        """The nearest room not yet explored (None when all are).

        The rooms nearest first (ties in scene order) from a place are memoised per scene
        geometry: the first unexplored one of them is :meth:`nearest` of the unexplored.
        """
        geometry = self.geometry
        if geometry.scene is not self.scene:
            rooms = [r.id for r in self.scene.rooms if r.id not in self.explored]
            return self.nearest(rooms, world)
        orders = _ROOM_ORDERS.get(geometry)
        if orders is None:
            orders = _ROOM_ORDERS[geometry] = {}
        key = (self.here, self.here_room)
        order = orders.get(key)
        if order is None:
            if len(orders) >= 10_000:
                orders.clear()
            places = self.scene.places
            ranked = sorted(
                (self._length(self.here, self.here_room, *places[r.id]), k, r.id)
                for k, r in enumerate(self.scene.rooms)
            )
            order = orders[key] = tuple(name for _, _, name in ranked)
        explored = self.explored
        return next((name for name in order if name not in explored), None)

    def next_container(self, world: WorldGraph) -> str | None:
        """The nearest closed-looking container (articulated, takes ``within``) not yet opened."""
        cands = [
            f.id
            for f in self.scene.furniture
            if f.articulated and "within" in f.supports and f.id not in self.opened
        ]
        return self.nearest(cands, world)

    def room_centre_guess(self) -> str:
        """The most central room: a fair guess of where an unseen partner is."""
        rooms = self.scene.rooms
        best = min(
            rooms, key=lambda r: sum(self._length(r.centre, r.id, o.centre, o.id) for o in rooms)
        )
        return best.id
