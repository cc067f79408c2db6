"""PARTNR's propositions checked on a :class:`WorldState` (semantics.md, "Evaluation").

Two implementations of one meaning, on purpose:

- the *reference* (:func:`satisfying_count`, :func:`satisfying_values`, :func:`holds`)
  reads the pydantic proposition directly and is written to be obviously right;
- the *compiled* form (:class:`CompiledProposition`, built once per episode by
  :func:`compile_proposition`) holds plain tuples and sets, so the engine's inner loop
  touches no pydantic object. The property tests check that both agree.

A proposition's *count* is how many of its (distinct) handles satisfy it at once, capped
at its ``number``: unit ``i`` of the proposition is satisfied when the count is at least ``i``.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

from cpartnr.tasks.models import (
    STATE_FUNCTIONS,
    AnyProposition,
    InRoom,
    Inside,
    NextTo,
    OnFloor,
    OnTop,
    StateProp,
)
from cpartnr.tasks.state import WorldState

HANDLE_ARGS = {
    "is_on_top": ("object_handles", "receptacle_handles"),
    "is_inside": ("object_handles", "receptacle_handles"),
    "is_in_room": ("object_handles", "room_ids"),
    "is_on_floor": ("object_handles", ""),
    "is_next_to": ("entity_handles_a", "entity_handles_b"),
}
"""Per function: the argument naming the handles that are counted, and the one naming
their targets ("" when the target is not an argument). State functions count
``object_handles`` and have no target."""


def handle_arg_names(function: str) -> tuple[str, str]:
    """The (counted handles, targets) argument names of a proposition function."""
    return HANDLE_ARGS.get(function, ("object_handles", ""))


# --- the reference ------------------------------------------------------------------


def _matches(prop: AnyProposition, state: WorldState) -> dict[str, set[str]]:
    """Each counted handle -> the targets it satisfies the proposition with (if any)."""
    out: dict[str, set[str]] = {}
    if isinstance(prop, NextTo):
        for a in prop.args.entity_handles_a:
            out[a] = {b for b in prop.args.entity_handles_b if state.are_next_to(a, b)}
        return out
    for obj in prop.args.object_handles:
        out[obj] = _object_targets(prop, obj, state)
    return out


def _object_targets(prop: AnyProposition, obj: str, state: WorldState) -> set[str]:
    furniture = state.furniture.get(obj)
    if isinstance(prop, StateProp):
        key, wanted = STATE_FUNCTIONS[prop.function]
        # An object that does not afford the state never satisfies it.
        value = state.states.get(obj, {}).get(key)
        return {obj} if value is not None and value == wanted else set()
    if isinstance(prop, InRoom):  # positional: a held object is in its holder's room
        room = state.room_of(obj)
        return {room} if room is not None and room in prop.args.room_ids else set()
    if furniture is None:  # held: on nothing
        return set()
    if isinstance(prop, OnTop | Inside):
        relation = "on" if isinstance(prop, OnTop) else "within"
        ok = state.relation.get(obj) == relation and furniture in prop.args.receptacle_handles
        return {furniture} if ok else set()
    return {furniture} if furniture in state.floors else set()


def _is_same(prop: AnyProposition) -> bool:
    if isinstance(prop, OnTop | Inside):
        return prop.args.is_same_receptacle
    if isinstance(prop, InRoom):
        return prop.args.is_same_room
    if isinstance(prop, NextTo):
        return prop.args.is_same_b
    return False


def _best_targets(prop: AnyProposition, matches: dict[str, set[str]]) -> tuple[int, set[str]]:
    """The uncapped count, and the targets that reach it when one target is required."""
    if not _is_same(prop):
        return sum(1 for targets in matches.values() if targets), set()
    per_target: dict[str, int] = {}
    for targets in matches.values():
        for t in targets:
            per_target[t] = per_target.get(t, 0) + 1
    best = max(per_target.values(), default=0)
    return best, {t for t, n in per_target.items() if n >= prop.args.number}


def satisfying_count(prop: AnyProposition, state: WorldState, pairs: bool = False) -> int:
    """How many handles satisfy the proposition at once, capped at its ``number``.

    With ``pairs`` (the ``count_pairs`` rule), a proposition without ``is_same_*`` counts
    the satisfied (handle, target) pairs, as PARTNR's ``set_predicate`` does
    (predicate_wrappers.py:126-135): one cup next to a book and a lamp counts 2.
    """
    matches = _matches(prop, state)
    if pairs and not _is_same(prop):
        return min(sum(len(targets) for targets in matches.values()), prop.args.number)
    count, _ = _best_targets(prop, matches)
    return min(count, prop.args.number)


def holds(prop: AnyProposition, state: WorldState) -> bool:
    """Whether the proposition holds in the state (all its units), ignoring dependencies."""
    return satisfying_count(prop, state) >= prop.args.number


def satisfying_values(prop: AnyProposition, state: WorldState, arg: str) -> set[str]:
    """The values of argument ``arg`` with which the proposition holds now (empty if not).

    For the counted handles: those that satisfy it; for the targets: those some satisfying
    handle stands on/in/next to (with ``is_same_*``: only targets with enough handles).
    A scalar argument gives its own value as text; an unknown argument gives nothing.
    """
    if not holds(prop, state):
        return set()
    matches = _matches(prop, state)
    _, same_targets = _best_targets(prop, matches)
    if _is_same(prop):
        matches = {h: ts & same_targets for h, ts in matches.items()}
    counted, target = handle_arg_names(prop.function)
    if arg == counted:
        return {h for h, ts in matches.items() if ts}
    if arg == target:
        return set().union(*matches.values())
    value = getattr(prop.args, arg, None)
    return set() if value is None or isinstance(value, list) else {str(value)}


def last_pair_holds(prop: AnyProposition, state: WorldState) -> bool:
    """Whether the last listed handle satisfies the proposition with the last listed target.

    PARTNR's ``set_predicate`` returns the last pair's result when the count is not
    reached (predicate_wrappers.py:123, :136), and a single handle with a single target
    ignores ``number`` (:165-176): the ``last_pair_result`` rule.
    """
    counted, target = handle_arg_names(prop.function)
    a = getattr(prop.args, counted)[-1]
    targets = _matches(prop, state).get(a, set())
    return bool(targets) if not target else getattr(prop.args, target)[-1] in targets


def satisfying_value(
    prop: AnyProposition,
    state: WorldState,
    need: int,
    arg: str,
    last: bool = False,
    count_pairs: bool = False,
) -> str | None:
    """PARTNR's ``info[arg]`` for the proposition with ``number = need`` (None: it fails).

    PARTNR's ``set_predicate`` walks the (handle, target) pairs in the listed order and
    returns the pair that reaches the count (predicate_wrappers.py:110-136); with
    ``is_same_*`` it walks target by target (:113-123). Here the count is of distinct
    handles, as :func:`satisfying_count` has it. A scalar argument gives its value as text,
    an unknown one "". With ``last`` (the ``last_pair_result`` rule), a count not reached
    gives the last listed pair's values when that pair holds (:func:`last_pair_holds`).
    With ``count_pairs`` the count is of pairs (:func:`satisfying_count`).
    """
    matches = _matches(prop, state)
    counted, target = handle_arg_names(prop.function)
    listed: list[str] = list(getattr(prop.args, target)) if target else []
    pairs = [
        (h, t)
        for h, ts in matches.items()
        for t in ([x for x in listed if x in ts] if target else sorted(ts))
    ]
    pair = _reaching_pair(pairs, need, listed if _is_same(prop) else None, count_pairs)
    if pair is None and last and last_pair_holds(prop, state):
        a = getattr(prop.args, counted)[-1]
        b = listed[-1] if target else sorted(matches[a])[0]
        pair = (a, b)
    if pair is None:
        return None
    return _arg_value(pair, arg, counted, target, prop.args.model_dump())


def _reaching_pair(
    pairs: list[tuple[str, str]],
    need: int,
    same_targets: list[str] | None,
    count_pairs: bool = False,
) -> tuple[str, str] | None:
    """The pair at which ``need`` distinct handles are reached (per target when same).

    With ``count_pairs`` (not same) every satisfied pair counts: the ``need``-th pair.
    """
    if same_targets is not None:
        for t in dict.fromkeys(same_targets):
            on_t = list(dict.fromkeys(h for h, x in pairs if x == t))
            if len(on_t) >= need:
                return on_t[need - 1], t
        return None
    if count_pairs:
        return pairs[need - 1] if len(pairs) >= need else None
    seen: set[str] = set()
    for h, t in pairs:
        if h not in seen:
            seen.add(h)
            if len(seen) == need:
                return h, t
    return None


def _arg_value(
    pair: tuple[str, str], arg: str, counted: str, target: str, args: dict[str, object]
) -> str:
    if arg == counted:
        return pair[0]
    if target and arg == target:
        return pair[1]
    value = args.get(arg)
    return "" if value is None or isinstance(value, list) else str(value)


# --- the compiled form --------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class CompiledProposition:
    """One proposition as plain data, for fast repeated checks.

    Attributes:
        kind: "on", "within", "room", "floor", "next_to" or "state".
        handles: the counted handles, deduplicated, in the order given.
        targets: receptacles, rooms or b-entities (empty for floor and state kinds).
        number: the units it counts for.
        same: whether all handles must share one target.
        state_key: the state read by a state kind ("" otherwise).
        state_value: the value a state kind asks for.
        reads: the objects whose change can change its truth.
        scalars: the scalar arguments as text, for SameArg/DifferentArg on them.
        arg_roles: argument name -> "handles" or "targets".
        last: the last listed (handle, target) pair ("" as target when there is none),
            for the ``last_pair_result`` rule.
    """

    kind: str
    handles: tuple[str, ...]
    targets: tuple[str, ...]
    number: int
    same: bool
    state_key: str
    state_value: bool
    reads: frozenset[str]
    scalars: dict[str, str]
    arg_roles: dict[str, str]
    last: tuple[str, str]

    def pairs(self, state: WorldState) -> list[tuple[str, str]]:
        """Every (handle, target) with which a handle satisfies the proposition now."""
        kind = self.kind
        if kind == "next_to":
            return [(a, b) for a in self.handles for b in self.targets if state.are_next_to(a, b)]
        out: list[tuple[str, str]] = []
        furniture, relation = state.furniture, state.relation
        for obj in self.handles:
            f = furniture.get(obj)
            if kind == "state":
                value = state.states.get(obj, {}).get(self.state_key)
                if value is not None and value == self.state_value:
                    out.append((obj, obj))
            elif kind == "room":
                room = state.room_of(obj)
                if room is not None and room in self.targets:
                    out.append((obj, room))
            elif f is None:
                continue
            elif kind == "floor":
                if f in state.floors:
                    out.append((obj, f))
            elif relation.get(obj) == kind and f in self.targets:
                out.append((obj, f))
        return out

    def count(self, state: WorldState, count_pairs: bool = False) -> int:
        """How many handles (with ``count_pairs``: pairs) satisfy it at once, capped."""
        pairs = self.pairs(state)
        if not pairs:
            return 0
        if self.same:
            best = max(Counter(t for _, t in pairs).values())
        else:
            best = len(pairs) if count_pairs else len({h for h, _ in pairs})
        return min(best, self.number)

    def values(self, state: WorldState, arg: str) -> frozenset[str]:
        """The values of ``arg`` with which it holds now (see :func:`satisfying_values`)."""
        pairs = self.pairs(state)
        if self.same:
            per_target = Counter(t for _, t in pairs)
            pairs = [(h, t) for h, t in pairs if per_target[t] >= self.number]
        if len({h for h, _ in pairs}) < self.number:
            return frozenset()
        role = self.arg_roles.get(arg)
        if role == "handles":
            return frozenset(h for h, _ in pairs)
        if role == "targets":
            return frozenset(t for _, t in pairs)
        scalar = self.scalars.get(arg)
        return frozenset() if scalar is None else frozenset((scalar,))

    def last_holds(self, state: WorldState) -> bool:
        """Whether the last listed pair satisfies it (see :func:`last_pair_holds`)."""
        a, b = self.last
        return any(h == a and (not b or t == b) for h, t in self.pairs(state))

    def value(
        self,
        state: WorldState,
        need: int,
        arg: str,
        last: bool = False,
        count_pairs: bool = False,
    ) -> str | None:
        """PARTNR's ``info[arg]`` with ``number = need`` (see :func:`satisfying_value`).

        With ``last``, a count not reached gives the last pair's values if it holds.
        """
        same = list(self.targets) if self.same else None
        pairs = self.pairs(state)
        pair = _reaching_pair(pairs, need, same, count_pairs)
        if pair is None and last and self.last_holds(state):
            a, b = self.last
            pair = next((h, t) for h, t in pairs if h == a and (not b or t == b))
        if pair is None:
            return None
        role = self.arg_roles.get(arg)
        if role == "handles":
            return pair[0]
        if role == "targets":
            return pair[1]
        return self.scalars.get(arg, "")


def _kind(prop: AnyProposition) -> str:
    if isinstance(prop, OnTop):
        return "on"
    if isinstance(prop, Inside):
        return "within"
    if isinstance(prop, InRoom):
        return "room"
    if isinstance(prop, OnFloor):
        return "floor"
    if isinstance(prop, NextTo):
        return "next_to"
    return "state"


def compile_proposition(prop: AnyProposition) -> CompiledProposition:
    """The fast plain-data form of a proposition (built once per episode)."""
    counted, target = handle_arg_names(prop.function)
    args = prop.args.model_dump()
    handles = tuple(dict.fromkeys(args[counted]))
    targets = tuple(dict.fromkeys(args[target])) if target else ()
    kind = _kind(prop)
    key, value = STATE_FUNCTIONS.get(prop.function, ("", False))
    # Rooms are not objects; b-entities of next_to are (moving one can break the pair).
    reads = frozenset(handles + targets) if kind == "next_to" else frozenset(handles)
    roles = {counted: "handles"}
    if target:
        roles[target] = "targets"
    scalars = {k: str(v) for k, v in args.items() if not isinstance(v, list)}
    return CompiledProposition(
        kind=kind,
        handles=handles,
        targets=targets,
        number=prop.args.number,
        same=_is_same(prop),
        state_key=key,
        state_value=value,
        reads=reads,
        scalars=scalars,
        arg_roles=roles,
        last=(args[counted][-1], args[target][-1] if target else ""),
    )
