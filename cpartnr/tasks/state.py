"""The true state of the movable world, as the evaluator reads it.

A plain mutable record (no validation: the engine updates it in its inner loop). The
simulator owns one per episode; the evaluator only reads it. Furniture rooms and floors
come from the scene and never change. ``agent_room`` is each agent's room as the simulator
last reported it (it reports each room an agent enters): a held object is in its holder's
room, as PARTNR's position-based ``is_in_room`` has it (partnr-planner
``habitat_llm/agent/env/evaluation/predicate_wrappers.py:219-253``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from cpartnr.scene.models import Scene
from cpartnr.tasks.models import Episode

Relation = Literal["on", "within"]


@dataclass
class WorldState:
    """Where every object is, what state it is in, and which furniture is open.

    Invariant: every object is either on/within exactly one furniture (``furniture`` and
    ``relation`` set, ``holder`` None) or held by exactly one agent (``holder`` set,
    ``furniture`` and ``relation`` None).
    """

    furniture_room: dict[str, str]
    floors: frozenset[str]
    furniture: dict[str, str | None] = field(default_factory=dict)
    relation: dict[str, Relation | None] = field(default_factory=dict)
    holder: dict[str, str | None] = field(default_factory=dict)
    states: dict[str, dict[str, bool]] = field(default_factory=dict)
    is_open: dict[str, bool] = field(default_factory=dict)
    next_to: set[frozenset[str]] = field(default_factory=set)
    agent_room: dict[str, str] = field(default_factory=dict)

    @classmethod
    def initial(
        cls, scene: Scene, episode: Episode, agent_room: dict[str, str] | None = None
    ) -> WorldState:
        """The state at step 0 of an episode (``agent_room``: each agent's start room)."""
        fr = {f.id: f.room for f in scene.all_furniture}
        floors = frozenset(f.id for f in scene.all_furniture if f.is_floor)
        st = cls(furniture_room=fr, floors=floors, agent_room=dict(agent_room or {}))
        for obj in episode.objects:
            st.furniture[obj.id] = obj.furniture
            st.relation[obj.id] = obj.relation
            st.holder[obj.id] = None
            st.states[obj.id] = {str(k): v for k, v in obj.states.items()}
        for f in scene.all_furniture:
            if f.articulated:
                st.is_open[f.id] = bool(episode.open.get(f.id, False))
        for a, b in episode.next_to:
            st.next_to.add(frozenset((a, b)))
        return st

    def copy(self) -> WorldState:
        """A deep copy (for from-scratch checks)."""
        return WorldState(
            furniture_room=self.furniture_room,
            floors=self.floors,
            furniture=dict(self.furniture),
            relation=dict(self.relation),
            holder=dict(self.holder),
            states={k: dict(v) for k, v in self.states.items()},
            is_open=dict(self.is_open),
            next_to=set(self.next_to),
            agent_room=dict(self.agent_room),
        )

    def room_of(self, obj: str) -> str | None:
        """The object's room: its furniture's, or its holder's (None: unknown)."""
        furniture = self.furniture.get(obj)
        if furniture is not None:
            return self.furniture_room.get(furniture)
        holder = self.holder.get(obj)
        return None if holder is None else self.agent_room.get(holder)

    def are_next_to(self, a: str, b: str) -> bool:
        """The symbolic next-to relation: recorded, and both still on the same furniture."""
        if frozenset((a, b)) not in self.next_to:
            return False
        fa, fb = self.furniture.get(a), self.furniture.get(b)
        return fa is not None and fa == fb

    def place(self, obj: str, furniture: str, relation: Relation) -> None:
        """Put a (held) object on or within a furniture."""
        self.furniture[obj] = furniture
        self.relation[obj] = relation
        self.holder[obj] = None

    def pick(self, obj: str, agent: str) -> None:
        """An agent takes the object; its next-to relations end."""
        self.furniture[obj] = None
        self.relation[obj] = None
        self.holder[obj] = agent
        self.next_to = {pair for pair in self.next_to if obj not in pair}
