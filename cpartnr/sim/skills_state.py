"""Skills that act in place: Pick, Place, Open, Close and the human's state skills.

Each is a check (the failure reason, or None) and an effect. Checks run, in
semantics.md's order, at the instant the action starts; if one fails the action takes one
step and changes nothing; otherwise the effect happens at once and the agent is busy for
the skill's duration. Two agents deciding at one step act in id order (agent_0 first), so
the second of two Picks of one object finds it held.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from cpartnr.scene.geometry import distance
from cpartnr.sim import skills_base as T
from cpartnr.sim.perception import record_state
from cpartnr.sim.runtime import REACH, STATE_REACH, Runtime

Check = Callable[[Runtime, str, tuple[str, ...]], str | None]
Effect = Callable[[Runtime, str, tuple[str, ...]], None]


@dataclass(frozen=True)
class InPlaceSkill:
    """A skill that does not move the agent: duration, check and effect."""

    steps: int
    check: Check
    effect: Effect


def run_in_place(
    rt: Runtime, agent_id: str, skill: InPlaceSkill, args: tuple[str, ...]
) -> T.SkillGen:
    """Check, then apply and hold for the duration (or fail in one step)."""
    reason = skill.check(rt, agent_id, args)
    if reason is not None:
        return (yield from T.failed_check(rt, reason))
    skill.effect(rt, agent_id, args)
    yield rt.env.timeout(skill.steps)
    return T.OK


def _near_furniture(rt: Runtime, agent_id: str, furniture: str) -> bool:
    return rt.distance_to(agent_id, rt.geo.furniture_point[furniture]) <= REACH


# --- Pick -----------------------------------------------------------------------------


def check_pick(rt: Runtime, agent_id: str, args: tuple[str, ...]) -> str | None:
    """Why ``Pick[obj]`` cannot happen now, or None."""
    obj = args[0]
    held = rt.held[agent_id]
    if held is not None and held != obj:
        return T.PICK_GRASPING.format(obj=obj, other=held)
    if obj not in rt.object_type:
        return T.PICK_NOT_MOVABLE
    holder = rt.state.holder[obj]
    if holder == agent_id:
        return T.PICK_ALREADY_HELD
    if holder is not None:
        return T.HELD_BY_OTHER
    if rt.in_closed(obj):
        return T.PICK_CLOSED
    furniture = rt.state.furniture[obj]
    assert furniture is not None
    if not _near_furniture(rt, agent_id, furniture):
        return T.PICK_TOO_FAR
    return None


def do_pick(rt: Runtime, agent_id: str, args: tuple[str, ...]) -> None:
    """The gripper takes the object."""
    obj = args[0]
    # Picking ends the object's next-to pairs: their other members change too.
    partners = tuple(o for pair in rt.state.next_to if obj in pair for o in pair if o != obj)
    rt.state.pick(obj, agent_id)
    rt.held[agent_id] = obj
    rt.changed(agent_id, (obj, *partners))


# --- Place ----------------------------------------------------------------------------


def is_none(word: str) -> bool:
    """Whether an optional Place argument is given as None."""
    return word.lower() == "none"


def place_args_ok(args: tuple[str, ...]) -> bool:
    """Whether Place/Rearrange arguments have the original's shape (5, known words)."""
    if len(args) != 5:
        return False
    _, relation, _, constraint, ref = args
    if relation not in ("on", "within"):
        return False
    if is_none(constraint):
        return is_none(ref)
    return constraint == "next_to" and not is_none(ref)


def check_place(rt: Runtime, agent_id: str, args: tuple[str, ...]) -> str | None:
    """Why ``Place[obj, relation, furniture, constraint, ref]`` cannot happen now, or None."""
    obj, relation, furniture, constraint, ref = args
    held = rt.held[agent_id]
    if held is None:
        return T.PLACE_NOT_HOLDING
    if held != obj:
        return T.PLACE_HOLDING_OTHER.format(obj=obj)
    spec = rt.scene.furniture_by_id.get(furniture)
    if spec is None:
        return T.PLACE_NO_PLACEMENT.format(furniture=furniture)
    if not _near_furniture(rt, agent_id, furniture):
        return T.PLACE_TOO_FAR.format(furniture=furniture)
    if relation not in spec.supports:
        return T.PLACE_NO_PLACEMENT.format(furniture=furniture)
    if (
        relation == "within"
        and rt.config.place_checks_open
        and rt.state.is_open.get(furniture) is False
    ):
        return T.PLACE_CLOSED
    if not is_none(constraint) and (ref == obj or rt.state.furniture.get(ref) != furniture):
        return T.PLACE_REFERENCE.format(ref=ref, furniture=furniture)
    return None


def do_place(rt: Runtime, agent_id: str, args: tuple[str, ...]) -> None:
    """The held object goes on or into the furniture, next to ``ref`` if one is given."""
    obj, relation, furniture, constraint, ref = args
    rt.state.place(obj, furniture, "on" if relation == "on" else "within")
    rt.held[agent_id] = None
    if is_none(constraint):
        rt.changed(agent_id, (obj,))
    else:
        rt.state.next_to.add(frozenset((obj, ref)))
        rt.changed(agent_id, (obj, ref))


# --- Open / Close ---------------------------------------------------------------------


def _check_articulated(rt: Runtime, agent_id: str, name: str, verb: str, past: str) -> str | None:
    spec = rt.scene.furniture_by_id.get(name)
    if spec is None or not spec.articulated:
        return T.NOT_ARTICULATED.format(verb=verb, name=name, past=past)
    if not _near_furniture(rt, agent_id, name):
        return T.TOO_FAR_TO_OPEN.format(verb=verb, name=name)
    return None


def check_open(rt: Runtime, agent_id: str, args: tuple[str, ...]) -> str | None:
    """Why ``Open[furniture]`` cannot happen now, or None."""
    return _check_articulated(rt, agent_id, args[0], "Open", "Opened")


def check_close(rt: Runtime, agent_id: str, args: tuple[str, ...]) -> str | None:
    """Why ``Close[furniture]`` cannot happen now, or None."""
    return _check_articulated(rt, agent_id, args[0], "Close", "Closed")


def _set_open(value: bool) -> Effect:
    def effect(rt: Runtime, agent_id: str, args: tuple[str, ...]) -> None:
        if rt.state.is_open[args[0]] != value:
            rt.state.is_open[args[0]] = value
            # No proposition reads is_open: only the probe hears of it.
            rt.changed(agent_id, ())

    return effect


# --- the state skills (human only) ----------------------------------------------------


def _near_faucet(rt: Runtime, agent_id: str) -> bool:
    here = rt.position(agent_id)
    point = rt.geo.furniture_point
    return any(distance(here, point[f]) <= REACH for f in rt.graphs[agent_id].faucets)


def _state_check(state: str, verb: str) -> Callable[[Runtime, str, str], str | None]:
    def check(rt: Runtime, agent_id: str, obj: str) -> str | None:
        if obj not in rt.object_type or state not in rt.state.states[obj]:
            return T.NOT_AFFORDED.format(state=state)
        dist = rt.distance_to(agent_id, rt.object_point(obj))
        if dist > STATE_REACH:
            return T.STATE_TOO_FAR.format(verb=verb, distance=round(dist, 2))
        return None

    return check


_clean_base = _state_check("is_clean", "clean")
_fill_base = _state_check("is_filled", "fill")
_pour_base = _state_check("is_filled", "pour")
_power_on_base = _state_check("is_powered_on", "power on")
_power_off_base = _state_check("is_powered_on", "power off")


def check_clean(rt: Runtime, agent_id: str, args: tuple[str, ...]) -> str | None:
    """Why ``Clean[obj]`` cannot happen now, or None."""
    obj = args[0]
    reason = _clean_base(rt, agent_id, obj)
    if reason is None and rt.object_type[obj] in T.FAUCET_TYPES and not _near_faucet(rt, agent_id):
        return T.NEEDS_FAUCET.format(obj=obj)
    return reason


def check_fill(rt: Runtime, agent_id: str, args: tuple[str, ...]) -> str | None:
    """Why ``Fill[obj]`` cannot happen now, or None."""
    reason = _fill_base(rt, agent_id, args[0])
    if reason is None and not _near_faucet(rt, agent_id):
        return T.NO_WATER
    return reason


def check_pour(rt: Runtime, agent_id: str, args: tuple[str, ...]) -> str | None:
    """Why ``Pour[target]`` cannot happen now, or None."""
    reason = _pour_base(rt, agent_id, args[0])
    if reason is not None:
        return reason
    held = rt.held[agent_id]
    if held is None:
        return T.POUR_NOT_HOLDING
    if not rt.state.states[held].get("is_filled", False):
        return T.POUR_NOT_FILLED
    return None


def check_power_on(rt: Runtime, agent_id: str, args: tuple[str, ...]) -> str | None:
    """Why ``PowerOn[obj]`` cannot happen now, or None."""
    return _power_on_base(rt, agent_id, args[0])


def check_power_off(rt: Runtime, agent_id: str, args: tuple[str, ...]) -> str | None:
    """Why ``PowerOff[obj]`` cannot happen now, or None."""
    return _power_off_base(rt, agent_id, args[0])


def _set_state(state: str, value: bool) -> Effect:
    def effect(rt: Runtime, agent_id: str, args: tuple[str, ...]) -> None:
        obj = args[0]
        # Pour fills the target and leaves the held object filled (faithful).
        rt.state.states[obj][state] = value
        record_state(rt, agent_id, obj, state, value)
        rt.changed(agent_id, (obj,))

    return effect


IN_PLACE: dict[str, InPlaceSkill] = {
    "Pick": InPlaceSkill(T.PICK_STEPS, check_pick, do_pick),
    "Place": InPlaceSkill(T.PLACE_STEPS, check_place, do_place),
    "Open": InPlaceSkill(T.OPEN_STEPS, check_open, _set_open(True)),
    "Close": InPlaceSkill(T.OPEN_STEPS, check_close, _set_open(False)),
    "Clean": InPlaceSkill(T.STATE_STEPS, check_clean, _set_state("is_clean", True)),
    "Fill": InPlaceSkill(T.STATE_STEPS, check_fill, _set_state("is_filled", True)),
    "Pour": InPlaceSkill(T.STATE_STEPS, check_pour, _set_state("is_filled", True)),
    "PowerOn": InPlaceSkill(T.POWER_ON_STEPS, check_power_on, _set_state("is_powered_on", True)),
    "PowerOff": InPlaceSkill(T.STATE_STEPS, check_power_off, _set_state("is_powered_on", False)),
}
"""The in-place skills by tool name (a constant table, never mutated)."""
