"""Two runs side by side (``cpartnr report A --vs B``).

Each agent kind and condition found in both runs is compared on the episodes both runs
finished (paired by episode id), with the same tests as Table 1: exact McNemar on
success, paired permutation tests on completion and sim steps.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from cpartnr.report.load import ORACLE
from cpartnr.report.stats import derive_seed, mcnemar_exact, paired_permutation_test
from cpartnr.report.tables import cell, conditions, ok_rows, paired

if TYPE_CHECKING:
    import pandas as pd

    from cpartnr.report.doc import Section


def _keys(df: pd.DataFrame) -> list[tuple[str, str]]:
    kinds = sorted(df["agents"].unique(), key=lambda a: (a == ORACLE, a))
    return [
        (str(a), c)
        for a in kinds
        for c in ([ORACLE] if a == ORACLE else conditions(df[df["agents"] == a]))
    ]


def _mean(values: pd.Series) -> float:
    return float(values.mean()) if len(values) else math.nan


def _compare_cell(
    a: pd.DataFrame, b: pd.DataFrame, seed: int, key: tuple[str, str]
) -> dict[str, object]:
    pa, pb = paired(a, b)
    steps = "makespan_steps" if key[0] == ORACLE else "sim_steps"
    return {
        "n_a": len(a),
        "n_b": len(b),
        "n_pairs": len(pa),
        "success_a": _mean(pa["success"]),
        "success_b": _mean(pb["success"]),
        "success_p": mcnemar_exact(pa["success"], pb["success"]).p_value,
        "completion_a": _mean(pa["percent_complete"]),
        "completion_b": _mean(pb["percent_complete"]),
        "completion_p": paired_permutation_test(
            pa["percent_complete"], pb["percent_complete"], seed=derive_seed(seed, *key, "vc")
        ),
        "sim_steps_a": _mean(pa[steps].dropna()),
        "sim_steps_b": _mean(pb[steps].dropna()),
        "sim_steps_p": paired_permutation_test(
            pa[steps].fillna(0), pb[steps].fillna(0), seed=derive_seed(seed, *key, "vs")
        ),
    }


def compare_runs(a: pd.DataFrame, b: pd.DataFrame, *, seed: int = 0) -> pd.DataFrame:
    """Run A against run B per agent kind and condition present in both (``*_a``, ``*_b``).

    Only rows with ``status: ok`` count; means are over the shared episodes.
    """
    import pandas as pd

    ok_a, ok_b = ok_rows(a), ok_rows(b)
    in_b = set(_keys(ok_b))
    rows = [
        {
            "agents": agents,
            "condition": cond,
            **_compare_cell(
                cell(ok_a, agents, cond), cell(ok_b, agents, cond), seed, (agents, cond)
            ),
        }
        for agents, cond in _keys(ok_a)
        if (agents, cond) in in_b
    ]
    return pd.DataFrame(rows)


def comparison_section(cmp: pd.DataFrame, name_a: str, name_b: str) -> Section:
    """The comparison of run A with run B as a report section."""
    from cpartnr.report.doc import Para, Section, Table, num, pval

    if cmp.empty:
        return Section(
            "comparison",
            f"Comparison: {name_a} vs {name_b}",
            [Para("The two runs share no agent kind and condition.")],
        )
    rows = [
        [
            str(r["agents"]),
            str(r["condition"]),
            f"{r['n_pairs']} ({r['n_a']} / {r['n_b']})",
            f"{num(r['success_a'], 3)} / {num(r['success_b'], 3)}",
            pval(r["success_p"]),
            f"{num(r['completion_a'], 3)} / {num(r['completion_b'], 3)}",
            pval(r["completion_p"]),
            f"{num(r['sim_steps_a'])} / {num(r['sim_steps_b'])}",
            pval(r["sim_steps_p"]),
        ]
        for _, r in cmp.iterrows()
    ]
    headers = [
        "Agents",
        "Condition",
        "pairs (A / B)",
        "Success A / B",
        "p",
        "Completion A / B",
        "p",
        "Sim steps A / B",
        "p",
    ]
    caption = (
        f"A = {name_a}, B = {name_b}; means over the episodes both runs finished; p: exact "
        "McNemar (success), paired permutation (completion, sim steps; the oracle's best plan)."
    )
    table = Table(headers, rows, caption, "tables/comparison.csv")
    return Section("comparison", f"Comparison: {name_a} vs {name_b}", [table])
