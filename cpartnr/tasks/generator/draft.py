"""An episode under construction: objects placed in a house, targets chosen around them.

Targets are chosen first and objects placed outside them, so no placement proposition
holds at the start; an object that must reach a state starts in the other state. When
the house cannot offer what a task family asks for, :class:`Retry` is raised and the
episode is drawn again.
"""

from __future__ import annotations

import random
from collections.abc import Callable, Iterable, Sequence
from typing import TypeVar

from cpartnr.scene.models import Furniture, Relation, Scene
from cpartnr.tasks.generator.catalogue import OBJECTS
from cpartnr.tasks.generator.goals import Obj, SceneIndex, Target

T = TypeVar("T")
STATE_PRIORS = {"is_clean": 0.6, "is_filled": 0.2, "is_powered_on": 0.25}
"""Probability that a state is True for an object whose state the task does not set."""
GOAL_START = {
    "is_clean": ("is_clean", False),
    "is_filled": ("is_filled", False),
    "is_powered_on": ("is_powered_on", False),
    "is_powered_off": ("is_powered_on", True),
}
"""A state goal -> the state and the value its object starts with (the opposite)."""


class Retry(Exception):
    """The house or the draw cannot give this task; draw the episode again."""


class Draft:
    """Objects of one episode being placed in one house."""

    def __init__(self, rng: random.Random, scene: Scene, index: SceneIndex | None = None) -> None:
        self.rng = rng
        self.scene = scene
        self.index = index or SceneIndex(scene)
        self.objects: list[Obj] = []
        self.group_types: set[str] = set()  # types named as a group: no other object of them

    # --- choosing ----------------------------------------------------------------------

    def choose(self, items: Sequence[T]) -> T:
        """One item, or Retry if there is none."""
        if not items:
            raise Retry
        return self.rng.choice(items)

    def homes(
        self, otype: str, allowed: Callable[[Furniture], bool] = lambda f: True
    ) -> list[tuple[Furniture, Relation]]:
        """Where an object of ``otype`` may stand in this house, in file order."""
        return [(f, rel) for f, rel in self.index.homes(otype) if allowed(f)]

    def pick_type(self, state: str | None = None, exclude: Iterable[str] = ()) -> str:
        """A random object type with a home in this house, unused so far."""
        used = {o.type for o in self.objects} | set(exclude)
        wanted = GOAL_START[state][0] if state else None
        types = [
            t
            for t in sorted(OBJECTS)
            if t not in used and (wanted is None or wanted in OBJECTS[t].states) and self.homes(t)
        ]
        return self.choose(types)

    # --- targets -----------------------------------------------------------------------

    def furniture_target(
        self, types: Sequence[str], relation: Relation | None = None, min_members: int = 1
    ) -> Target:
        """A furniture set every type plausibly stands on/in, with ``min_members`` or more."""
        common = set.intersection(*(set(OBJECTS[t].homes) for t in types))
        plausible = set.intersection(*(set(OBJECTS[t].rooms) for t in types))
        specs: list[tuple[str, Relation, str | None]] = []
        for ftype, rel in sorted(common):
            if relation is not None and rel != relation:
                continue
            everywhere = {self.index.room_type_of(f) for f in self.index.furniture_set(ftype, None)}
            # "a cabinet" (any room) only when every cabinet stands in a plausible room
            options: list[str | None] = (
                [None] if everywhere <= plausible and ftype != "floor" else []
            )
            options += sorted(everywhere & plausible)
            for rt in options:
                if len(self.index.furniture_set(ftype, rt)) >= min_members:
                    specs.append((ftype, rel, rt))
        ftype, rel, rt = self.choose(specs)
        handles = tuple(f.id for f in self.index.furniture_set(ftype, rt))
        return Target("furniture", rel, ftype, rt, handles)

    def room_target(self, otype: str) -> Target:
        """A room type where ``otype`` has a home."""
        room_types = sorted(
            {self.index.room_type_of(f) for f, _ in self.homes(otype) if not f.is_floor}
        )
        rt = self.choose(room_types)
        return Target("room", "on", None, rt, self.index.rooms_of_type[rt])

    def target(self, otype: str) -> Target:
        """A target of any kind for one object type (mostly furniture)."""
        r = self.rng.random()
        floor_ok = ("floor", "on") in OBJECTS[otype].homes
        if floor_ok and r < 0.1:
            return Target("floor", "on", "floor", None, ())
        if r < 0.25:
            return self.room_target(otype)
        return self.furniture_target([otype])

    def outside(self, target: Target | None) -> Callable[[Furniture], bool]:
        """Which furniture an object may start on so that the target does not hold yet."""
        if target is None:
            return lambda f: True
        if target.kind == "room":
            return lambda f: f.room not in target.handles
        if target.kind == "floor":
            return lambda f: not f.is_floor
        return lambda f: f.id not in target.handles

    # --- placing -----------------------------------------------------------------------

    def place(
        self,
        otype: str,
        target: Target | None = None,
        *,
        at: tuple[Furniture, Relation] | None = None,
        allowed: Callable[[Furniture], bool] = lambda f: True,
        goal_state: str | None = None,
    ) -> Obj:
        """A new object of ``otype``, placed outside ``target`` (or ``at`` a given home)."""
        if at is None:
            ok = self.outside(target)
            homes = self.homes(otype, lambda f: ok(f) and allowed(f))
            at = self.choose(homes)
        obj = Obj(otype, at[0], at[1], self._states(otype, goal_state))
        self.objects.append(obj)
        return obj

    def _states(self, otype: str, goal_state: str | None) -> dict[str, bool]:
        states = {s: self.rng.random() < STATE_PRIORS[s] for s in sorted(OBJECTS[otype].states)}
        if goal_state is not None:
            key, start = GOAL_START[goal_state]
            if key not in states:
                raise Retry
            states[key] = start
        return states

    def group(
        self,
        otype: str,
        size: int,
        target: Target | None,
        allowed: Callable[[Furniture], bool] = lambda f: True,
    ) -> tuple[Obj, ...]:
        """``size`` objects of one type, all outside ``target``; no other object of the type."""
        if any(o.type == otype for o in self.objects):
            raise Retry
        self.group_types.add(otype)
        return tuple(self.place(otype, target, allowed=allowed) for _ in range(size))
