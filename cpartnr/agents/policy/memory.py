"""What a scripted agent remembers beyond its world graph, for one episode.

The world graph is the simulator's record of what the agent has seen; this memory adds
what the agent did, what its partner told it, and what it decided to give up. Beliefs
from messages (a partner's "I put cup_0 on table_5") overlay the world graph until the
agent sees the object itself.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

from cpartnr.scene.worldgraph import ObjectBelief, WorldGraph


@dataclass(frozen=True)
class Hint:
    """Where a partner's message says an object is, and what the graph said at that time."""

    furniture: str
    relation: str
    seen_then: str | None


@dataclass
class Memory:
    """One agent's episode memory (all of it is reset with the agent)."""

    ever: set[int] = field(default_factory=set)
    """Subgoals believed satisfied at least once (temporal order is about first holding)."""
    trusted: set[int] = field(default_factory=set)
    """Subgoals the partner's "I am finished" vouches for (not checked again)."""
    blocked: set[int] = field(default_factory=set)
    """Subgoals given up (no skill, repeated failures, waited too long): their successors too."""
    left: set[int] = field(default_factory=set)
    """Subgoals left to the partner (their objects not found within the search budget)."""
    partner_claims: set[str] = field(default_factory=set)
    my_claims: set[str] = field(default_factory=set)
    hints: dict[str, Hint] = field(default_factory=dict)
    hint_states: dict[str, dict[str, bool]] = field(default_factory=dict)
    pairs: set[frozenset[str]] = field(default_factory=set)
    """Next-to pairs this agent made or was told of."""
    no_refs: set[tuple[int, str]] = field(default_factory=set)
    """(subgoal, object) placements done without their next-to reference (it cannot be there)."""
    last_success: str = ""
    repeats: int = 0
    first_seen: dict[str, str | None] = field(default_factory=dict)
    moved_by_me: set[str] = field(default_factory=set)
    origin: dict[str, tuple[str, str]] = field(default_factory=dict)
    """Where this agent picked an object from (to put it back if no goal wants it)."""
    open_known: set[str] = field(default_factory=set)
    closed_known: set[str] = field(default_factory=set)
    faucet_types: set[str] = field(default_factory=set)
    """Object types that, as a failure taught, need a faucet to be cleaned."""
    asked: set[int] = field(default_factory=set)
    said: set[str] = field(default_factory=set)
    failures: Counter[str] = field(default_factory=Counter)
    partner_finished: bool = False
    partner_missing: set[str] = field(default_factory=set)
    """Objects the partner said it cannot find."""
    partner_room: str | None = None
    idle_waits: int = 0
    watching: str | None = None
    """Where the agent stands watching for a partner's placement."""
    watch_target: str | None = None
    finished_sent: bool = False

    def belief(self, world: WorldGraph, obj: str) -> ObjectBelief | None:
        """The object's believed place: the graph, unless a newer message says otherwise."""
        seen = world.objects.get(obj)
        if not self.hints and not self.hint_states:
            return seen  # the common case: nothing heard, the graph is the belief
        hint = self.hints.get(obj)
        if hint is not None:
            now = None if seen is None else seen.furniture
            if seen is not None and now != hint.seen_then:
                del self.hints[obj]  # the agent has seen it since: its own eyes win
            else:
                otype = seen.type if seen is not None else ""
                states = dict(seen.states) if seen is not None else {}
                states.update(self.hint_states.get(obj, {}))
                return ObjectBelief(otype, hint.furniture, hint.relation, states=states)
        extra = self.hint_states.get(obj)
        if extra and seen is not None:
            states = {**seen.states, **extra}
            return ObjectBelief(
                seen.type, seen.furniture, seen.relation, seen.held_by, seen.unknown, states
            )
        if extra and seen is None:
            return ObjectBelief("", None, None, None, True, dict(extra))
        return seen

    def next_to(self, world: WorldGraph, a: str, b: str) -> bool:
        """Whether ``a`` is believed next to ``b``.

        A pair counts if this agent made it (or was told) and both still share one
        furniture; or if both share one furniture and the partner moved one of them there
        (the partner follows the same goals, so it placed it next to the other).
        """
        ba, bb = self.belief(world, a), self.belief(world, b)
        if ba is None or bb is None or ba.furniture is None or ba.furniture != bb.furniture:
            return False
        if frozenset((a, b)) in self.pairs:
            return True
        return any(self._moved_by_partner(world, o) for o in (a, b))

    def _moved_by_partner(self, world: WorldGraph, obj: str) -> bool:
        if obj in self.moved_by_me or obj not in self.first_seen:
            return False
        belief = world.objects.get(obj)
        return belief is not None and belief.furniture != self.first_seen[obj]
