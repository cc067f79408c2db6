"""One agent's belief about the house, and its text for prompts (semantics.md).

At the start a world graph holds every room and every furniture and no objects (O
perception/perception_sim.py:730-761). A room's furniture is listed with its floor first,
as the original's graph groups it (O perception_sim.py:89-95): Explore visits them in
that order and the world text prints them so. The simulator's perception writes into it;
agents only read it. An object enters with its true states when first seen; later, states
change through the owner's own actions (or, for the robot, the human's).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from cpartnr.scene.models import FLOOR_PREFIX, Scene


@dataclass
class ObjectBelief:
    """What an agent believes about one object.

    ``furniture``/``relation`` are set while it is believed placed, ``held_by`` while held;
    all three None with ``unknown`` True only for an object the graph heard of (a state the
    human set, ``robot_sees_human``) but never saw. A belief stays where the object was last
    seen: the original has no "location unknown" (O world_model/graph.py:307-347).
    """

    type: str
    furniture: str | None = None
    relation: str | None = None
    held_by: str | None = None
    unknown: bool = False
    states: dict[str, bool] = field(default_factory=dict)
    last_seen: int = 0


@dataclass
class WorldGraph:
    """Rooms, furniture (known from the start) and the objects an agent has seen."""

    owner: str
    furniture_of_room: dict[str, tuple[str, ...]]
    furniture_room: dict[str, str]
    faucets: tuple[str, ...]
    objects: dict[str, ObjectBelief] = field(default_factory=dict)

    @classmethod
    def from_scene(cls, scene: Scene, owner: str) -> WorldGraph:
        """The graph at the start of an episode: the house, no objects."""
        _, furniture_of_room, furniture_room, faucets = _house(scene)
        return cls(
            owner=owner,
            furniture_of_room=dict(furniture_of_room),
            furniture_room=dict(furniture_room),
            faucets=faucets,
        )

    def knows(self, name: str) -> bool:
        """Whether a name (room, furniture or object) is in this graph."""
        return (
            name in self.furniture_room or name in self.furniture_of_room or (name in self.objects)
        )

    def to_text(self, list_states: bool = False) -> str:
        """The world description in the original's layout (O llm/instruct/utils.py:32-66).

        ``Furniture:``, one line per room (floor first), a blank line, the faucet line (also
        when no furniture has one), ``Objects:`` and the objects in the order they were first
        seen, or ``No objects found yet``.
        """
        lines = ["Furniture:"]
        for room, furniture in self.furniture_of_room.items():
            lines.append(f"{room}: {', '.join(furniture)}")
        lines.append("")
        lines.append(f"The following furnitures have a faucet: {', '.join(self.faucets)}")
        lines.append("Objects:")
        lines.append(self.objects_text(list_states))
        return "\n".join(lines)

    def objects_text(self, list_states: bool = False) -> str:
        """The object lines in discovery order, or ``No objects found yet`` (O utils.py:84-145)."""
        if not self.objects:
            return "No objects found yet"
        return "\n".join(
            f"{name}: {self._where(belief)}{_states(belief, list_states)}"
            for name, belief in self.objects.items()
        )

    def _where(self, belief: ObjectBelief) -> str:
        if belief.held_by is not None:
            return (
                "held by the agent" if belief.held_by == self.owner else ("held by the other agent")
            )
        if belief.furniture is None:
            # Heard of but never seen: the original's words for an object without a place.
            return "unknown in an unknown room"
        return f"{belief.furniture} in {self.furniture_room[belief.furniture]}"


_House = tuple[Scene, dict[str, tuple[str, ...]], dict[str, str], tuple[str, ...]]
_HOUSES: dict[int, _House] = {}
"""The house part of a fresh graph per scene (by identity; the scene is kept alive)."""


def _house(scene: Scene) -> _House:
    """Furniture per room (floor first), room per furniture and faucets of ``scene``, once."""
    found = _HOUSES.get(id(scene))
    if found is None or found[0] is not scene:
        if len(_HOUSES) >= 256:
            _HOUSES.clear()
        found = (
            scene,
            {room: floor_first(furniture) for room, furniture in scene.furniture_of_room.items()},
            {f.id: f.room for f in scene.all_furniture},
            tuple(f.id for f in scene.all_furniture if f.has_faucet),
        )
        _HOUSES[id(scene)] = found
    return found


def floor_first(furniture: tuple[str, ...]) -> tuple[str, ...]:
    """A room's furniture with its floor first: the original's graph order, Explore's tour."""
    floors = tuple(f for f in furniture if f.startswith(FLOOR_PREFIX))
    return floors + tuple(f for f in furniture if not f.startswith(FLOOR_PREFIX))


def _states(belief: ObjectBelief, list_states: bool) -> str:
    if not list_states or not belief.states:
        return ""
    return " (" + ", ".join(f"{k}: {v}" for k, v in sorted(belief.states.items())) + ")"
