"""One step of a plan: a ground domain action, its duration, its simulator calls, its effect.

Every action of ``domains/cpartnr.pddl`` has an entry in :data:`KINDS` saying which
simulator tool it is, which argument the tool takes, and what it changes; a test holds
the table to the domain file. Durations are the skill records' (:mod:`cpartnr.rules`,
docs/semantics.md): a walk takes ``ceil(10 + 12 * metres)`` steps, each other step its
tool's fixed duration. Applying a step to a :class:`WorldState` is how the oracle checks
its own plan with the real evaluator before the simulator replays it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Protocol

from cpartnr.rules import SKILLS, walk_steps
from cpartnr.tasks.state import WorldState

__all__ = ["KINDS", "NAVIGATE_LIMIT", "PlanStep", "StepKind", "Walks", "walk_steps"]

NAVIGATE_LIMIT = SKILLS["Navigate"].limit or 0
"""The longest single walk (a longer one is split into hops)."""

Effect = Literal["navigate", "pick", "place", "open", "close", "state"]


@dataclass(frozen=True)
class StepKind:
    """What one domain action is in the simulator.

    Attributes:
        tool: the simulator tool.
        effect: the kind of change.
        steps: the duration: the tool's record's (0 for navigate, whose duration is the walk's).
        obj: index of the argument the tool acts on (the object, or the furniture for
            Open/Close; the target for Pour).
        furniture: index of the furniture argument whose open state the action reads or
            writes (within and Open/Close only), or None.
        ref: index of a next-to reference, or None.
        source: index of Pour's held object, or None.
        relation: ``on``/``within`` for placements.
        state: (state key, value) for state skills.
        reach: whether the action reads where its object is (an in-place state skill).
    """

    tool: str
    effect: Effect
    steps: int
    obj: int = 1
    furniture: int | None = None
    ref: int | None = None
    source: int | None = None
    relation: str | None = None
    state: tuple[str, bool] | None = None
    reach: bool = False


def _kind(
    tool: str,
    effect: Effect,
    furniture: int | None = None,
    ref: int | None = None,
    relation: str | None = None,
) -> StepKind:
    """A step of a tool with the tool record's duration."""
    steps = SKILLS[tool].steps
    return StepKind(tool, effect, steps, furniture=furniture, ref=ref, relation=relation)


def _state(tool: str, reach: bool, obj: int = 1, source: int | None = None) -> StepKind:
    """A state skill's step: its record's duration and the state it sets."""
    skill = SKILLS[tool]
    return StepKind(
        tool, "state", skill.steps, obj=obj, source=source, state=skill.state, reach=reach
    )


KINDS: dict[str, StepKind] = {
    "navigate": StepKind("Navigate", "navigate", 0, obj=2),
    "pick": _kind("Pick", "pick"),
    "pick-within": _kind("Pick", "pick", furniture=2),
    "place-on": _kind("Place", "place", relation="on"),
    "place-within": _kind("Place", "place", furniture=2, relation="within"),
    "place-next-to": _kind("Place", "place", ref=3, relation="on"),
    "place-within-next-to": _kind("Place", "place", furniture=2, ref=3, relation="within"),
    "open": _kind("Open", "open", furniture=1),
    "close": _kind("Close", "close", furniture=1),
    "clean-held": _state("Clean", False),
    "clean-on": _state("Clean", True),
    "clean-held-at-faucet": _state("Clean", False),
    "clean-on-at-faucet": _state("Clean", True),
    "fill-held": _state("Fill", False),
    "fill-on": _state("Fill", True),
    "pour": _state("Pour", True, obj=2, source=1),
    "power-on-held": _state("PowerOn", False),
    "power-on": _state("PowerOn", True),
    "power-off-held": _state("PowerOff", False),
    "power-off": _state("PowerOff", True),
}
"""Every action of the domain (a test checks the names and parameters against the file)."""


class Walks(Protocol):
    """Where walks go: the Navigate targets and steps of the walk from ``a`` to ``b``."""

    def legs(self, a: str, b: str) -> tuple[tuple[str, int], ...]:
        """The (target, steps) of each Navigate of the walk."""
        ...


@dataclass(frozen=True)
class PlanStep:
    """A ground action of a plan, named with scene and episode ids.

    ``args[0]`` is always the agent.
    """

    name: str
    args: tuple[str, ...]

    @property
    def kind(self) -> StepKind:
        """Its entry in :data:`KINDS`."""
        return KINDS[self.name]

    @property
    def agent(self) -> str:
        """The agent that acts."""
        return self.args[0]

    def __str__(self) -> str:
        return f"({' '.join((self.name, *self.args))})"

    def calls(self, walks: Walks) -> tuple[tuple[str, int], ...]:
        """The simulator calls that carry the step out, with the steps each takes."""
        kind = self.kind
        if kind.effect == "navigate":
            return tuple((f"Navigate[{t}]", s) for t, s in walks.legs(self.args[1], self.args[2]))
        target = self.args[kind.obj]
        if kind.effect != "place":
            return ((f"{kind.tool}[{target}]", kind.steps),)
        furniture = self.args[2]
        if kind.ref is None:
            return ((f"Place[{target}, {kind.relation}, {furniture}, None, None]", kind.steps),)
        ref = self.args[kind.ref]
        return ((f"Place[{target}, {kind.relation}, {furniture}, next_to, {ref}]", kind.steps),)

    def duration(self, walks: Walks) -> int:
        """Its steps in the simulator."""
        return sum(s for _, s in self.calls(walks))

    def reads(self) -> frozenset[tuple[str, str]]:
        """The resources it reads: ``("item", o)``, ``("state", o)``, ``("furniture", f)``."""
        kind = self.kind
        out: set[tuple[str, str]] = set()
        if kind.furniture is not None and kind.effect in ("pick", "place"):
            out.add(("furniture", self.args[kind.furniture]))
        if kind.ref is not None:
            out.add(("item", self.args[kind.ref]))
        if kind.effect == "state":
            out.add(("item", self.args[kind.obj]))
        if kind.source is not None:
            out |= {("item", self.args[kind.source]), ("state", self.args[kind.source])}
        return frozenset(out)

    def writes(self) -> frozenset[tuple[str, str]]:
        """The resources it changes (a next-to placement changes both objects' pairs)."""
        kind = self.kind
        if kind.effect == "navigate":
            return frozenset()
        if kind.effect in ("open", "close"):
            return frozenset({("furniture", self.args[kind.obj])})
        if kind.effect == "state":
            return frozenset({("state", self.args[kind.obj])})
        out = {("item", self.args[kind.obj])}
        if kind.ref is not None:
            out.add(("item", self.args[kind.ref]))
        return frozenset(out)

    def apply(self, world: WorldState) -> tuple[str, ...]:
        """Change the world as the simulator would; returns the objects that changed."""
        kind, args = self.kind, self.args
        target = args[kind.obj]
        if kind.effect == "pick":
            partners = tuple(o for p in world.next_to if target in p for o in p if o != target)
            world.pick(target, self.agent)
            return (target, *partners)
        if kind.effect == "place":
            world.place(target, args[2], "within" if kind.relation == "within" else "on")
            if kind.ref is None:
                return (target,)
            world.next_to.add(frozenset((target, args[kind.ref])))
            return (target, args[kind.ref])
        if kind.effect in ("open", "close"):
            world.is_open[target] = kind.effect == "open"
            return ()
        if kind.state is not None:
            key, value = kind.state
            world.states[target][key] = value
            return (target,)
        return ()

    def to_json(self) -> list[str]:
        """``[name, *args]``."""
        return [self.name, *self.args]

    @classmethod
    def from_json(cls, data: list[str]) -> PlanStep:
        """The inverse of :meth:`to_json`."""
        return cls(data[0], tuple(data[1:]))
