"""The decision path's memos answer what the uncached computations answer."""

from __future__ import annotations

import itertools
import math
from functools import cache

import pytest
import simpy
from hypothesis import given, settings
from hypothesis import strategies as st

from cpartnr.agents.policy.explore import Explorer
from cpartnr.bench.workload import Workload
from cpartnr.rules import walk_steps
from cpartnr.scene.geometry import Geometry, Point
from cpartnr.scene.worldgraph import WorldGraph
from cpartnr.sim.config import SimConfig
from cpartnr.sim.delivery import robot_estimated_room
from cpartnr.sim.perception import reveal_all
from cpartnr.sim.runtime import Runtime
from cpartnr.sim.skills_move import _plan


@cache
def _workload() -> Workload:
    return Workload.load()


def test_tour_steps_and_next_room_match_their_plain_forms() -> None:
    workload = Workload.load()
    for scene_id, geo in list(workload.geometries.items())[:3]:
        scene = workload.scenes[scene_id]
        graph = WorldGraph.from_scene(scene, "agent_0")
        assert graph.furniture_room == WorldGraph.from_scene(scene, "agent_1").furniture_room
        starts = [(r.centre, r.id) for r in scene.rooms]
        for point, room in starts:
            for tour in graph.furniture_of_room.values():
                plain, here, here_room = 0, point, room
                for f in tour:
                    to, to_room = geo.furniture_point[f], geo.furniture_room[f]
                    plain += walk_steps(geo.path(here, to, here_room, to_room).length)
                    here, here_room = to, to_room
                assert (
                    geo.tour_steps(point, room, tour) == plain == geo.tour_steps(point, room, tour)
                )
            explorer = Explorer(scene, geo, point, room)
            for explored in ([], [r.id for r in scene.rooms[::2]], [r.id for r in scene.rooms]):
                explorer.explored = set(explored)
                left = [r.id for r in scene.rooms if r.id not in explorer.explored]
                assert explorer.next_room(graph) == explorer.nearest(left, graph)


def _plain_estimate(rt: Runtime, point: Point) -> str:
    """The room estimate as it was first written: every furniture sorted, floors skipped."""
    graph = rt.graphs["agent_0"]
    entities: list[tuple[Point, str | None]] = [
        ((f.x, f.y), graph.furniture_room[f.id])
        for f in rt.scene.all_furniture
        if f.id in graph.furniture_room and not f.is_floor
    ]
    for belief in graph.objects.values():
        if belief.held_by is not None:
            entities.append((rt.position(belief.held_by), None))
        elif belief.furniture is not None:
            entities.append((rt.geo.furniture_point[belief.furniture], None))
    nearest = sorted(entities, key=lambda e: math.hypot(e[0][0] - point[0], e[0][1] - point[1]))
    votes: dict[str, int] = {}
    for _, room in nearest[:5]:
        if room is not None:
            votes[room] = votes.get(room, 0) + 1
    return max(votes, key=lambda r: votes[r]) if votes else "unknown"


@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_room_estimate_and_room_of_match_their_plain_forms(data: st.DataObject) -> None:
    workload = _workload()
    episode = data.draw(st.sampled_from(workload.episodes[:30]))
    scene, geo = workload.scenes[episode.scene_id], workload.geometries[episode.scene_id]
    rt = Runtime.create(simpy.Environment(), scene, geo, episode, SimConfig())
    reveal_all(rt)  # the robot believes every object placed: objects take voters' places
    room = data.draw(st.sampled_from(scene.rooms))
    x = data.draw(st.floats(room.x, room.x + room.width))
    point = (x, data.draw(st.floats(room.y, room.y + room.depth)))
    assert robot_estimated_room(rt, "agent_1", point) == _plain_estimate(rt, point)
    assert robot_estimated_room(rt, "agent_1", point) == _plain_estimate(rt, point)  # cached
    assert geo.room_of(point) == Geometry(scene).room_of(point) == geo.room_of(point)
    with pytest.raises(ValueError, match="lies in no room"):
        geo.room_of((1e6, 1e6))
    with pytest.raises(ValueError, match="lies in no room"):
        geo.room_of((1e6, 1e6))  # a miss is never memoised


def test_walk_plans_are_the_paths_room_entries() -> None:
    workload = _workload()
    for scene_id, geo in list(workload.geometries.items())[:3]:
        points = [(r.centre, r.id) for r in workload.scenes[scene_id].rooms]
        for (a, ra), (b, rb) in itertools.product(points, points):
            path = geo.path(a, b, ra, rb)
            entries = tuple(
                (walk_steps(path.cumulative[i]), path.rooms[i], path.points[i])
                for i in path.room_changes
            )
            assert _plan(path) == (walk_steps(path.length), entries) == _plan(path)
            assert len(entries) == sum(1 for p, q in itertools.pairwise(path.rooms) if p != q)
