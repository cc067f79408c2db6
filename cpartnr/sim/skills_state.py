"""Skills that act in place: Pick, Place, Open, Close and the human's state skills.

Each is a check (the failure reason, or None) and an effect; the texts, kinds, order
and durations are the skill records' (:mod:`cpartnr.rules`). Checks run, in the records'
order (the original's, cited there), at the instant the action starts; if one fails the
action takes one step and changes nothing; otherwise the effect happens at once and the
agent is busy for the skill's duration. Two agents deciding at one step act in id order
(agent_0 first), so the second of two Picks of one object finds it held.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from cpartnr.rules import FAUCET_TYPES, REACH, SKILLS, STATE_REACH, Reason, Skill, is_none
from cpartnr.scene.geometry import distance
from cpartnr.sim import skills_base as T
from cpartnr.sim.perception import record_state
from cpartnr.sim.runtime import Runtime

Check = Callable[[Runtime, str, tuple[str, ...]], Reason | None]
Effect = Callable[[Runtime, str, tuple[str, ...]], None]
PICK, PLACE, OPEN, CLOSE = SKILLS["Pick"], SKILLS["Place"], SKILLS["Open"], SKILLS["Close"]
CLEAN, FILL, POUR = SKILLS["Clean"], SKILLS["Fill"], SKILLS["Pour"]


@dataclass(frozen=True)
class InPlaceSkill:
    """A skill that does not move the agent: its record, check and effect."""

    skill: Skill
    check: Check
    effect: Effect

    @property
    def steps(self) -> int:
        """The record's duration."""
        return self.skill.steps


def run_in_place(
    rt: Runtime, agent_id: str, skill: InPlaceSkill, args: tuple[str, ...]
) -> T.SkillGen:
    """Check, then apply and hold for the duration (or fail in one step)."""
    reason = skill.check(rt, agent_id, args)
    if rt.log.recording:
        steps = skill.steps if reason is None else T.failed_steps(reason)
        rt.log.skill_phase(
            step=rt.now, agent=agent_id, skill=skill.skill.name, args=args,
            end=rt.now + steps, success=reason is None,
        )  # fmt: skip
    if reason is not None:
        return (yield from T.failed_check(rt, reason))
    skill.effect(rt, agent_id, args)
    yield rt.env.timeout(skill.steps)
    return T.OK


def _near_furniture(rt: Runtime, agent_id: str, furniture: str) -> bool:
    return rt.distance_to(agent_id, rt.geo.furniture_point[furniture]) <= REACH


# --- Pick -----------------------------------------------------------------------------


def check_pick(rt: Runtime, agent_id: str, args: tuple[str, ...]) -> Reason | None:
    """Why ``Pick[obj]`` cannot happen now, or None.

    The gripper first, the object in it included (O pick/oracle_pick_skill.py:113-170).
    """
    obj = args[0]
    held = rt.held[agent_id]
    if held is not None:
        if held == obj:
            return PICK.reason("already_held", obj=obj)
        return PICK.reason("gripper_full", obj=obj, other=held)
    if obj not in rt.object_type:
        return PICK.reason("not_movable")
    holder = rt.state.holder[obj]
    if holder is not None:
        return PICK.reason("held_by_other")
    if rt.in_closed(obj):
        return PICK.reason("inside_closed")
    furniture = rt.state.furniture[obj]
    assert furniture is not None
    if not _near_furniture(rt, agent_id, furniture):
        return PICK.reason("too_far")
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


def check_place(rt: Runtime, agent_id: str, args: tuple[str, ...]) -> Reason | None:
    """Why ``Place[obj, relation, furniture, constraint, ref]`` cannot happen now, or None.

    The original checks the grasp, that the target is furniture or floor, the reach, then
    samples a placement (O place/oracle_place_skill.py:230-330). It never reads the object's
    name, which the quirk ``place_any_held`` reproduces; by default another name than the
    held object's fails. It never checks open or closed: ``place_checks_open`` adds that.
    """
    obj, relation, furniture, constraint, ref = args
    held = rt.held[agent_id]
    if held is None:
        return PLACE.reason("not_holding")
    if held != obj and not rt.config.quirk("place_any_held"):
        return PLACE.reason("holding_other", obj=obj)
    spec = rt.scene.furniture_by_id.get(furniture)
    if spec is None:
        return PLACE.reason("not_furniture")
    if not _near_furniture(rt, agent_id, furniture):
        return PLACE.reason("too_far", furniture=furniture)
    if relation not in spec.supports:
        return PLACE.reason("no_placement", furniture=furniture)
    if (
        relation == "within"
        and rt.config.options.place_checks_open
        and rt.state.is_open.get(furniture) is False
    ):
        return PLACE.reason("closed_furniture")
    if not is_none(constraint) and (ref == held or rt.state.furniture.get(ref) != furniture):
        return PLACE.reason(
            "bad_reference", ref=ref, furniture=furniture, obj=obj, constraint=constraint
        )
    return None


def do_place(rt: Runtime, agent_id: str, args: tuple[str, ...]) -> None:
    """The held object goes on or into the furniture, next to ``ref`` if one is given."""
    _, relation, furniture, constraint, ref = args
    obj = rt.held[agent_id]
    assert obj is not None
    rt.state.place(obj, furniture, "on" if relation == "on" else "within")
    rt.held[agent_id] = None
    if is_none(constraint):
        rt.changed(agent_id, (obj,))
    else:
        rt.state.next_to.add(frozenset((obj, ref)))
        rt.changed(agent_id, (obj, ref))


# --- Open / Close ---------------------------------------------------------------------


def _check_articulated(rt: Runtime, agent_id: str, name: str, skill: Skill) -> Reason | None:
    """Furniture, articulated, within reach (O art_obj/oracle_open_close_skill.py:108-157)."""
    spec = rt.scene.furniture_by_id.get(name)
    if spec is None:
        return skill.reason("not_furniture", name=name)
    if not spec.articulated:
        return skill.reason("not_articulated", name=name)
    if not _near_furniture(rt, agent_id, name):
        return skill.reason("too_far", name=name)
    return None


def check_open(rt: Runtime, agent_id: str, args: tuple[str, ...]) -> Reason | None:
    """Why ``Open[furniture]`` cannot happen now, or None."""
    return _check_articulated(rt, agent_id, args[0], OPEN)


def check_close(rt: Runtime, agent_id: str, args: tuple[str, ...]) -> Reason | None:
    """Why ``Close[furniture]`` cannot happen now, or None."""
    return _check_articulated(rt, agent_id, args[0], CLOSE)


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


def _affords(rt: Runtime, skill: Skill, obj: str) -> Reason | None:
    """The first check of every state skill: the object affords the state."""
    assert skill.state is not None
    state = skill.state[0]
    if obj not in rt.object_type or state not in rt.state.states[obj]:
        return skill.reason("not_afforded", state=state)
    return None


def _near(rt: Runtime, agent_id: str, skill: Skill, obj: str) -> Reason | None:
    """The last check of every state skill: the object is within reach."""
    dist = rt.distance_to(agent_id, rt.object_point(obj))
    if dist > STATE_REACH:
        return skill.reason("too_far", distance=round(dist, 2))
    return None


def _state_only(skill: Skill) -> Check:
    def check(rt: Runtime, agent_id: str, args: tuple[str, ...]) -> Reason | None:
        return _affords(rt, skill, args[0]) or _near(rt, agent_id, skill, args[0])

    return check


def check_clean(rt: Runtime, agent_id: str, args: tuple[str, ...]) -> Reason | None:
    """Why ``Clean[obj]`` cannot happen now: affordance, faucet, distance (O clean:84-107)."""
    obj = args[0]
    reason = _affords(rt, CLEAN, obj)
    if reason is None and rt.object_type[obj] in FAUCET_TYPES and not _near_faucet(rt, agent_id):
        return CLEAN.reason("needs_faucet", obj=obj)
    return reason or _near(rt, agent_id, CLEAN, obj)


def check_fill(rt: Runtime, agent_id: str, args: tuple[str, ...]) -> Reason | None:
    """Why ``Fill[obj]`` cannot happen now: affordance, faucet, distance (O fill:70-90)."""
    reason = _affords(rt, FILL, args[0])
    if reason is None and not _near_faucet(rt, agent_id):
        return FILL.reason("no_water")
    return reason or _near(rt, agent_id, FILL, args[0])


def check_pour(rt: Runtime, agent_id: str, args: tuple[str, ...]) -> Reason | None:
    """Why ``Pour[target]`` cannot happen now, or None.

    Affordance, holding, filled, distance (O object_states/oracle_pour_skills.py:76-105).
    """
    reason = _affords(rt, POUR, args[0])
    if reason is not None:
        return reason
    held = rt.held[agent_id]
    if held is None:
        return POUR.reason("not_holding")
    if not rt.state.states[held].get("is_filled", False):
        return POUR.reason("not_filled")
    return _near(rt, agent_id, POUR, args[0])


def _set_state(skill: Skill) -> Effect:
    assert skill.state is not None
    state, value = skill.state

    def effect(rt: Runtime, agent_id: str, args: tuple[str, ...]) -> None:
        obj = args[0]
        # Pour fills the target and leaves the held object filled (faithful).
        rt.state.states[obj][state] = value
        record_state(rt, agent_id, obj, state, value)
        rt.changed(agent_id, (obj,))

    return effect


def _in_place(name: str, check: Check, effect: Effect) -> tuple[str, InPlaceSkill]:
    return name, InPlaceSkill(SKILLS[name], check, effect)


def _state_skill(name: str, check: Check | None = None) -> tuple[str, InPlaceSkill]:
    skill = SKILLS[name]
    return name, InPlaceSkill(skill, check or _state_only(skill), _set_state(skill))


IN_PLACE: dict[str, InPlaceSkill] = dict(
    (
        _in_place("Pick", check_pick, do_pick),
        _in_place("Place", check_place, do_place),
        _in_place("Open", check_open, _set_open(True)),
        _in_place("Close", check_close, _set_open(False)),
        _state_skill("Clean", check_clean),
        _state_skill("Fill", check_fill),
        _state_skill("Pour", check_pour),
        _state_skill("PowerOn"),
        _state_skill("PowerOff"),
    )
)
"""The checks and effects of the in-place skills by tool name (a constant table)."""
