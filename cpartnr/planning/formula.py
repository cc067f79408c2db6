"""A tiny propositional formula over ground PDDL atoms, simplified as it is built.

The goal compiler writes PARTNR's propositions as these formulas (plain data, easy to
test); :mod:`cpartnr.planning.compile` turns them into unified-planning expressions.
``TRUE`` is the empty conjunction and ``FALSE`` the empty disjunction.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Atom:
    """A ground atom such as ``(on cup_0 table_5)``."""

    predicate: str
    args: tuple[str, ...]

    def __str__(self) -> str:
        return f"({' '.join((self.predicate, *self.args))})"


@dataclass(frozen=True, slots=True)
class Not:
    """The negation of a formula."""

    arg: Formula

    def __str__(self) -> str:
        return f"(not {self.arg})"


@dataclass(frozen=True, slots=True)
class And:
    """A conjunction; ``And(())`` is true."""

    args: tuple[Formula, ...]

    def __str__(self) -> str:
        return "(and " + " ".join(map(str, self.args)) + ")" if self.args else "true"


@dataclass(frozen=True, slots=True)
class Or:
    """A disjunction; ``Or(())`` is false."""

    args: tuple[Formula, ...]

    def __str__(self) -> str:
        return "(or " + " ".join(map(str, self.args)) + ")" if self.args else "false"


Formula = Atom | Not | And | Or
TRUE: Formula = And(())
FALSE: Formula = Or(())


def conj(items: Iterable[Formula]) -> Formula:
    """The conjunction of ``items``: flattened, deduplicated, FALSE if any item is FALSE."""
    out: dict[Formula, None] = {}
    for item in items:
        if item == FALSE:
            return FALSE
        for part in item.args if isinstance(item, And) else (item,):
            out[part] = None
    return _single(And(tuple(out)))


def disj(items: Iterable[Formula]) -> Formula:
    """The disjunction of ``items``: flattened, deduplicated, TRUE if any item is TRUE."""
    out: dict[Formula, None] = {}
    for item in items:
        if item == TRUE:
            return TRUE
        for part in item.args if isinstance(item, Or) else (item,):
            out[part] = None
    return _single(Or(tuple(out)))


def neg(item: Formula) -> Formula:
    """The negation of ``item`` (double negations and constants folded)."""
    if item == TRUE:
        return FALSE
    if item == FALSE:
        return TRUE
    if isinstance(item, Not):
        return item.arg
    return Not(item)


def _single(f: And | Or) -> Formula:
    return f.args[0] if len(f.args) == 1 else f


def atoms(f: Formula) -> set[Atom]:
    """Every atom the formula mentions."""
    if isinstance(f, Atom):
        return {f}
    if isinstance(f, Not):
        return atoms(f.arg)
    out: set[Atom] = set()
    for part in f.args:
        out |= atoms(part)
    return out


def evaluate(f: Formula, true_atom: Callable[[Atom], bool]) -> bool:
    """The truth of ``f`` when ``true_atom`` says which atoms hold."""
    if isinstance(f, Atom):
        return true_atom(f)
    if isinstance(f, Not):
        return not evaluate(f.arg, true_atom)
    if isinstance(f, And):
        return all(evaluate(p, true_atom) for p in f.args)
    return any(evaluate(p, true_atom) for p in f.args)


def is_literal_conjunction(f: Formula) -> bool:
    """Whether ``f`` is an atom, a negated atom or a conjunction of those (a plain goal)."""
    parts = f.args if isinstance(f, And) else (f,)
    return all(
        isinstance(p, Atom) or (isinstance(p, Not) and isinstance(p.arg, Atom)) for p in parts
    )
