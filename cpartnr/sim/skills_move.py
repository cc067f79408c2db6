"""Skills that walk: Navigate, Explore and Rearrange.

A walk takes ``ceil(10 + 12 * metres)`` steps (10 of turning, then 1/12 m per step). The
agent looks when it enters a room (at the door point), Explore also at each furniture it
reaches. Limits (the records' ``limit``, :mod:`cpartnr.rules`, docs/semantics.md): a skill
that needs at most its limit succeeds; a longer one walks one step past it and fails with
``Skill took too long to finish.`` at step ``limit + 1``: the original counts its acts and
tests ``_cur_skill_step > max_skill_steps`` after the act (O tools/motor_skills/
skill.py:162-194), so Navigate fails with its 601st step, Explore with its 2,401st,
Rearrange with its 1,001st. Explore's and Rearrange's walks have no Navigate limit of their
own: they run the walk's inner act (O explore/oracle_explore_skill.py:196-210,
rearrange/oracle_rearrange_skill.py:215-223). Navigate toward an object the other agent
holds fails on its first step (O nav/oracle_nav_skill.py:210-215); otherwise it goes to
where the object is when the walk starts and fails if the other agent holds it on arrival
(the original checks every step, O :416-444; we check at the ends).
"""

from __future__ import annotations

from collections.abc import Generator
from functools import partial

import simpy

from cpartnr.rules import SKILLS, walk_steps
from cpartnr.scene.geometry import Point, WalkPath
from cpartnr.sim import skills_base as T
from cpartnr.sim.events import Walk, WalkEnd
from cpartnr.sim.perception import look
from cpartnr.sim.runtime import Runtime, keyframes
from cpartnr.sim.skills_state import IN_PLACE, run_in_place

WalkGen = Generator[simpy.Event, object, WalkEnd]
ARRIVED: WalkEnd = "arrived"
CUT: WalkEnd = "cut"
INTERRUPTED: WalkEnd = "interrupted"
NAVIGATE, EXPLORE, REARRANGE = SKILLS["Navigate"], SKILLS["Explore"], SKILLS["Rearrange"]
NAVIGATE_LIMIT = NAVIGATE.limit or 0
EXPLORE_LIMIT = EXPLORE.limit or 0
REARRANGE_LIMIT = REARRANGE.limit or 0


_Entry = tuple[int, str, Point]
_PLANS: dict[int, tuple[WalkPath, int, tuple[_Entry, ...]]] = {}
"""Per path (by identity; the path is kept alive): its steps and its room entries."""


def _plan(path: WalkPath) -> tuple[int, tuple[_Entry, ...]]:
    """A walk's steps, and (steps into the walk, room, door point) of each room it enters.

    Paths are memoised per scene (:class:`~cpartnr.sim.runtime.SceneGeometry`), so most
    walks find their plan here.
    """
    found = _PLANS.get(id(path))
    if found is None or found[0] is not path:
        if len(_PLANS) >= 50_000:
            _PLANS.clear()
        cumulative, rooms, points = path.cumulative, path.rooms, path.points
        entries = tuple((walk_steps(cumulative[i]), rooms[i], points[i]) for i in path.room_changes)
        found = (path, walk_steps(path.length), entries)
        _PLANS[id(path)] = found
    return found[1], found[2]


def walk(
    rt: Runtime,
    agent_id: str,
    path: WalkPath,
    limit: int,
    interruptible: bool = False,
    start: float | None = None,
) -> WalkGen:
    """Walk ``path``, looking at each room entered; a walk longer than ``limit`` is cut.

    Returns ``arrived`` (it took at most ``limit`` steps), ``cut`` (it needed more: the agent
    stops on the way after ``limit + 1`` steps, the act that exceeds the limit) or
    ``interrupted`` (a message arrived during an interruptible walk). Each leg to the next
    room entry, and the last one, is one hold (:func:`~cpartnr.sim.skills_base.hold`,
    inlined: one generator less per leg). ``start`` is the walk's first instant when it is
    later than the clock's (Explore's stops passed between clock events: :func:`explore`).
    """
    env = rt.env
    body = rt.bodies[agent_id]
    if start is None:
        start = env.now
    total, entries = _plan(path)
    cut = total if total <= limit else max(limit, 0) + 1
    body.start_walk(path, start)
    for at, room, point in entries:
        if at >= cut:
            break
        steps = int(start + at - env.now)
        if steps > 0:
            if interruptible:
                try:
                    yield T.CuttableHold(env, steps)
                except simpy.Interrupt:
                    return _stop(rt, agent_id, INTERRUPTED)
            else:
                yield env.timeout(steps)
        rt.entered(agent_id, room)
        look(rt, agent_id, point, room)
    steps = int(start + cut - env.now)
    if steps > 0:
        if interruptible:
            try:
                yield T.CuttableHold(env, steps)
            except simpy.Interrupt:
                return _stop(rt, agent_id, INTERRUPTED)
        else:
            yield env.timeout(steps)
    return _stop(rt, agent_id, ARRIVED if cut == total else CUT)


def _stop(rt: Runtime, agent_id: str, end: WalkEnd) -> WalkEnd:
    """End the agent's walk now (logging it) and return how it ended."""
    body, now = rt.bodies[agent_id], rt.env.now
    if rt.log.recording and body.walk is not None:
        # The keyframes are worked out when the log is read: the path is immutable.
        rt.log.later(partial(_walk_event, agent_id, body.walk, body.move_start, now, end))
    body.stop_walk(now, arrived=end == ARRIVED)
    return end


def _walk_event(agent_id: str, path: WalkPath, move_start: float, now: float, end: WalkEnd) -> Walk:
    times, points, rooms = keyframes(path, move_start, now)
    return Walk(step=int(now), agent=agent_id, times=times, points=points, rooms=rooms, end=end)


def target_of(rt: Runtime, name: str) -> tuple[Point, str]:
    """Where Navigate[name] goes now: a room's centre, a furniture's point, an object's place."""
    geo = rt.geo
    if name in geo.room_centre:
        return geo.room_centre[name], name
    if name in geo.furniture_point:
        return geo.furniture_point[name], geo.furniture_room[name]
    return rt.object_point(name), rt.object_room(name)


def _held_by_other(rt: Runtime, agent_id: str, target: str) -> bool:
    holder = rt.state.holder.get(target)
    return holder is not None and holder != agent_id


def navigate(rt: Runtime, agent_id: str, target: str, budget: int = NAVIGATE_LIMIT) -> T.SkillGen:
    """Walk to a room, furniture or object; inside Rearrange ``budget`` is what is left of it."""
    if _held_by_other(rt, agent_id, target):
        return (yield from T.failed_check(rt, NAVIGATE.reason("held_by_other")))
    point, room = target_of(rt, target)
    body = rt.bodies[agent_id]
    path = rt.geo.path(body.position, point, body.room, room)
    end = yield from walk(rt, agent_id, path, budget)
    if end != ARRIVED:
        return T.fail(NAVIGATE.reason("timeout"))
    if _held_by_other(rt, agent_id, target):
        return T.fail(NAVIGATE.reason("held_by_other"))
    return T.OK


def explore(rt: Runtime, agent_id: str, room: str) -> T.SkillGen:
    """Visit every furniture of a room in the agent's graph order (floor first), looking at each.

    A known name that is not a room has no furniture: an empty queue, which succeeds after
    one act and the report (O explore/oracle_explore_skill.py:92, 163-177).

    A stop inside the room that nothing else can happen before (:func:`_quiet_until`) is
    reached without a clock event: the agent walks there and looks at the stop's instant
    while the clock stays where it is, and the next walk that needs the clock waits from
    then on. The last stop always waits on the clock, so the action ends at its instant.
    """
    if room not in rt.geo.room_centre:
        yield rt.env.timeout(EXPLORE.steps)
        return T.OK
    env = rt.env
    interruptible = rt.config.options.interrupt_on_message
    start = now = env.now
    body = rt.bodies[agent_id]
    path_of, point_of = rt.geo.path, rt.geo.furniture_point
    tour = rt.graphs[agent_id].furniture_of_room[room]
    last = len(tour) - 1
    for k, furniture in enumerate(tour):
        path = path_of(body.position, point_of[furniture], body.room, room)
        if k < last:
            total, entries = _plan(path)
            if not entries and total <= start + EXPLORE_LIMIT - now:
                arrive = now + total
                if _quiet_until(rt, arrive):
                    body.start_walk(path, now)
                    if rt.log.recording:  # as walk's own stop logs it, at the stop's instant
                        rt.log.later(
                            partial(_walk_event, agent_id, path, body.move_start, arrive, ARRIVED)
                        )
                    body.stop_walk(arrive, arrived=True)
                    now = arrive
                    look(rt, agent_id, now=now)
                    continue
        end = yield from walk(
            rt, agent_id, path, int(start + EXPLORE_LIMIT - now), interruptible, now
        )
        now = env.now
        if end == INTERRUPTED:
            return T.OK
        if end == CUT:
            return T.fail(EXPLORE.reason("timeout"))
        look(rt, agent_id)
    return T.OK


def _quiet_until(rt: Runtime, instant: float) -> bool:
    """Whether nothing but this agent's walk can happen until ``instant``, that included.

    True when no agent waits for its decision now (its action may send or change things
    at this instant), the clock's next event comes after it (every other process and
    delivery waits on one), it is before the step limit (the engine stops the clock
    there), and no probe watches (a test's probe reads the clock at each look). The
    agent's stops before then see what they would see at their instants, and the events
    after keep their order.
    """
    return (
        not rt.asking
        and rt.probe is None
        and instant < rt.config.limits.step_limit
        and rt.env.peek() > instant
    )


def rearrange(rt: Runtime, agent_id: str, args: tuple[str, ...]) -> T.SkillGen:
    """Navigate to the object, Pick it, Navigate to the furniture, Place it: one action.

    Fails at the first failing part with that part's reason; its walks have no limit but
    its own, 1,000 steps (it fails at the 1,001st).
    """
    env = rt.env
    start = env.now
    obj, furniture = args[0], args[2]

    def budget() -> int:
        return int(start + REARRANGE_LIMIT - env.now)

    parts: tuple[tuple[str, tuple[str, ...]], ...] = (
        ("Navigate", (obj,)),
        ("Pick", (obj,)),
        ("Navigate", (furniture,)),
        ("Place", args),
    )
    for tool, part_args in parts:
        if tool == "Navigate":
            # Walking to the furniture of a held object ends at the agent's own position.
            outcome = yield from navigate(rt, agent_id, part_args[0], budget())
        else:
            skill = IN_PLACE[tool]
            if budget() < skill.steps:
                # The act that exceeds the limit is the last (O skill.py:184-194).
                yield env.timeout(max(budget(), 0) + 1)
                return T.fail(REARRANGE.reason("timeout"))
            outcome = yield from run_in_place(rt, agent_id, skill, part_args)
        if not outcome.success:
            return outcome
    return T.OK
