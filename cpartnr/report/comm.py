"""Communication diagnostics: what was sent, what arrived, why the rest was lost.

Counts come from the ``messages`` field of each result line (both agents together), so
they need no event log. Only ``status: ok`` rows count.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from cpartnr.report.load import CATEGORIES, ORACLE
from cpartnr.report.tables import CONDITION_ORDER, ok_rows

if TYPE_CHECKING:
    import pandas as pd

DIALOGUE_BINS: tuple[tuple[str, int, float], ...] = (
    ("0", 0, 0),
    ("1", 1, 1),
    ("2", 2, 2),
    ("3", 3, 3),
    ("4", 4, 4),
    ("5-9", 5, 9),
    ("10+", 10, math.inf),
)
"""Bins of the dialogue length distribution: (label, lowest, highest) utterances."""


def _agent_rows(df: pd.DataFrame) -> pd.DataFrame:
    ok = ok_rows(df)
    return ok[ok["agents"] != ORACLE]


def _ordered(frame: pd.DataFrame, *extra: str) -> pd.DataFrame:
    if frame.empty:
        return frame
    order = {c: i for i, c in enumerate(CONDITION_ORDER)}
    frame = frame.assign(_o=frame["condition"].map(lambda c: order.get(c, len(order))))
    return frame.sort_values(["agents", "_o", "condition", *extra]).drop(columns="_o")


def failure_reasons(df: pd.DataFrame) -> list[str]:
    """Every reason a message failed for anywhere in the run, sorted."""
    reasons: set[str] = set()
    for counts in _agent_rows(df)["messages_failed_by_reason"]:
        reasons.update(counts)
    return sorted(reasons)


def _summary(sub: pd.DataFrame, reasons: list[str]) -> dict[str, object]:
    attempted = int(sub["messages_attempted"].sum())
    delivered = int(sub["messages_delivered"].sum())
    talk = sub.loc[sub["communicated"], "dialogue_length"]
    by_reason = {r: 0 for r in reasons}
    for counts in sub["messages_failed_by_reason"]:
        for reason, n in counts.items():
            by_reason[reason] = by_reason.get(reason, 0) + int(n)
    return {
        "n": len(sub),
        "comm_rate": float(sub["communicated"].mean()) if len(sub) else math.nan,
        "attempted": attempted,
        "attempted_per_episode": float(sub["messages_attempted"].mean()) if len(sub) else math.nan,
        "delivered": delivered,
        "failed": int(sub["messages_failed"].sum()),
        "delivery_rate": delivered / attempted if attempted else math.nan,
        **{f"failed_{r}": by_reason[r] for r in reasons},
        "wake_ups": int(sub["wake_ups"].sum()),
        "dialogue_length_mean": float(talk.mean()) if len(talk) else math.nan,
        "dialogue_length_sd": float(talk.std(ddof=1)) if len(talk) > 1 else math.nan,
        "dialogue_length_max": int(talk.max()) if len(talk) else 0,
    }


def by_condition(df: pd.DataFrame) -> pd.DataFrame:
    """Message counts per agent kind and condition (``failed_<reason>`` per reason)."""
    import pandas as pd

    reasons = failure_reasons(df)
    rows = [
        {"agents": a, "condition": c, **_summary(sub, reasons)}
        for (a, c), sub in _agent_rows(df).groupby(["agents", "condition"], sort=False)
    ]
    return _ordered(pd.DataFrame(rows))


def by_category(df: pd.DataFrame) -> pd.DataFrame:
    """Message counts per agent kind, condition and task category."""
    import pandas as pd

    reasons = failure_reasons(df)
    rows = []
    for (a, c), sub in _agent_rows(df).groupby(["agents", "condition"], sort=False):
        for cat in CATEGORIES:
            part = sub[sub[f"cat_{cat}"]]
            rows.append({"agents": a, "condition": c, "category": cat, **_summary(part, reasons)})
    frame = pd.DataFrame(rows)
    if frame.empty:
        return frame
    rank = {c: i for i, c in enumerate(CATEGORIES)}
    frame["_c"] = frame["category"].map(rank)
    return _ordered(frame, "_c").drop(columns="_c")


def dialogue_distribution(df: pd.DataFrame) -> pd.DataFrame:
    """Episodes per dialogue-length bin (:data:`DIALOGUE_BINS`), per agent kind and condition."""
    import pandas as pd

    rows = []
    for (a, c), sub in _agent_rows(df).groupby(["agents", "condition"], sort=False):
        lengths = sub["dialogue_length"]
        counts = {
            label: int(((lengths >= lo) & (lengths <= hi)).sum()) for label, lo, hi in DIALOGUE_BINS
        }
        rows.append({"agents": a, "condition": c, "n": len(sub), **counts})
    return _ordered(pd.DataFrame(rows))
