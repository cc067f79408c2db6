"""Table 1, the Figure 3 data and the oracle gap, as numeric frames (saved as CSV).

Every rate carries a seeded 95% bootstrap interval; every condition is tested against
``no_message`` on the episodes both finished with ``status: ok`` (paired by episode id):
exact McNemar on success, a paired permutation test on completion and sim steps. Episodes
with ``status: error`` are left out (they are infrastructure failures, not task failures)
and counted separately.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from cpartnr.protocol.conditions import CONDITIONS, NO_MESSAGE, Condition, FeedbackMode
from cpartnr.protocol.conditions import FEEDBACK_MODES as _FEEDBACK_MODES
from cpartnr.report.load import CATEGORIES, ORACLE
from cpartnr.report.stats import (
    Interval,
    bootstrap_mean_ci,
    derive_seed,
    mcnemar_exact,
    paired_permutation_test,
)

if TYPE_CHECKING:
    import pandas as pd
    from numpy.typing import ArrayLike

BASELINE: Condition = NO_MESSAGE
CONDITION_ORDER: tuple[Condition, ...] = CONDITIONS
FEEDBACK_MODES: tuple[FeedbackMode, ...] = _FEEDBACK_MODES


def ok_rows(df: pd.DataFrame) -> pd.DataFrame:
    """The rows with ``status: ok`` (the only ones any statistic uses)."""
    return df[df["status"] == "ok"]


def agent_kinds(df: pd.DataFrame) -> list[str]:
    """The agent kinds of a run (every ``agents`` value but the oracle), sorted."""
    return sorted(a for a in df["agents"].unique() if a != ORACLE)


def conditions(df: pd.DataFrame) -> list[str]:
    """The run's conditions (oracle aside): the paper's five in its order, then any others."""
    present = {c for c in df["condition"].unique() if c != ORACLE}
    known = [c for c in CONDITION_ORDER if c in present]
    return known + sorted(present - set(known))


def cell(df: pd.DataFrame, agents: str, condition: str) -> pd.DataFrame:
    """The rows of one agent kind under one condition, indexed by episode id."""
    sub = df[(df["agents"] == agents) & (df["condition"] == condition)]
    return sub.set_index("episode_id")


def paired(a: pd.DataFrame, b: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Two cells (indexed by episode id) cut to their shared episodes, in one order."""
    shared = a.index.intersection(b.index).sort_values()
    return a.loc[shared], b.loc[shared]


def _rate(values: ArrayLike, seed: int, *key: str) -> Interval:
    return bootstrap_mean_ci(np.asarray(values, dtype=np.float64), seed=derive_seed(seed, *key))


def _sd(values: ArrayLike) -> float:
    arr = np.asarray(values, dtype=np.float64)
    return float(arr.std(ddof=1)) if arr.size > 1 else math.nan


def _interval_cols(prefix: str, iv: Interval) -> dict[str, float]:
    return {prefix: iv.estimate, f"{prefix}_low": iv.low, f"{prefix}_high": iv.high}


def _versus_baseline(
    sub: pd.DataFrame, base: pd.DataFrame | None, seed: int, key: tuple[str, str]
) -> dict[str, float]:
    none = {"n_pairs": math.nan, "success_p": math.nan, "completion_p": math.nan}
    if base is None:
        return {**none, "sim_steps_p": math.nan}
    a, b = paired(sub, base)
    return {
        "n_pairs": float(len(a)),
        "success_p": mcnemar_exact(a["success"], b["success"]).p_value,
        "completion_p": paired_permutation_test(
            a["percent_complete"], b["percent_complete"], seed=derive_seed(seed, *key, "c")
        ),
        "sim_steps_p": paired_permutation_test(
            a["sim_steps"], b["sim_steps"], seed=derive_seed(seed, *key, "s")
        ),
    }


def _agent_row(
    ok: pd.DataFrame, errors: int, agents: str, condition: str, seed: int
) -> dict[str, object]:
    sub = cell(ok, agents, condition)
    key = (agents, condition)
    talk = sub.loc[sub["communicated"], "dialogue_length"]
    has_channel = condition != BASELINE
    comm = _rate(sub["communicated"], seed, *key, "comm") if has_channel else None
    base = None
    if condition != BASELINE and BASELINE in set(ok.loc[ok["agents"] == agents, "condition"]):
        base = cell(ok, agents, BASELINE)
    return {
        "agents": agents,
        "condition": condition,
        "n": len(sub),
        "n_error": errors,
        "sim_steps": float(sub["sim_steps"].mean()) if len(sub) else math.nan,
        **_interval_cols("success_rate", _rate(sub["success"], seed, *key, "success")),
        **_interval_cols("completion_rate", _rate(sub["percent_complete"], seed, *key, "compl")),
        "planning_cycles_robot": float(sub["planning_cycles_robot"].mean()),
        "planning_cycles_human": float(sub["planning_cycles_human"].mean()),
        **_interval_cols("comm_rate", comm or Interval(math.nan, math.nan, math.nan)),
        "dialogue_length_mean": float(talk.mean()) if has_channel and len(talk) else math.nan,
        "dialogue_length_sd": _sd(talk) if has_channel else math.nan,
        **_versus_baseline(sub, base, seed, key),
    }


BEST_PLAN = "best plan"
LOWER_BOUND = "lower bound"
"""The oracle's two rows of Table 1 (their ``condition``), named alike everywhere."""


def _oracle_rows(df: pd.DataFrame, seed: int) -> list[dict[str, object]]:
    """The best plan (its makespan, equal to its replay) and the lower bound."""
    orc = df[df["agents"] == ORACLE]
    if orc.empty:
        return []
    ok = ok_rows(orc)
    solved = ok[ok["success"] & ok["makespan_steps"].notna()]
    steps = solved["best_plan_steps"].fillna(solved["makespan_steps"])
    bounds = ok["lower_bound_steps"].dropna()
    best = {
        "agents": ORACLE,
        "condition": BEST_PLAN,
        "n": len(ok),
        "n_error": int((orc["status"] == "error").sum()),
        "sim_steps": float(steps.mean()) if len(solved) else math.nan,
        **_interval_cols("success_rate", _rate(ok["success"], seed, ORACLE, "success")),
        "n_solved": len(solved),
        "n_optimal": int((ok["plan_status"] == "optimal").sum()),
        "replay_sim_steps": float(solved["sim_steps"].mean()) if len(solved) else math.nan,
    }
    bound = {
        "agents": ORACLE,
        "condition": LOWER_BOUND,
        "n": len(bounds),
        "n_error": 0,
        "sim_steps": float(bounds.mean()) if len(bounds) else math.nan,
    }
    return [best, bound] if len(bounds) else [best]


def error_counts(df: pd.DataFrame) -> dict[tuple[str, str], int]:
    """The number of ``status: error`` rows per (agents, condition)."""
    err = df[df["status"] == "error"]
    counts = err.groupby(["agents", "condition"]).size()
    return {(str(a), str(c)): int(n) for (a, c), n in counts.items()}


def table1(df: pd.DataFrame, *, seed: int = 0) -> pd.DataFrame:
    """Table 1 of the paper for this run: one row per agent kind and condition, then the oracle.

    Columns: ``agents, condition, n, n_error, sim_steps, success_rate(_low/_high),
    completion_rate(_low/_high), planning_cycles_robot/_human, comm_rate(_low/_high),
    dialogue_length_mean/_sd, n_pairs, success_p, completion_p, sim_steps_p``. Then the
    oracle's rows (``agents`` oracle): ``best plan``, with ``sim_steps`` = the mean makespan
    of its best plans over the ``n_solved`` episodes it solved (``n_optimal`` of them proven
    optimal), which their replays equal (``replay_sim_steps``), and its success rate; and
    ``lower bound``, the mean lower bound on sim steps over the episodes.
    """
    import pandas as pd

    ok = ok_rows(df)
    errors = error_counts(df)
    rows = [
        _agent_row(ok, errors.get((a, c), 0), a, c, seed)
        for a in agent_kinds(df)
        for c in conditions(df[df["agents"] == a])
    ]
    rows += _oracle_rows(df, seed)
    return pd.DataFrame(rows)


def _category_delta(
    a: pd.DataFrame, b: pd.DataFrame, seed: int, key: tuple[str, ...]
) -> dict[str, float]:
    diff = a["success"].to_numpy(dtype=np.float64) - b["success"].to_numpy(dtype=np.float64)
    iv = bootstrap_mean_ci(diff, seed=derive_seed(seed, *key))
    return {
        "n_pairs": float(len(a)),
        "success_mode": float(a["success"].mean()) if len(a) else math.nan,
        "success_baseline": float(b["success"].mean()) if len(b) else math.nan,
        **_interval_cols("delta", iv),
        "p_value": mcnemar_exact(a["success"], b["success"]).p_value,
    }


def figure3_data(df: pd.DataFrame, *, seed: int = 0) -> pd.DataFrame:
    """Change in success rate against ``no_message`` per task category and feedback mode.

    Paired on the episodes both conditions finished; ``delta`` is the mean paired
    difference with its bootstrap interval, ``p_value`` the exact McNemar test. One row per
    agent kind x mode x category (the four categories, then ``all``).
    """
    import pandas as pd

    ok = ok_rows(df)
    rows: list[dict[str, object]] = []
    for agents in agent_kinds(df):
        present = conditions(ok[ok["agents"] == agents])
        if BASELINE not in present:
            continue
        base = cell(ok, agents, BASELINE)
        for mode in (c for c in present if c != BASELINE):
            a, b = paired(cell(ok, agents, mode), base)
            for cat in (*CATEGORIES, "all"):
                mask = a[f"cat_{cat}"] if cat != "all" else np.ones(len(a), dtype=bool)
                stats = _category_delta(a[mask], b[mask], seed, (agents, mode, cat, "d"))
                rows.append({"agents": agents, "condition": mode, "category": cat, **stats})
    return pd.DataFrame(rows)


def oracle_gap_episodes(df: pd.DataFrame) -> pd.DataFrame:
    """Per episode and condition: the agents' sim steps over the best plan and the bound.

    Joined on episode id with the oracle's ``status: ok`` lines. ``ratio`` is defined when
    the oracle solved the episode with a positive makespan (NaN otherwise); ``ratio_bound``
    (over the lower bound) when the agents succeeded.
    """
    import pandas as pd

    ok = ok_rows(df)
    orc = ok[ok["agents"] == ORACLE].set_index("episode_id")
    agents = ok[ok["agents"] != ORACLE]
    if orc.empty or agents.empty:
        return pd.DataFrame(
            columns=[
                *("agents", "condition", "episode_id", "success", "oracle_success"),
                *("ratio", "ratio_bound"),
            ]
        )
    right = orc[["success", "makespan_steps", "lower_bound_steps"]].rename(
        columns={"success": "oracle_success", "makespan_steps": "oracle_makespan"}
    )
    cols = ["agents", "condition", "episode_id", "success", "sim_steps"]
    out = agents[cols].join(right, on="episode_id", how="inner")
    valid = out["oracle_success"] & (out["oracle_makespan"] > 0)
    out["ratio"] = np.where(valid, out["sim_steps"] / out["oracle_makespan"], np.nan)
    bounded = out["success"].astype(bool) & (out["lower_bound_steps"] > 0)
    out["ratio_bound"] = np.where(bounded, out["sim_steps"] / out["lower_bound_steps"], np.nan)
    # One order whatever order the workers finished in: the intervals resample by position.
    out = out.sort_values(["agents", "condition", "episode_id"], kind="stable")
    return out.reset_index(drop=True)


def _gap_row(sub: pd.DataFrame, seed: int, key: tuple[str, str]) -> dict[str, object]:
    a, o = sub["success"].astype(bool), sub["oracle_success"].astype(bool)
    ratio = sub["ratio"].dropna()
    won = sub.loc[sub["success"].astype(bool), "ratio"].dropna()
    bound = sub["ratio_bound"].dropna()
    return {
        "n": len(sub),
        "success_rate": float(a.mean()),
        "oracle_success_rate": float(o.mean()),
        "both": int((a & o).sum()),
        "oracle_only": int((~a & o).sum()),
        "agents_only": int((a & ~o).sum()),
        "neither": int((~a & ~o).sum()),
        "ratio_median": float(ratio.median()) if len(ratio) else math.nan,
        **_interval_cols("ratio_mean", _rate(ratio, seed, *key, "ratio")),
        "ratio_median_successes": float(won.median()) if len(won) else math.nan,
        "bound_ratio_median": float(bound.median()) if len(bound) else math.nan,
    }


def oracle_gap(episodes: pd.DataFrame, *, seed: int = 0) -> pd.DataFrame:
    """The oracle gap by agent kind and condition (from :func:`oracle_gap_episodes`).

    ``ratio_*`` summarise sim steps over the best plan's makespan (all episodes the
    oracle solved, and those the agents also solved); ``bound_ratio_median`` is the median
    of sim steps over the lower bound (episodes the agents solved); ``both`` /
    ``oracle_only`` / ``agents_only`` / ``neither`` count episodes by who succeeded.
    """
    import pandas as pd

    rows = []
    for (agents, cond), sub in episodes.groupby(["agents", "condition"], sort=False):
        key = (str(agents), str(cond))
        rows.append({"agents": key[0], "condition": key[1], **_gap_row(sub, seed, key)})
    frame = pd.DataFrame(rows)
    if frame.empty:
        return frame
    order = {c: i for i, c in enumerate(CONDITION_ORDER)}
    frame["_o"] = frame["condition"].map(lambda c: order.get(c, len(order)))
    return frame.sort_values(["agents", "_o", "condition"]).drop(columns="_o")
