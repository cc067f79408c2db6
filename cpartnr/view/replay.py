"""Where the agents and objects were at every instant, read from an event log's motion events.

The engine logs each walk where it ends (a ``walk`` event: its keyframes, the step, point
and room of each) and each in-place skill where it starts (a ``skill_phase`` event: a
Pick, Place, ... alone or as a part of Rearrange, whether its checks passed); event log
version 2, docs/semantics.md. Between two keyframes a body moves in a straight line at
constant speed, so the viewer interpolates linearly and times nothing itself. An object
goes to its picker at a successful Pick's step and onto the furniture at a successful
Place's. The result is a compact trajectory per agent, keyframes ``[step, x, y]``.

A log written before version 2 has no motion events: its agents stay at their start
points and its objects where they started (docs/view.md, "Logs without motion events").
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable
from dataclasses import dataclass, field

from cpartnr.scene.geometry import Point
from cpartnr.sim.events import Event, SkillPhase, Walk
from cpartnr.tasks.models import Episode

Frame = tuple[float, float, float]
Held = tuple[str, str, float, float | None]
"""``(agent, object, from step, to step or None)``: one time an object was held."""
PICK, PLACE = "Pick", "Place"


@dataclass
class Motion:
    """The agents' trajectories, the objects' places and who held what, from one log.

    Attributes:
        frames: per agent, its keyframes ``(step, x, y)`` as logged (step 0 at its start).
        objects: per object, ``(step, furniture or agent id)`` from each change on.
        holding: every time an object was held.
        logged: whether the log had motion events (False for a log before version 2).
    """

    frames: dict[str, list[Frame]]
    objects: dict[str, list[tuple[float, str]]]
    holding: list[Held] = field(default_factory=list)
    logged: bool = False

    @property
    def bodies(self) -> list[str]:
        """The agents, in id order."""
        return sorted(self.frames)

    def trajectory(self, agent: str) -> list[Frame]:
        """Keyframes ``(step, x, y)`` in step order, without repeats of a standing agent."""
        out: list[Frame] = []
        for frame in sorted(self.frames[agent], key=lambda f: f[0]):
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

    # --- reading the log ----------------------------------------------------------------

    def feed(self, event: Event) -> None:
        """Take one event of the log; kinds other than the motion events are ignored."""
        if isinstance(event, Walk) and event.agent in self.frames:
            self.logged = True
            frames = zip(event.times, event.points, strict=True)
            self.frames[event.agent].extend((t, x, y) for t, (x, y) in frames)
        elif isinstance(event, SkillPhase) and event.agent in self.frames:
            self.logged = True
            if event.success:
                self._moved(event)

    def _moved(self, phase: SkillPhase) -> None:
        """A successful Pick puts the object in the agent's hand, a Place on the furniture."""
        args, agent, t = phase.args, phase.agent, float(phase.step)
        if not args or args[0] not in self.objects:
            return
        obj = args[0]
        if phase.skill == PICK:
            self.objects[obj].append((t, agent))
            self.holding.append((agent, obj, t, None))
        elif phase.skill == PLACE and len(args) >= 3:
            self.objects[obj].append((t, args[2]))
            self._release(agent, obj, t)

    def _release(self, agent: str, obj: str, t: float) -> None:
        for i in range(len(self.holding) - 1, -1, -1):
            who, what, start, stop = self.holding[i]
            if who == agent and what == obj and stop is None:
                self.holding[i] = (who, what, start, t)
                return


def replay(episode: Episode, events: Iterable[Event]) -> Motion:
    """The motion of a whole log (its events in log order) from the episode's start."""
    out = Motion(
        frames={a: [(0.0, s.x, s.y)] for a, s in sorted(episode.agents.items())},
        objects={o.id: [(0.0, o.furniture)] for o in episode.objects},
    )
    for event in events:
        out.feed(event)
    return out
