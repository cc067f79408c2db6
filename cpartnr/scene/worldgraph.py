"""One agent's belief about the house, and its text for prompts (semantics.md).

At the start a world graph holds every room and every furniture and no objects. The
simulator's perception writes into it; agents only read it. Object states enter it only
through the owner's own actions (or, for the robot, the human's: ``robot_sees_human``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from cpartnr.scene.models import Scene


@dataclass
class ObjectBelief:
    """What an agent believes about one object.

    ``furniture``/``relation`` are set while it is believed placed, ``held_by`` while held;
    all three None with ``unknown`` True when it should be in view but is not there.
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
        return cls(
            owner=owner,
            furniture_of_room=dict(scene.furniture_of_room),
            furniture_room={f.id: f.room for f in scene.all_furniture},
            faucets=tuple(f.id for f in scene.all_furniture if f.has_faucet),
        )

    def knows(self, name: str) -> bool:
        """Whether a name (room, furniture or object) is in this graph."""
        return (
            name in self.furniture_room or name in self.furniture_of_room or (name in self.objects)
        )

    def to_text(self, list_states: bool = False) -> str:
        """The world description in the original's layout."""
        lines = ["Furniture:"]
        for room, furniture in self.furniture_of_room.items():
            lines.append(f"{room}: {', '.join(furniture)}")
        if self.faucets:
            lines.append(f"The following furnitures have a faucet: {', '.join(self.faucets)}")
        lines.append("Objects:")
        if not self.objects:
            lines.append("No objects found yet")
        for name in sorted(self.objects):
            belief = self.objects[name]
            lines.append(f"{name}: {self._where(belief)}{_states(belief, list_states)}")
        return "\n".join(lines)

    def _where(self, belief: ObjectBelief) -> str:
        if belief.held_by is not None:
            return (
                "held by the agent" if belief.held_by == self.owner else ("held by the other agent")
            )
        if belief.furniture is None:
            return "location unknown"
        return f"{belief.furniture} in {self.furniture_room[belief.furniture]}"


def _states(belief: ObjectBelief, list_states: bool) -> str:
    if not list_states or not belief.states:
        return ""
    return " (" + ", ".join(f"{k}: {v}" for k, v in sorted(belief.states.items())) + ")"
