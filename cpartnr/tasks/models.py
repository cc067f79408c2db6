"""An episode: one task in one scene (schemas.md, "Episode"), validated strictly.

Proposition and constraint names and arguments are PARTNR's (semantics.md, "Evaluation").
``category`` is derived from the evaluation and never stored.
"""

from __future__ import annotations

from functools import cached_property
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from cpartnr.errors import FieldError
from cpartnr.io import Bool, Finite, Int, SafeId

STATES = ("is_clean", "is_filled", "is_powered_on")
"""The object states an object may afford."""

PROPOSITION_FUNCTIONS = (
    "is_on_top",
    "is_inside",
    "is_in_room",
    "is_on_floor",
    "is_next_to",
    "is_clean",
    "is_dirty",
    "is_filled",
    "is_empty",
    "is_powered_on",
    "is_powered_off",
)
STATE_FUNCTIONS = {
    "is_clean": ("is_clean", True),
    "is_dirty": ("is_clean", False),
    "is_filled": ("is_filled", True),
    "is_empty": ("is_filled", False),
    "is_powered_on": ("is_powered_on", True),
    "is_powered_off": ("is_powered_on", False),
}
"""State proposition -> (the state it reads, the value it asks for)."""

CATEGORIES = ("constraint_free", "spatial", "temporal", "heterogeneous")

MAX_NUMBER = 1000
"""The largest ``number`` of a proposition (PARTNR unrolls it into that many copies)."""
MAX_ITEMS = 100_000
"""The longest list of an episode (objects, handles, propositions, edges)."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Point(_Strict):
    """A point in metres."""

    x: Finite
    y: Finite


class ObjectSpec(_Strict):
    """A movable object: on or within exactly one furniture, with the states it affords."""

    id: str = Field(min_length=1)
    type: str = Field(min_length=1)
    on: str | None = None
    within: str | None = None
    states: dict[Literal["is_clean", "is_filled", "is_powered_on"], Bool] = Field(
        default_factory=dict
    )

    @model_validator(mode="after")
    def _one_place(self) -> ObjectSpec:
        if (self.on is None) == (self.within is None):
            raise FieldError("on", "an object stands 'on' or 'within' exactly one furniture")
        return self

    @property
    def furniture(self) -> str:
        """The furniture the object starts on or in."""
        return self.on if self.on is not None else str(self.within)

    @property
    def relation(self) -> Literal["on", "within"]:
        """``on`` or ``within``."""
        return "on" if self.on is not None else "within"


# --- propositions ---------------------------------------------------------------------


class _PlacementArgs(_Strict):
    object_handles: list[str] = Field(min_length=1, max_length=MAX_ITEMS)
    receptacle_handles: list[str] = Field(min_length=1, max_length=MAX_ITEMS)
    number: Int = Field(default=1, ge=1, le=MAX_NUMBER)
    is_same_receptacle: Bool = False


class _RoomArgs(_Strict):
    object_handles: list[str] = Field(min_length=1, max_length=MAX_ITEMS)
    room_ids: list[str] = Field(min_length=1, max_length=MAX_ITEMS)
    number: Int = Field(default=1, ge=1, le=MAX_NUMBER)
    is_same_room: Bool = False


class _FloorArgs(_Strict):
    object_handles: list[str] = Field(min_length=1, max_length=MAX_ITEMS)
    number: Int = Field(default=1, ge=1, le=MAX_NUMBER)


class _NextToArgs(_Strict):
    entity_handles_a: list[str] = Field(min_length=1, max_length=MAX_ITEMS)
    entity_handles_b: list[str] = Field(min_length=1, max_length=MAX_ITEMS)
    number: Int = Field(default=1, ge=1, le=MAX_NUMBER)
    is_same_b: Bool = False


class _StateArgs(_Strict):
    object_handles: list[str] = Field(min_length=1, max_length=MAX_ITEMS)
    number: Int = Field(default=1, ge=1, le=MAX_NUMBER)


class OnTop(_Strict):
    """``is_on_top``: at least ``number`` of the objects are on any of the receptacles."""

    function: Literal["is_on_top"]
    args: _PlacementArgs


class Inside(_Strict):
    """``is_inside``: at least ``number`` of the objects are within any of the receptacles."""

    function: Literal["is_inside"]
    args: _PlacementArgs


class InRoom(_Strict):
    """``is_in_room``: at least ``number`` of the objects are in any of the rooms."""

    function: Literal["is_in_room"]
    args: _RoomArgs


class OnFloor(_Strict):
    """``is_on_floor``: at least ``number`` of the objects are on a floor."""

    function: Literal["is_on_floor"]
    args: _FloorArgs


class NextTo(_Strict):
    """``is_next_to``: at least ``number`` of the a-entities are next to a b-entity."""

    function: Literal["is_next_to"]
    args: _NextToArgs


class StateProp(_Strict):
    """A state proposition (``is_clean``, ``is_dirty``, ``is_filled``, ...)."""

    function: Literal[
        "is_clean", "is_dirty", "is_filled", "is_empty", "is_powered_on", "is_powered_off"
    ]
    args: _StateArgs


AnyProposition = OnTop | Inside | InRoom | OnFloor | NextTo | StateProp
"""Any proposition model (for type hints); files use the discriminated :data:`Proposition`."""

Proposition = Annotated[AnyProposition, Field(discriminator="function")]


# --- dependencies and constraints -----------------------------------------------------


class Dependency(_Strict):
    """When some propositions are checked at all, relative to others (PARTNR)."""

    proposition_indices: list[Int] = Field(min_length=1, max_length=MAX_ITEMS)
    depends_on: list[Int] = Field(min_length=1, max_length=MAX_ITEMS)
    relation_type: Literal[
        "while_satisfied", "after_satisfied", "after_unsatisfied", "before_satisfied"
    ]
    dependency_mode: Literal["all", "any"] = "all"


class _TemporalArgs(_Strict):
    dag_edges: list[tuple[Int, Int]] = Field(default_factory=list, max_length=MAX_ITEMS)


class _ArgConstraintArgs(_Strict):
    """Same/DifferentArg arguments: one arg name per proposition index.

    PARTNR's constructors refuse lists of different lengths (partnr-planner
    ``habitat_llm/agent/env/evaluation/evaluation_functions.py:171-172``, :261-262), so a
    single name given for several indices is repeated on loading and stored in full.
    """

    proposition_indices: list[int] = Field(min_length=2)
    arg_names: list[str] = Field(min_length=1, max_length=MAX_ITEMS)

    @model_validator(mode="before")
    @classmethod
    def _repeat_one_name(cls, data: object) -> object:
        if isinstance(data, dict):
            names, indices = data.get("arg_names"), data.get("proposition_indices")
            if isinstance(names, list) and isinstance(indices, list) and len(names) == 1:
                return {**data, "arg_names": names * len(indices)}
        return data

    @model_validator(mode="after")
    def _aligned(self) -> _ArgConstraintArgs:
        if len(self.arg_names) != len(self.proposition_indices):
            raise FieldError("arg_names", "give one arg name, or one per proposition index")
        return self

    def arg_for(self, position: int) -> str:
        """The argument name that applies to the ``position``-th proposition."""
        return self.arg_names[position]


class _TerminalArgs(_Strict):
    proposition_indices: list[Int] = Field(min_length=1, max_length=MAX_ITEMS)


class TemporalConstraint(_Strict):
    """A proposition must first hold strictly after all its DAG ancestors first held."""

    type: Literal["TemporalConstraint"]
    args: _TemporalArgs


class SameArgConstraint(_Strict):
    """The propositions must be satisfied with the same value of the named argument."""

    type: Literal["SameArgConstraint"]
    args: _ArgConstraintArgs


class DifferentArgConstraint(_Strict):
    """The propositions must be satisfied with pairwise different values of the argument."""

    type: Literal["DifferentArgConstraint"]
    args: _ArgConstraintArgs


class TerminalSatisfactionConstraint(_Strict):
    """The propositions must still hold at the end of the episode."""

    type: Literal["TerminalSatisfactionConstraint"]
    args: _TerminalArgs


Constraint = Annotated[
    TemporalConstraint
    | SameArgConstraint
    | DifferentArgConstraint
    | TerminalSatisfactionConstraint,
    Field(discriminator="type"),
]


class Evaluation(_Strict):
    """Propositions, dependencies and constraints, with index checks."""

    propositions: list[Proposition] = Field(min_length=1, max_length=MAX_ITEMS)
    dependencies: list[Dependency] = Field(default_factory=list, max_length=MAX_ITEMS)
    constraints: list[Constraint] = Field(default_factory=list, max_length=MAX_ITEMS)

    @model_validator(mode="after")
    def _indices(self) -> Evaluation:
        n = len(self.propositions)

        def check(field: str, indices: list[int]) -> None:
            for i in indices:
                if not 0 <= i < n:
                    raise FieldError(field, f"proposition index {i} is out of range 0..{n - 1}")

        for k, dep in enumerate(self.dependencies):
            check(f"dependencies.{k}", dep.proposition_indices + dep.depends_on)
        # A proposition checked only once another is, which waits for the first: never checked.
        edges = [
            (d, p)
            for dep in self.dependencies
            for d in dep.depends_on
            for p in dep.proposition_indices
        ]
        _check_acyclic("dependencies", n, edges, "dependency")
        for k, con in enumerate(self.constraints):
            field = f"constraints.{k}.args"
            if isinstance(con, TemporalConstraint):
                check(field, [i for edge in con.args.dag_edges for i in edge])
                _check_acyclic(field, n, con.args.dag_edges, "dag edge")
            else:
                check(field, con.args.proposition_indices)
        return self


def _check_acyclic(field: str, n: int, edges: list[tuple[int, int]], what: str) -> None:
    """Refuse a loop or a cycle among ``edges`` (``what`` names them in the message)."""
    children: dict[int, list[int]] = {i: [] for i in range(n)}
    for a, b in edges:
        if a == b:
            raise FieldError(field, f"{what} [{a}, {b}] is a loop")
        children[a].append(b)
    state = [0] * n  # 0 new, 1 on stack, 2 done
    for root in range(n):
        if state[root]:
            continue
        # Iterative depth-first search: no recursion limit on a long chain.
        stack = [(root, iter(children[root]))]
        state[root] = 1
        while stack:
            node, todo = stack[-1]
            nxt = next(todo, None)
            if nxt is None:
                state[node] = 2
                stack.pop()
            elif state[nxt] == 1:
                plural = "dag_edges" if what == "dag edge" else "dependencies"
                raise FieldError(field, f"{plural} contain a cycle")
            elif state[nxt] == 0:
                state[nxt] = 1
                stack.append((nxt, iter(children[nxt])))


class Episode(_Strict):
    """One task in one scene: objects, agent starts, instruction and evaluation."""

    episode_id: SafeId
    scene_id: SafeId
    instruction: str = Field(min_length=1)
    objects: list[ObjectSpec] = Field(min_length=1, max_length=MAX_ITEMS)
    next_to: list[tuple[str, str]] = Field(default_factory=list, max_length=MAX_ITEMS)
    open: dict[str, Bool] = Field(default_factory=dict)
    agents: dict[Literal["agent_0", "agent_1"], Point]
    evaluation: Evaluation

    @model_validator(mode="after")
    def _check(self) -> Episode:
        ids = [o.id for o in self.objects]
        seen: set[str] = set()
        for k, oid in enumerate(ids):
            if oid in seen:
                raise FieldError(f"objects.{k}.id", f"object id {oid!r} is used twice")
            seen.add(oid)
        for k, (a, b) in enumerate(self.next_to):
            for name in (a, b):
                if name not in seen:
                    raise FieldError(f"next_to.{k}", f"unknown object {name!r}")
        if set(self.agents) != {"agent_0", "agent_1"}:
            raise FieldError("agents", "give a start for both agent_0 and agent_1")
        return self

    @cached_property
    def object_by_id(self) -> dict[str, ObjectSpec]:
        """Objects by id."""
        return {o.id: o for o in self.objects}

    @cached_property
    def categories(self) -> tuple[str, ...]:
        """PARTNR's task categories, derived from the evaluation (never stored)."""
        return categories_of(self.evaluation)

    def dump_line(self) -> str:
        """The episode as one compact JSON line (the episodes.jsonl form)."""
        return self.model_dump_json(exclude_defaults=False)


def categories_of(evaluation: Evaluation) -> tuple[str, ...]:
    """PARTNR's categories of a task, derived from its evaluation.

    Spatial: has is_next_to; temporal: a TemporalConstraint with an edge; heterogeneous:
    any state proposition; constraint_free: none of these. A task can be in several.
    """
    funcs = {p.function for p in evaluation.propositions}
    out = []
    if "is_next_to" in funcs:
        out.append("spatial")
    if any(isinstance(c, TemporalConstraint) and c.args.dag_edges for c in evaluation.constraints):
        out.append("temporal")
    if funcs & set(STATE_FUNCTIONS):
        out.append("heterogeneous")
    return tuple(out) if out else ("constraint_free",)


def load_episodes(path: Path | str) -> list[Episode]:
    """Load every episode of a JSONL file, validated; errors name file, line, field, reason."""
    from cpartnr.io import iter_jsonl_models

    return list(iter_jsonl_models(Episode, path))
