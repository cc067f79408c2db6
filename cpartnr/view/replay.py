"""Where the agents and objects were at every instant, recomputed from an event log.

The log records each action's call, start and end, not positions; positions follow from
the scene's geometry exactly as the engine moves a body (docs/semantics.md, "Agents and
skills"): a walk turns for 10 steps, then moves at 1/12 m per step along the shortest
path through door points; Explore walks to each furniture of the room, floor first;
Rearrange walks to the object, picks, walks to the furniture and places. An action that
ends early (a failed check, a cut walk, an interrupt) stops the agent where it is at the
end step. The result is a compact trajectory per agent: keyframes
``[step, x, y]`` at path corners, between which the viewer interpolates linearly.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from cpartnr.rules import STEPS_PER_METRE, TURN_STEPS, walk_steps
from cpartnr.rules.skills import PICK
from cpartnr.scene.geometry import Geometry, Point, WalkPath
from cpartnr.scene.models import Scene
from cpartnr.scene.worldgraph import floor_first
from cpartnr.tasks.models import Episode

Frame = tuple[float, float, float]


@dataclass(frozen=True)
class Leg:
    """One walk of an action: the path and the step its movement starts (after turning)."""

    move_start: float
    path: WalkPath

    def walked(self, t: float) -> float:
        """Metres of the path walked by ``t``."""
        return min(max((t - self.move_start) / STEPS_PER_METRE, 0.0), self.path.length)


@dataclass
class _Body:
    position: Point
    room: str
    frames: list[Frame] = field(default_factory=list)
    legs: list[Leg] = field(default_factory=list)
    start: float = 0.0
    pending: list[tuple[float, str, str]] = field(default_factory=list)
    action: str = ""

    def where(self, t: float) -> tuple[Point, str]:
        """Point and room at ``t`` (inside the current action, if one runs)."""
        for leg in reversed(self.legs):
            if leg.move_start - TURN_STEPS <= t:
                walked = leg.walked(t)
                return leg.path.point_at(walked), leg.path.room_at(walked)
        return self.position, self.room


def _split(action: str) -> tuple[str, list[str]]:
    head, _, rest = action.partition("[")
    inner = rest.rsplit("]", 1)[0] if "]" in rest else rest
    return head.strip(), [a.strip() for a in inner.split(",")] if inner.strip() else []


class Replay:
    """Replays the actions of a log over the scene: trajectories, holding, object places.

    Feed the log's events in order to :meth:`feed` (or use :func:`replay`), then read
    :meth:`trajectory`, :attr:`objects` and :attr:`holding`.
    """

    def __init__(self, scene: Scene, episode: Episode, geometry: Geometry | None = None) -> None:
        self.scene = scene
        self.geo = geometry or Geometry(scene)
        self.furniture_point = {f.id: (f.x, f.y) for f in scene.all_furniture}
        self.furniture_room = {f.id: f.room for f in scene.all_furniture}
        self.room_centre = {r.id: r.centre for r in scene.rooms}
        self.bodies: dict[str, _Body] = {}
        for agent_id, start in sorted(episode.agents.items()):
            point = (start.x, start.y)
            self.bodies[agent_id] = _Body(point, self.geo.room_of(point), [(0.0, *point)])
        self.objects: dict[str, list[tuple[float, str]]] = {
            o.id: [(0.0, o.furniture)] for o in episode.objects
        }
        """Per object, ``(step, furniture or agent id)`` from each change on."""
        self.holding: list[tuple[str, str, float, float | None]] = []
        """``(agent, object, from step, to step or None)`` for every time an object was held."""

    # --- where things are ---------------------------------------------------------------

    def _object_at(self, obj: str, t: float) -> str | None:
        # Changes already committed, and those of actions still running (a Rearrange's
        # pick happens halfway through it).
        changes = [c for c in self.objects.get(obj, ()) if c[0] <= t]
        for body in self.bodies.values():
            changes += [(s, where) for s, o, where in body.pending if o == obj and s <= t]
        return max(changes, key=lambda c: c[0])[1] if changes else None

    def _target(self, name: str, t: float) -> tuple[Point, str] | None:
        if name in self.room_centre:
            return self.room_centre[name], name
        if name in self.furniture_point:
            return self.furniture_point[name], self.furniture_room[name]
        where = self._object_at(name, t)
        if where is None:
            return None
        if where in self.bodies:
            return self.bodies[where].where(t)
        return self.furniture_point[where], self.furniture_room[where]

    # --- planning one action --------------------------------------------------------------

    def _walk(self, body: _Body, t: float, here: tuple[Point, str], goal: tuple[Point, str]) -> int:
        path = self.geo.path(here[0], goal[0], here[1], goal[1])
        body.legs.append(Leg(t + TURN_STEPS, path))
        return walk_steps(path.length)

    def _plan(self, agent: str, body: _Body, action: str, t: float) -> None:
        tool, args = _split(action)
        here = (body.position, body.room)
        if tool == "Navigate" and args:
            goal = self._target(args[0], t)
            if goal is not None:
                self._walk(body, t, here, goal)
        elif tool == "Explore" and args and args[0] in self.room_centre:
            for furniture in floor_first(self.scene.furniture_of_room[args[0]]):
                goal = (self.furniture_point[furniture], args[0])
                t += self._walk(body, t, here, goal)
                here = goal
        elif tool == "Rearrange" and len(args) >= 3:
            goal = self._target(args[0], t)
            if goal is None:
                return
            t += self._walk(body, t, here, goal)
            body.pending.append((t, args[0], agent))
            t += PICK.steps
            target = self._target(args[2], t)
            if target is not None:
                t += self._walk(body, t, goal, target)
                body.pending.append((t, args[0], args[2]))

    # --- the log ----------------------------------------------------------------------------

    def feed(self, event: Mapping[str, Any]) -> None:
        """Take one event (a dict as in the JSONL log); kinds other than actions are ignored."""
        kind = event.get("kind")
        body = self.bodies.get(str(event.get("agent", "")))
        if body is None:
            return
        step = float(event.get("step", 0))
        if kind == "action_started":
            body.start, body.action, body.legs, body.pending = step, str(event["action"]), [], []
            self._plan(str(event["agent"]), body, body.action, step)
        elif kind == "action_ended":
            self._end(str(event["agent"]), body, step, bool(event.get("success")))

    def _end(self, agent: str, body: _Body, end: float, success: bool) -> None:
        for leg in body.legs:
            if leg.move_start >= end:
                break
            cum, t0 = leg.path.cumulative, leg.move_start
            body.frames.append((t0, *leg.path.points[0]))
            for i in range(1, len(leg.path.points)):
                at = t0 + STEPS_PER_METRE * cum[i]
                if at >= end:
                    break
                body.frames.append((at, *leg.path.points[i]))
        body.position, body.room = body.where(end)
        body.frames.append((end, *body.position))
        self._commit(agent, body, end, success)
        body.legs, body.pending = [], []

    def _commit(self, agent: str, body: _Body, end: float, success: bool) -> None:
        tool, args = _split(body.action)
        changes: list[tuple[float, str, str]] = []
        if tool == "Rearrange":
            # A part that ran to its end took effect: the pick unless it failed its check
            # (a failed check takes one step), the place only if the whole action succeeded.
            changes = [c for c in body.pending[:1] if end >= c[0] + PICK.steps]
            changes += body.pending[1:] if success else []
        elif success and tool == "Pick" and args:
            changes = [(body.start, args[0], agent)]
        elif success and tool == "Place" and len(args) >= 3:
            changes = [(body.start, args[0], args[2])]
        for t, obj, where in changes:
            if obj not in self.objects:
                continue
            previous = self.objects[obj][-1][1]
            if previous in self.bodies:
                self._release(previous, obj, t)
            if where in self.bodies:
                self.holding.append((where, obj, t, None))
            self.objects[obj].append((t, where))

    def _release(self, agent: str, obj: str, t: float) -> None:
        for i in range(len(self.holding) - 1, -1, -1):
            who, what, start, stop = self.holding[i]
            if who == agent and what == obj and stop is None:
                self.holding[i] = (who, what, start, t)
                return

    def trajectory(self, agent: str) -> list[Frame]:
        """Keyframes ``(step, x, y)`` in step order, without repeats of a standing agent."""
        out: list[Frame] = []
        for frame in sorted(self.bodies[agent].frames, key=lambda f: f[0]):
            if len(out) >= 2 and out[-1][1:] == frame[1:] and out[-2][1:] == frame[1:]:
                out[-1] = frame  # standing still: keep the first and the last instant only
            else:
                out.append(frame)
        return out

    def position_at(self, agent: str, t: float) -> Point:
        """The agent's point at ``t``, interpolated between keyframes (what the viewer draws)."""
        frames = self.trajectory(agent)
        if t <= frames[0][0]:
            return frames[0][1], frames[0][2]
        for (t0, x0, y0), (t1, x1, y1) in itertools.pairwise(frames):
            if t0 <= t <= t1:
                u = 0.0 if t1 == t0 else (t - t0) / (t1 - t0)
                return x0 + u * (x1 - x0), y0 + u * (y1 - y0)
        return frames[-1][1], frames[-1][2]


def replay(
    scene: Scene,
    episode: Episode,
    events: Iterable[Mapping[str, Any]],
    geometry: Geometry | None = None,
) -> Replay:
    """Replay a whole log (events as dicts, in log order)."""
    out = Replay(scene, episode, geometry)
    for event in events:
        out.feed(event)
    return out
