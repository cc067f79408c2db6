"""PARTNR's constraints, judged over the unrolled units (docs/semantics.md, "Evaluation").

Each constraint is judged on its own, from what was recorded over the episode
(:class:`Records`), as PARTNR's ``__call__`` methods do (partnr-planner
``habitat_llm/agent/env/evaluation/evaluation_functions.py``); a unit invalidated by any
constraint does not count (:620-669):

- ``TemporalConstraint`` (:412-443): a unit with ancestors counts only if every ancestor
  was satisfied and its own first satisfaction is strictly later than the latest of theirs.
- ``TerminalSatisfactionConstraint`` (:484-499): a listed unit that was satisfied must be
  true in the final *evaluated* state (a unit gated off there is false).
- ``SameArgConstraint`` (:191-230): the satisfied listed units, sorted by first satisfaction
  (ties: the listed order); the value of the earliest at its first satisfaction is the
  pivot; a later one whose first-satisfaction value does not match it is invalid.
- ``DifferentArgConstraint`` (:300-344): the same order; a later one whose value matches
  any value seen before it (valid or not) is invalid.

Two values *match* when equal; with the ``samearg_char_sets`` rule, when they share a
character (PARTNR's slip, :98-109).
"""

from __future__ import annotations

from dataclasses import dataclass

from cpartnr.tasks.models import DifferentArgConstraint, Evaluation, SameArgConstraint
from cpartnr.tasks.unroll import ArgCheck, EvaluationRules, Plan


@dataclass(frozen=True)
class Records:
    """What the constraints read about each unit, at result time.

    Attributes:
        satisfied_at: the step of the unit's first satisfaction (None: never).
        values: argument name -> the unit's value at its first satisfaction.
        final: the unit's evaluated truth in the final state.
    """

    satisfied_at: list[int | None]
    values: list[dict[str, str]]
    final: list[bool]


def arg_constrained(evaluation: Evaluation) -> dict[int, set[str]]:
    """Proposition index -> the argument names a Same/DifferentArg constraint reads."""
    out: dict[int, set[str]] = {}
    for con in evaluation.constraints:
        if isinstance(con, SameArgConstraint | DifferentArgConstraint):
            for pos, i in enumerate(con.args.proposition_indices):
                out.setdefault(i, set()).add(con.args.arg_for(pos))
    return out


def invalidated(plan: Plan, records: Records, rules: EvaluationRules) -> list[bool]:
    """Per unit, whether some constraint invalidates it."""
    bad = [False] * len(plan.units)
    sat = records.satisfied_at
    for dag in plan.temporal:
        for u, ancestors in dag.items():
            if not ancestors:
                continue
            firsts = [sat[a] for a in ancestors]
            mine = sat[u]
            if (
                any(f is None for f in firsts)
                or mine is None
                or mine <= max(f for f in firsts if f is not None)
            ):
                bad[u] = True
    for listed in plan.terminal:
        for u in listed:
            if sat[u] is not None and not records.final[u]:
                bad[u] = True
    for check in plan.arg_checks:
        for u in _arg_losers(check, records, rules.samearg_char_sets):
            bad[u] = True
    return bad


def _match(v1: str, v2: str, char_sets: bool) -> bool:
    return bool(set(v1) & set(v2)) if char_sets else v1 == v2


def _arg_losers(check: ArgCheck, records: Records, char_sets: bool) -> list[int]:
    sat = records.satisfied_at
    done = [(u, arg) for u, arg in check.members if sat[u] is not None]
    if len(done) < 2:
        return []
    done.sort(key=lambda m: sat[m[0]] or 0)  # stable: ties keep the listed order
    first, arg = done[0]
    seen = [records.values[first][arg]]
    losers: list[int] = []
    for u, arg in done[1:]:
        value = records.values[u][arg]
        if check.different:
            if any(_match(value, v, char_sets) for v in seen):
                losers.append(u)
            seen.append(value)
        elif not _match(value, seen[0], char_sets):
            losers.append(u)
    return losers
