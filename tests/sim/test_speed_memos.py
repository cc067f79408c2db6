"""The decision path's memos answer what the uncached computations answer."""

from __future__ import annotations

from cpartnr.agents.policy.explore import Explorer
from cpartnr.bench.workload import Workload
from cpartnr.rules import walk_steps
from cpartnr.scene.worldgraph import WorldGraph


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
