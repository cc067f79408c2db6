"""PARTNR's dependencies and constraints (semantics.md, "Evaluation").

A *dependency* gates when a proposition is checked at all; it reads the raw truth of
the propositions it depends on (does it hold in the state, ignoring their own gates):

- ``while_satisfied``: open while they hold now;
- ``after_satisfied``: open once they have first held, at an earlier or the same update;
- ``after_unsatisfied``: open once they have held and then stopped holding;
- ``before_satisfied``: open until they have first held (closed at that very update).

"They" means each of them (``dependency_mode: all``) or one of them (``any``): with
``all``, ``before_satisfied`` stays open until the last of them has held; with ``any``,
it closes as soon as one has.

A *constraint* invalidates propositions when the result is computed, from what was
recorded over the episode (:class:`Records`). An invalidated proposition counts 0 units.

- ``TemporalConstraint``: for each edge ``(a, b)``, ``b`` counts only if the step of its
  last recorded unit (its first satisfaction, when complete) is strictly greater than the
  first satisfaction step of every ancestor of ``b``; an ancestor never satisfied also
  invalidates it.
- ``TerminalSatisfactionConstraint``: the listed propositions must hold (all units) at
  the final update.
- ``SameArgConstraint``: the value of the named argument shared by the most listed
  propositions (over every value each was satisfied with; ties: the smallest) is kept;
  the propositions without it are invalidated.
- ``DifferentArgConstraint``: a maximum matching of the listed propositions to pairwise
  different values; the unmatched ones (higher indices first) are invalidated.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from cpartnr.tasks.models import (
    DifferentArgConstraint,
    Evaluation,
    SameArgConstraint,
    TemporalConstraint,
    TerminalSatisfactionConstraint,
)


@dataclass(frozen=True, slots=True)
class Gate:
    """One dependency as plain data: a relation over the propositions it depends on."""

    relation: str
    all_of: bool
    depends_on: tuple[int, ...]

    def is_open(
        self,
        holds_now: Sequence[bool],
        first_held: Sequence[int | None],
        released: Sequence[int | None],
    ) -> bool:
        """Whether the gate is open, from each proposition's running summary.

        Args:
            holds_now: whether each proposition holds at this update.
            first_held: the first update at which each held (None: never yet).
            released: the first update at which each stopped holding after having held.
        """
        rel = self.relation
        if rel == "while_satisfied":
            events = (holds_now[d] for d in self.depends_on)
        elif rel == "after_unsatisfied":
            events = (released[d] is not None for d in self.depends_on)
        else:
            events = (first_held[d] is not None for d in self.depends_on)
        return self._combine(events)

    def _combine(self, events: Iterable[bool]) -> bool:
        """Join the per-proposition events by the mode; before_satisfied is their negation."""
        happened = all(events) if self.all_of else any(events)
        return not happened if self.relation == "before_satisfied" else happened

    def is_open_in_history(self, history: Sequence[Sequence[bool]], update: int) -> bool:
        """Whether the gate is open at ``update``, from the full truth history (from scratch).

        Args:
            history: ``history[p][u]`` is whether proposition ``p`` held at update ``u``.
            update: the update to decide.
        """
        return self._combine(
            _event(self.relation, history[d][: update + 1]) for d in self.depends_on
        )


def _event(relation: str, past: Sequence[bool]) -> bool:
    """Whether one depended-on proposition's event has happened, from its truth up to now."""
    if relation == "while_satisfied":
        return past[-1]
    if relation == "after_satisfied":
        return any(past)
    if relation == "after_unsatisfied":
        held = False
        for now in past:
            if held and not now:
                return True
            held = held or now
        return False
    return any(past)


def gates_of(evaluation: Evaluation) -> list[tuple[Gate, ...]]:
    """Per proposition, the gates that must all be open for it to be checked."""
    out: list[list[Gate]] = [[] for _ in evaluation.propositions]
    for dep in evaluation.dependencies:
        gate = Gate(dep.relation_type, dep.dependency_mode == "all", tuple(dep.depends_on))
        for i in dict.fromkeys(dep.proposition_indices):
            out[i].append(gate)
    return [tuple(g) for g in out]


# --- constraints ----------------------------------------------------------------------


@dataclass(frozen=True)
class Records:
    """What the constraints read about each proposition, at result time.

    Attributes:
        unit_steps: the steps at which units 1, 2, ... were first satisfied.
        first_satisfied: the step at which all its units held (None: never).
        values: argument name -> every value it was satisfied with over the episode.
        final_holds: whether it holds in the final state.
    """

    unit_steps: list[list[int]]
    first_satisfied: list[int | None]
    values: list[dict[str, frozenset[str]]]
    final_holds: list[bool]


def arg_constrained(evaluation: Evaluation) -> dict[int, set[str]]:
    """Proposition index -> the argument names a Same/DifferentArg constraint reads."""
    out: dict[int, set[str]] = {}
    for con in evaluation.constraints:
        if isinstance(con, SameArgConstraint | DifferentArgConstraint):
            for pos, i in enumerate(con.args.proposition_indices):
                out.setdefault(i, set()).add(con.args.arg_for(pos))
    return out


def invalidated(evaluation: Evaluation, records: Records) -> list[bool]:
    """Per proposition, whether some constraint invalidates it.

    Each constraint is judged on the raw records, independently of the others.
    """
    bad = [False] * len(evaluation.propositions)
    for con in evaluation.constraints:
        if isinstance(con, TemporalConstraint):
            losers = _temporal(con.args.dag_edges, records)
        elif isinstance(con, TerminalSatisfactionConstraint):
            losers = {i for i in con.args.proposition_indices if not records.final_holds[i]}
        elif isinstance(con, SameArgConstraint):
            losers = _same_arg(_arg_values(con, records))
        else:
            losers = _different_arg(_arg_values(con, records))
        for i in losers:
            bad[i] = True
    return bad


def _ancestors(edges: Sequence[tuple[int, int]]) -> dict[int, set[int]]:
    parents: dict[int, set[int]] = {}
    for a, b in edges:
        parents.setdefault(b, set()).add(a)
    out: dict[int, set[int]] = {}

    def visit(node: int) -> set[int]:
        if node not in out:
            found: set[int] = set()
            for p in parents.get(node, ()):
                found |= {p} | visit(p)
            out[node] = found
        return out[node]

    for node in parents:
        visit(node)
    return out


def _temporal(edges: Sequence[tuple[int, int]], records: Records) -> set[int]:
    """Propositions whose (last recorded unit's) step is not after every ancestor's first."""
    losers: set[int] = set()
    for b, ancestors in _ancestors(edges).items():
        units = records.unit_steps[b]
        if not units:
            continue
        step = units[-1]
        for a in ancestors:
            first = records.first_satisfied[a]
            if first is None or step <= first:
                losers.add(b)
    return losers


def _arg_values(
    con: SameArgConstraint | DifferentArgConstraint, records: Records
) -> list[tuple[int, frozenset[str]]]:
    """(proposition index, the values of its constrained argument), in the listed order."""
    out: list[tuple[int, frozenset[str]]] = []
    for pos, i in enumerate(con.args.proposition_indices):
        out.append((i, records.values[i].get(con.args.arg_for(pos), frozenset())))
    return out


def _same_arg(entries: list[tuple[int, frozenset[str]]]) -> set[int]:
    """Keep the propositions sharing the most common value (ties: smallest value)."""
    support: dict[str, int] = {}
    for _, values in entries:
        for v in values:
            support[v] = support.get(v, 0) + 1
    if not support:
        return {i for i, _ in entries}
    chosen = min(support, key=lambda v: (-support[v], v))
    return {i for i, values in entries if chosen not in values}


def _different_arg(entries: list[tuple[int, frozenset[str]]]) -> set[int]:
    """A maximum matching of propositions to distinct values; the unmatched lose.

    Propositions are tried in increasing index (Kuhn's augmenting paths never unmatch a
    matched one), so when not all can be matched, the higher indices lose.
    """
    owner: dict[str, int] = {}  # value -> position in ``entries``
    order = sorted(range(len(entries)), key=lambda k: entries[k][0])

    def augment(k: int, seen: set[str]) -> bool:
        for v in sorted(entries[k][1]):
            if v in seen:
                continue
            seen.add(v)
            if v not in owner or augment(owner[v], seen):
                owner[v] = k
                return True
        return False

    matched = {k for k in order if augment(k, set())}
    return {entries[k][0] for k in range(len(entries)) if k not in matched}
