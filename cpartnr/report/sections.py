"""The report's sections, built from the frames of the analysis modules.

Each function turns numbers into a :class:`~cpartnr.report.doc.Section` of text cells; the
CSV files keep the full-precision numbers.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from cpartnr.report.doc import (
    DASH,
    Block,
    Figure,
    Para,
    Section,
    Table,
    ci,
    mean_sd,
    num,
    pval,
)
from cpartnr.report.load import CATEGORIES, ORACLE
from cpartnr.report.stats import Interval
from cpartnr.report.tables import BASELINE, BEST_PLAN, LOWER_BOUND

if TYPE_CHECKING:
    import pandas as pd

    from cpartnr.jsontypes import JSONObject
    from cpartnr.report.timeline import MessageMark, Timeline


def _iv(row: pd.Series, prefix: str) -> Interval:
    return Interval(float(row[prefix]), float(row[f"{prefix}_low"]), float(row[f"{prefix}_high"]))


def error_note(df: pd.DataFrame) -> str:
    """The footnote on episodes excluded for ``status: error``."""
    err = df[df["status"] == "error"]
    if err.empty:
        return "No episode ended with status: error."
    parts = [f"{a} / {c}: {n}" for (a, c), n in err.groupby(["agents", "condition"]).size().items()]
    return (
        f"{len(err)} episode runs ended with status: error (an infrastructure failure) and are "
        f"excluded from every statistic, not counted as failures ({'; '.join(parts)})."
    )


def overview_section(df: pd.DataFrame, config: JSONObject, run_dir: str) -> Section:
    """What run this is: its id, size and configuration."""
    agents = df[df["agents"] != ORACLE]
    runs = ", ".join(sorted(df["run_id"].unique())) or DASH
    text = (
        f"Run {runs} ({run_dir}): {len(df)} result lines, {df['episode_id'].nunique()} episodes, "
        f"{agents['condition'].nunique()} conditions, agent kinds: "
        f"{', '.join(sorted(agents['agents'].unique())) or DASH}"
        f"{'; oracle bounds included' if (df['agents'] == ORACLE).any() else ''}."
    )
    blocks: list[Block] = [Para(text), Para(error_note(df))]
    if config:
        blocks.append(Para("The run's configuration (run.json) is folded below Table 1."))
    return Section("overview", "Run", blocks)


def config_table(config: JSONObject) -> Table | None:
    """The run's configuration (run.json) as a folded table; None without a run.json."""
    rows = [[k, v] for k, v in _flatten_config(config)]
    if not rows:
        return None
    return Table(["run.json", "value"], rows, "The run's configuration (run.json).", folded=True)


def _flatten_config(config: JSONObject, prefix: str = "", depth: int = 0) -> list[tuple[str, str]]:
    out: list[tuple[str, str]] = []
    for key, value in config.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and depth < 2:
            out.extend(_flatten_config(value, f"{name}.", depth + 1))
        elif isinstance(value, list):
            out.append((name, ", ".join(str(v) for v in value)[:300]))
        else:
            out.append((name, str(value)[:300]))
    return out[:80]


BLANK6 = [DASH] * 6
TABLE1_HEADERS = [
    "Agents",
    "Condition",
    "n",
    "Sim steps↓",
    "p",
    "Success rate↑ [95% CI]",
    "p",
    "Completion rate↑ [95% CI]",
    "p",
    "Planning cycles R / H",
    "Comm. rate [95% CI]",
    "Dialogue length",
]


def table1_rows(t1: pd.DataFrame) -> list[list[str]]:
    """Table 1 as text cells (the oracle's rows: its best plan and the lower bound)."""
    rows = []
    for _, r in t1.iterrows():
        if r["agents"] == ORACLE:
            success = ci(_iv(r, "success_rate")) if r["condition"] == BEST_PLAN else DASH
            steps = num(r["sim_steps"])
            rows.append([ORACLE, str(r["condition"]), str(r["n"]), steps, DASH, success, *BLANK6])
            continue
        rows.append(
            [
                str(r["agents"]),
                str(r["condition"]),
                str(r["n"]),
                num(r["sim_steps"]),
                pval(r["sim_steps_p"]),
                ci(_iv(r, "success_rate")),
                pval(r["success_p"]),
                ci(_iv(r, "completion_rate")),
                pval(r["completion_p"]),
                f"R{num(r['planning_cycles_robot'])} / H{num(r['planning_cycles_human'])}",
                ci(_iv(r, "comm_rate")),
                mean_sd(r["dialogue_length_mean"], r["dialogue_length_sd"]),
            ]
        )
    return rows


def _oracle_note(t1: pd.DataFrame) -> list[Block]:
    row = t1[(t1["agents"] == ORACLE) & (t1["condition"] == BEST_PLAN)]
    if row.empty:
        return []
    r = row.iloc[0]
    text = (
        f"Oracle rows. {BEST_PLAN}: the PDDL oracle's success (a plan found and replayed "
        "as planned) and, as sim steps, the mean makespan of its best plans over the "
        f"{int(r['n_solved'])} episodes it solved ({int(r['n_optimal'])} proven optimal in "
        "total cost, the rest best found), which their replays in the simulator equal "
        f"({num(r['replay_sim_steps'])}): an upper bound on the best any pair can do."
    )
    if (t1["condition"] == LOWER_BOUND).any():
        text += (
            f" {LOWER_BOUND}: the mean of each episode's lower bound on sim steps, proven "
            "from the simulator's rules; no pair of agents can take fewer steps."
        )
    return [Para(text)]


def table1_section(t1: pd.DataFrame, df: pd.DataFrame, config: JSONObject | None = None) -> Section:
    """Table 1 with its footnotes, then the run's configuration (folded)."""
    pairs = t1.loc[t1["condition"] != BASELINE, "n_pairs"].dropna() if "n_pairs" in t1 else []
    paired_note = (
        f"Each p tests the condition against {BASELINE} on the episodes both finished "
        f"({int(min(pairs))}–{int(max(pairs))} pairs): exact McNemar on success, paired "
        "permutation tests on completion and sim steps."
        if len(pairs)
        else f"No condition could be paired with {BASELINE}."
    )
    notes = [
        Para(
            "Rates with 95% percentile bootstrap intervals (seeded). Sim steps: mean over "
            "episodes; planning cycles: mean per episode for the robot (R) and the human (H); "
            "comm. rate: share of episodes with at least one SendMessageTool call; dialogue "
            "length: mean ± sd of utterances over the episodes that communicated."
        ),
        Para(paired_note),
        *_oracle_note(t1),
        Para(error_note(df)),
    ]
    table = Table(TABLE1_HEADERS, table1_rows(t1), "Table 1 of this run.", "tables/table1.csv")
    folded = config_table(config or {})
    more: list[Block] = [folded] if folded is not None else []
    return Section("table1", "Table 1: performance by condition", [table, *notes, *more])


def figure3_section(data: pd.DataFrame, figure: Figure | None) -> Section:
    """Figure 3: the change in success rate per task category and feedback mode."""
    if data.empty:
        msg = f"Needs {BASELINE} and at least one feedback mode run on the same episodes."
        return Section("figure3", "Figure 3: change in success per task category", [Para(msg)])
    cats = [*CATEGORIES, "all"]
    rows = []
    for (agents, mode), sub in data.groupby(["agents", "condition"], sort=False):
        by = sub.set_index("category")
        cells = []
        for c in cats:
            r = by.loc[c]
            iv = Interval(float(r["delta"]), float(r["delta_low"]), float(r["delta_high"]))
            cells.append(f"{_signed_ci(iv)} p={pval(r['p_value'])} n={int(r['n_pairs'])}")
        rows.append([str(agents), str(mode), *cells])
    table = Table(
        ["Agents", "Mode", *[c.replace("_", "-") for c in cats]],
        rows,
        f"Δ success rate against {BASELINE} (paired mean difference [95% CI], exact McNemar p, "
        "pairs).",
        "tables/figure3.csv",
    )
    blocks: list[Block] = [figure] if figure else []
    return Section("figure3", "Figure 3: change in success per task category", [*blocks, table])


def _signed_ci(iv: Interval) -> str:
    if iv.is_empty:
        return DASH
    return f"{iv.estimate:+.3f} [{iv.low:+.3f}, {iv.high:+.3f}]"


def oracle_gap_section(gap: pd.DataFrame, figure: Figure | None) -> Section:
    """The agents against the oracle, episode by episode."""
    title = "Oracle gap"
    if gap.empty:
        return Section(
            "oracle-gap", title, [Para("No oracle results in this run (`cpartnr oracle`).")]
        )
    rows = [
        [
            str(r["agents"]),
            str(r["condition"]),
            str(r["n"]),
            num(r["success_rate"], 3),
            num(r["oracle_success_rate"], 3),
            f"{r['both']} / {r['oracle_only']} / {r['agents_only']} / {r['neither']}",
            num(r["ratio_median"]),
            ci(_iv(r, "ratio_mean"), 2),
            num(r["ratio_median_successes"]),
            num(r["bound_ratio_median"]),
        ]
        for _, r in gap.iterrows()
    ]
    headers = [
        "Agents",
        "Condition",
        "n",
        "Success",
        "Oracle success",
        "both / oracle only / agents only / neither",
        f"Steps ÷ {BEST_PLAN} (median)",
        f"Steps ÷ {BEST_PLAN} (mean [95% CI])",
        "… median where agents succeeded",
        f"Steps ÷ {LOWER_BOUND} (median where agents succeeded)",
    ]
    caption = (
        f"Per episode: the agents' sim steps over the oracle's {BEST_PLAN} (its makespan, "
        f"episodes the oracle solved) and over the episode's {LOWER_BOUND}, and who succeeded."
    )
    blocks: list[Block] = [Table(headers, rows, caption, "tables/oracle_gap.csv")]
    if figure:
        blocks.append(figure)
    return Section("oracle-gap", title, blocks)


def _comm_rows(frame: pd.DataFrame, reasons: list[str], lead: list[str]) -> list[list[str]]:
    return [
        [
            *[str(r[c]) for c in lead],
            str(r["n"]),
            num(r["comm_rate"], 3),
            str(r["attempted"]),
            num(r["attempted_per_episode"]),
            str(r["delivered"]),
            str(r["failed"]),
            num(r["delivery_rate"], 3),
            *[str(r[f"failed_{x}"]) for x in reasons],
            str(r["wake_ups"]),
            mean_sd(r["dialogue_length_mean"], r["dialogue_length_sd"]),
        ]
        for _, r in frame.iterrows()
    ]


def communication_section(
    by_cond: pd.DataFrame,
    by_cat: pd.DataFrame,
    dist: pd.DataFrame,
    reasons: list[str],
    figure: Figure | None,
) -> Section:
    """Messages attempted, delivered and failed (by reason), wake-ups, dialogue lengths."""
    tail = [
        "n",
        "Comm. rate",
        "Attempted",
        "per episode",
        "Delivered",
        "Failed",
        "Delivery rate",
        *[f"Failed: {x}" for x in reasons],
        "Wake-ups",
        "Dialogue length",
    ]
    blocks: list[Block] = [
        Table(
            ["Agents", "Condition", *tail],
            _comm_rows(by_cond, reasons, ["agents", "condition"]),
            "Messages by condition (both agents, status ok episodes).",
            "tables/communication_by_condition.csv",
        ),
        Table(
            ["Agents", "Condition", "Category", *tail],
            _comm_rows(by_cat, reasons, ["agents", "condition", "category"]),
            "Messages by condition and task category (a task can be in several).",
            "tables/communication_by_category.csv",
        ),
    ]
    if not dist.empty:
        bins = [c for c in dist.columns if c not in ("agents", "condition", "n")]
        rows = [
            [str(r["agents"]), str(r["condition"]), *[str(r[b]) for b in bins]]
            for _, r in dist.iterrows()
        ]
        blocks.append(
            Table(
                ["Agents", "Condition", *bins],
                rows,
                "Episodes by dialogue length (utterances).",
                "tables/dialogue_length.csv",
            )
        )
    if figure:
        blocks.append(figure)
    return Section("communication", "Communication diagnostics", blocks)


def _fate(msg: MessageMark) -> str:
    parts = []
    for a in msg.arrows:
        if a.delivered:
            parts.append(f"delivered to {a.recipient} at step {a.end}")
        else:
            parts.append(f"lost for {a.recipient}" + (f" ({a.reason})" if a.reason else ""))
    return "; ".join(parts) or DASH


def timeline_section(timelines: list[Timeline], figure: Figure | None, note: str) -> Section:
    """The chosen episode: its timeline figure and every message with its fate."""
    blocks: list[Block] = [Para(note)]
    if figure:
        blocks.append(figure)
    rows = [
        [tl.condition, str(m.step), m.sender, m.text, m.feedback, _fate(m)]
        for tl in timelines
        for m in tl.messages
    ]
    if rows:
        headers = ["Condition", "Step", "Sender", "Message", "Sender's feedback", "Fate"]
        blocks.append(Table(headers, rows, "Every message of the episode."))
    elif timelines:
        blocks.append(Para("No message was sent in this episode."))
    return Section("timeline", "Episode timeline", blocks)


def method_section(seed: int, n_resamples: int) -> Section:
    """How the numbers were computed."""
    return Section(
        "method",
        "Method",
        [
            Para(
                f"Intervals: percentile bootstrap of the mean, {n_resamples:,} resamples, seed "
                f"{seed} (each statistic derives its own seed from it, so the report does not "
                "depend on the order it is computed in). Success: exact McNemar test (two-sided "
                "binomial test on the discordant pairs). Completion and sim steps: paired "
                "sign-flip permutation test of the mean difference, exact when at most 16 pairs "
                f"differ, else {n_resamples:,} random sign patterns. Only episodes with status "
                "ok count; a re-run of the same key keeps the last line of results.jsonl."
            )
        ],
    )
