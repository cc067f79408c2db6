"""Geometry of a house: walking paths through door points, and where a walker is.

Rooms are convex (rectangles), so inside one room the path is the straight line; between
rooms it goes through door points. Door-to-door distances are computed once per scene
(networkx Dijkstra over the door graph), so a path query costs one small minimum over the
doors of the two rooms.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from functools import cached_property

import networkx as nx

from cpartnr.scene.models import Scene

Point = tuple[float, float]


def distance(a: Point, b: Point) -> float:
    """Euclidean distance in metres."""
    return math.hypot(a[0] - b[0], a[1] - b[1])


@dataclass(frozen=True)
class WalkPath:
    """A walk: waypoints, the room each leg lies in, and cumulative lengths.

    ``points[0]`` is the start and ``points[-1]`` the goal; leg ``i`` goes from
    ``points[i]`` to ``points[i + 1]`` inside ``rooms[i]``.
    """

    points: tuple[Point, ...]
    rooms: tuple[str, ...]
    cumulative: tuple[float, ...]

    @property
    def length(self) -> float:
        """Total length in metres."""
        return self.cumulative[-1]

    @cached_property
    def room_changes(self) -> tuple[int, ...]:
        """The inner waypoints (door points) where the walker enters another room, in order."""
        rooms = self.rooms
        return tuple(i for i in range(1, len(self.points) - 1) if rooms[i] != rooms[i - 1])

    def _leg(self, walked: float) -> int:
        for i in range(len(self.points) - 1):
            if walked <= self.cumulative[i + 1]:
                return i
        return max(len(self.points) - 2, 0)

    def point_at(self, walked: float) -> Point:
        """The point reached after walking ``walked`` metres (clamped to the path)."""
        if walked <= 0 or len(self.points) == 1:
            return self.points[0]
        if walked >= self.length:
            return self.points[-1]
        i = self._leg(walked)
        leg = self.cumulative[i + 1] - self.cumulative[i]
        t = 0.0 if leg == 0 else (walked - self.cumulative[i]) / leg
        (x0, y0), (x1, y1) = self.points[i], self.points[i + 1]
        return (x0 + t * (x1 - x0), y0 + t * (y1 - y0))

    def room_at(self, walked: float) -> str:
        """The room the walker is in after ``walked`` metres.

        On a door point between two legs the walker still counts as in the room it came
        from; at the very end it is in the goal's room.
        """
        if walked >= self.length:
            return self.rooms[-1]
        if walked <= 0:
            return self.rooms[0]
        return self.rooms[self._leg(walked)]


class Geometry:
    """Distances and paths of one scene; build once per scene and share."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        self._doors: list[Point] = [(d.x, d.y) for d in scene.doors]
        self._doors_of_room: dict[str, list[int]] = {r.id: [] for r in scene.rooms}
        for i, d in enumerate(scene.doors):
            for rid in d.rooms:
                self._doors_of_room[rid].append(i)
        self._door_rooms: list[tuple[str, str]] = [d.rooms for d in scene.doors]
        self._dist, self._next = self._door_distances()

    @cached_property
    def door_graph(self) -> nx.Graph:
        """Doors as nodes; an edge joins two doors of one room, weighted by distance."""
        g = nx.Graph()
        g.add_nodes_from(range(len(self._doors)))
        for room, doors in self._doors_of_room.items():
            for i, a in enumerate(doors):
                for b in doors[i + 1 :]:
                    w = distance(self._doors[a], self._doors[b])
                    prev = g.get_edge_data(a, b)
                    if prev is None or w < prev["weight"]:
                        g.add_edge(a, b, weight=w, room=room)
        return g

    def _door_distances(self) -> tuple[list[list[float]], list[list[int]]]:
        n = len(self._doors)
        dist = [[math.inf] * n for _ in range(n)]
        nxt = [[-1] * n for _ in range(n)]
        paths = dict(nx.all_pairs_dijkstra_path(self.door_graph, weight="weight"))
        lengths = dict(nx.all_pairs_dijkstra_path_length(self.door_graph, weight="weight"))
        for a in range(n):
            for b, length in lengths[a].items():
                dist[a][b] = length
                path = paths[a][b]
                nxt[a][b] = path[1] if len(path) > 1 else b
        return dist, nxt

    def room_of(self, point: Point) -> str:
        """The room containing the point (boundary included; the first room in file order wins).

        Raises:
            ValueError: if the point lies in no room.
        """
        for room in self.scene.rooms:
            if room.contains(*point):
                return room.id
        raise ValueError(f"point {point} lies in no room of {self.scene.scene_id}")

    def _best_doors(self, a_room: str, a: Point, b_room: str, b: Point) -> tuple[float, int, int]:
        best = (math.inf, -1, -1)
        for da in self._doors_of_room[a_room]:
            to_da = distance(a, self._doors[da])
            for db in self._doors_of_room[b_room]:
                total = to_da + self._dist[da][db] + distance(self._doors[db], b)
                if total < best[0]:
                    best = (total, da, db)
        return best

    def path_length(
        self, a: Point, b: Point, a_room: str | None = None, b_room: str | None = None
    ) -> float:
        """Length in metres of the shortest walk from ``a`` to ``b``."""
        ra = a_room or self.room_of(a)
        rb = b_room or self.room_of(b)
        if ra == rb:
            return distance(a, b)
        return self._best_doors(ra, a, rb, b)[0]

    def path(
        self, a: Point, b: Point, a_room: str | None = None, b_room: str | None = None
    ) -> WalkPath:
        """The shortest walk from ``a`` to ``b`` as waypoints with the room of each leg."""
        ra = a_room or self.room_of(a)
        rb = b_room or self.room_of(b)
        if ra == rb:
            return _make_path([a, b], [ra])
        _, da, db = self._best_doors(ra, a, rb, b)
        doors = [da]
        while doors[-1] != db:
            doors.append(self._next[doors[-1]][db])
        points: list[Point] = [a] + [self._doors[d] for d in doors] + [b]
        rooms = [ra]
        for prev, cur in itertools.pairwise(doors):
            rooms.append(_shared_room(self._door_rooms[prev], self._door_rooms[cur], rooms[-1]))
        rooms.append(rb)
        return _make_path(points, rooms)


def _shared_room(a: tuple[str, str], b: tuple[str, str], current: str) -> str:
    """The room two consecutive doors share, leaving ``current``."""
    common = [r for r in a if r in b]
    others = [r for r in common if r != current]
    return (others or common)[0]


def _make_path(points: list[Point], rooms: list[str]) -> WalkPath:
    cumulative = [0.0]
    for p, q in itertools.pairwise(points):
        cumulative.append(cumulative[-1] + distance(p, q))
    return WalkPath(tuple(points), tuple(rooms), tuple(cumulative))
