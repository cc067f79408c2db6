"""An evaluation says itself in words (like BabyAI's instructions), for ``cpartnr tasks show``.

Each proposition, dependency and constraint becomes one short English sentence built
from its arguments only (no scene lookup), e.g. ``cup_0 is on table_5`` or
``at least 2 of cup_0, cup_1, plate_2 are on the same one of table_5, shelf_4``.
"""

from __future__ import annotations

from collections.abc import Sequence

from cpartnr.tasks.models import (
    AnyProposition,
    Constraint,
    Dependency,
    Evaluation,
    InRoom,
    Inside,
    NextTo,
    OnFloor,
    OnTop,
    SameArgConstraint,
    TemporalConstraint,
    TerminalSatisfactionConstraint,
)

_STATE_WORDS = {
    "is_clean": "clean",
    "is_dirty": "dirty",
    "is_filled": "filled",
    "is_empty": "empty",
    "is_powered_on": "powered on",
    "is_powered_off": "powered off",
}
_ARG_WORDS = {
    "object_handles": "object",
    "receptacle_handles": "receptacle",
    "room_ids": "room",
    "entity_handles_a": "first entity",
    "entity_handles_b": "second entity",
}


def _and(names: Sequence[str]) -> str:
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} and {names[-1]}"


def _subject(handles: Sequence[str], number: int) -> tuple[str, bool]:
    """The subject of the sentence and whether it is plural."""
    names = list(dict.fromkeys(handles))
    if len(names) == 1:
        return names[0], False
    if number == 1:
        return f"one of {', '.join(names)}", False
    if number >= len(names):
        return _and(names), True
    return f"at least {number} of {', '.join(names)}", True


def _targets(targets: Sequence[str], same: bool, plural: bool) -> str:
    names = list(dict.fromkeys(targets))
    if len(names) == 1:
        return names[0]
    if same and plural:
        return f"the same one of {', '.join(names)}"
    return " or ".join(names)


def describe_proposition(prop: AnyProposition) -> str:
    """One proposition in words, e.g. ``cup_0 is on table_5``."""
    if isinstance(prop, NextTo):
        a = prop.args
        subject, plural = _subject(a.entity_handles_a, a.number)
        where = _targets(a.entity_handles_b, a.is_same_b, plural)
        return f"{subject} {'are' if plural else 'is'} next to {where}"
    subject, plural = _subject(prop.args.object_handles, prop.args.number)
    verb = "are" if plural else "is"
    if isinstance(prop, OnTop | Inside):
        where = _targets(prop.args.receptacle_handles, prop.args.is_same_receptacle, plural)
        return f"{subject} {verb} {'on' if isinstance(prop, OnTop) else 'inside'} {where}"
    if isinstance(prop, InRoom):
        return f"{subject} {verb} in {_targets(prop.args.room_ids, prop.args.is_same_room, plural)}"
    if isinstance(prop, OnFloor):
        return f"{subject} {verb} on the floor"
    return f"{subject} {verb} {_STATE_WORDS[prop.function]}"


def _propositions(indices: Sequence[int], quantifier: str) -> str:
    unique = list(dict.fromkeys(indices))
    if len(unique) == 1:
        return f"proposition {unique[0]}"
    return f"{quantifier} of propositions {', '.join(str(i) for i in unique)}"


def describe_dependency(dep: Dependency) -> str:
    """One dependency in words, e.g. ``proposition 1 is checked only while proposition 0 holds``."""
    targets = list(dict.fromkeys(dep.proposition_indices))
    subject = (
        f"proposition {targets[0]} is"
        if len(targets) == 1
        else f"propositions {', '.join(str(i) for i in targets)} are"
    )
    deps = _propositions(dep.depends_on, "each" if dep.dependency_mode == "all" else "one")
    when = {
        "while_satisfied": f"only while {deps} holds",
        "after_satisfied": f"only once {deps} has held",
        "after_unsatisfied": f"only once {deps} has held and then stopped holding",
        "before_satisfied": f"only until {deps} first holds",
    }[dep.relation_type]
    return f"{subject} checked {when}"


def _listed(indices: Sequence[int]) -> str:
    unique = list(dict.fromkeys(indices))
    if len(unique) == 1:
        return f"proposition {unique[0]}"
    return f"propositions {_and([str(i) for i in unique])}"


def describe_constraint(con: Constraint) -> str:
    """One constraint in words, e.g. ``proposition 0 must be satisfied before proposition 1``."""
    if isinstance(con, TemporalConstraint):
        if not con.args.dag_edges:
            return "no order is required"
        return "; ".join(
            f"proposition {a} must be satisfied before proposition {b}"
            for a, b in con.args.dag_edges
        )
    listed = _listed(con.args.proposition_indices)
    if isinstance(con, TerminalSatisfactionConstraint):
        return f"{listed} must still hold at the end"
    names = list(dict.fromkeys(con.args.arg_names))
    what = " / ".join(_ARG_WORDS.get(n, n) for n in names)
    if isinstance(con, SameArgConstraint):
        return f"{listed} must be satisfied with the same {what}"
    return f"{listed} must each be satisfied with a different {what}"


def describe_evaluation(evaluation: Evaluation) -> list[str]:
    """The whole evaluation in words: numbered propositions, then dependencies, then constraints."""
    lines = [f"{i}. {describe_proposition(p)}" for i, p in enumerate(evaluation.propositions)]
    lines += [describe_dependency(d) for d in evaluation.dependencies]
    lines += [describe_constraint(c) for c in evaluation.constraints]
    return lines
