"""The paper side by side: its Table 1 (``analysis/table1.csv``) beside this run's.

The absolute numbers of a symbolic testbed with scripted agents are not the paper's; what
can be compared is the *direction* of each difference between two conditions (does opaque
beat no-message here too?). :func:`directions` marks every such difference as the same as
the paper's, opposite, or a tie (one of the two differences is zero).
"""

from __future__ import annotations

import math
from itertools import combinations
from pathlib import Path
from typing import TYPE_CHECKING

from cpartnr.errors import InputFileError
from cpartnr.report.load import ORACLE
from cpartnr.report.tables import BASELINE, CONDITION_ORDER

if TYPE_CHECKING:
    import pandas as pd

    from cpartnr.report.doc import Section

PAPER_COLUMNS: tuple[str, ...] = (
    "model",
    "condition",
    "sim_steps",
    "success_rate",
    "completion_rate",
    "planning_cycles_robot",
    "planning_cycles_human",
    "comm_rate",
    "dialogue_length_mean",
    "dialogue_length_sd",
)
METRICS: dict[str, str] = {
    "success_rate": "Success rate",
    "completion_rate": "Completion rate",
    "sim_steps": "Sim steps",
    "planning_cycles_robot": "Planning cycles R",
    "planning_cycles_human": "Planning cycles H",
    "comm_rate": "Comm. rate",
    "dialogue_length_mean": "Dialogue length",
}
"""The metrics whose differences are compared, with their display names."""


def paper_table_path() -> Path:
    """Where the paper's Table 1 lives (``analysis/table1.csv``)."""
    from cpartnr.paths import analysis_dir

    return analysis_dir() / "table1.csv"


def load_paper_table(path: Path | str | None = None) -> pd.DataFrame:
    """The paper's Table 1 as a frame with :data:`PAPER_COLUMNS` (rates as fractions).

    Raises:
        InputFileError: the file is missing or lacks a column.
    """
    import pandas as pd

    p = Path(path) if path is not None else paper_table_path()
    if not p.is_file():
        raise InputFileError(p, "", "no such file")
    try:
        frame = pd.read_csv(p)
    except (ValueError, OSError) as exc:
        raise InputFileError(p, "", f"not a readable CSV ({exc.__class__.__name__})") from None
    missing = [c for c in PAPER_COLUMNS if c not in frame.columns]
    if missing:
        raise InputFileError(p, missing[0], "column missing")
    return frame[list(PAPER_COLUMNS)]


def _values(frame: pd.DataFrame, metric: str) -> dict[str, float]:
    return {
        str(c): float(v)
        for c, v in zip(frame["condition"], frame[metric], strict=True)
        if not math.isnan(float(v))
    }


def _direction(a: float, b: float) -> str:
    if a == 0 or b == 0:
        return "tie"
    return "same" if (a > 0) == (b > 0) else "opposite"


def _pairs(conds: set[str]) -> list[tuple[str, str]]:
    ordered = [c for c in CONDITION_ORDER if c in conds]
    return list(combinations(ordered, 2))


def directions(run_table: pd.DataFrame, paper: pd.DataFrame) -> pd.DataFrame:
    """Every difference between two conditions, in the paper and in this run.

    One row per run agent kind x paper model x metric x pair of conditions (``base``,
    ``other``) that both sources report: ``paper_delta`` and ``run_delta`` are
    ``other - base``; ``direction`` is ``same``, ``opposite`` or ``tie``.
    """
    import pandas as pd

    rows: list[dict[str, object]] = []
    runs = run_table[run_table["agents"] != ORACLE]
    for agents, mine in runs.groupby("agents", sort=True):
        for model, theirs in paper.groupby("model", sort=True):
            for metric in METRICS:
                if metric not in mine.columns:
                    continue
                ours, ref = _values(mine, metric), _values(theirs, metric)
                for base, other in _pairs(set(ours) & set(ref)):
                    run_d, paper_d = ours[other] - ours[base], ref[other] - ref[base]
                    rows.append(
                        {
                            "agents": agents,
                            "model": model,
                            "metric": metric,
                            "base": base,
                            "other": other,
                            "paper_delta": paper_d,
                            "run_delta": run_d,
                            "direction": _direction(paper_d, run_d),
                        }
                    )
    return pd.DataFrame(
        rows,
        columns=[
            "agents",
            "model",
            "metric",
            "base",
            "other",
            "paper_delta",
            "run_delta",
            "direction",
        ],
    )


def agreement(dirs: pd.DataFrame) -> pd.DataFrame:
    """Counts of same / opposite / tie per agent kind, paper model and metric."""
    import pandas as pd

    if dirs.empty:
        return pd.DataFrame(columns=["agents", "model", "metric", "same", "opposite", "tie"])
    counts = (
        dirs.groupby(["agents", "model", "metric", "direction"], sort=False)
        .size()
        .unstack("direction", fill_value=0)
    )
    for col in ("same", "opposite", "tie"):
        if col not in counts.columns:
            counts[col] = 0
    return counts[["same", "opposite", "tie"]].reset_index()


def _table_row(label: str, r: pd.Series) -> list[str]:
    from cpartnr.report.doc import mean_sd, num

    return [
        label,
        str(r["condition"]),
        num(r["sim_steps"]),
        num(r["success_rate"], 3),
        num(r["completion_rate"], 3),
        f"R{num(r['planning_cycles_robot'])} / H{num(r['planning_cycles_human'])}",
        num(r["comm_rate"], 3),
        mean_sd(r["dialogue_length_mean"], r["dialogue_length_sd"]),
    ]


def _paper_rows(paper: pd.DataFrame) -> list[list[str]]:
    return [_table_row(f"{r['model']} (paper)", r) for _, r in paper.iterrows()]


def _run_rows(run_table: pd.DataFrame) -> list[list[str]]:
    runs = run_table[run_table["agents"] != ORACLE]
    return [_table_row(f"{r['agents']} (this run)", r) for _, r in runs.iterrows()]


def _direction_rows(dirs: pd.DataFrame) -> list[list[str]]:
    from cpartnr.report.doc import signed

    base = dirs[dirs["base"] == BASELINE]
    rows = []
    for (agents, model, metric), sub in base.groupby(["agents", "model", "metric"], sort=False):
        by = sub.set_index("other")
        digits = 3 if str(metric).endswith("rate") else 2
        cells = [
            (
                f"{signed(by.loc[m, 'paper_delta'], digits)} vs "
                f"{signed(by.loc[m, 'run_delta'], digits)}: "
                f"{by.loc[m, 'direction']}"
            )
            if m in by.index
            else "–"
            for m in CONDITION_ORDER[1:]
        ]
        rows.append([str(agents), str(model), METRICS[str(metric)], *cells])
    return rows


def paper_section(run_table: pd.DataFrame, paper: pd.DataFrame, dirs: pd.DataFrame) -> Section:
    """The paper's Table 1 beside this run's rows, and the directions of the differences."""
    from cpartnr.report.doc import Para, Section, Table

    headers = [
        "Source",
        "Condition",
        "Sim steps",
        "Success rate",
        "Completion rate",
        "Planning cycles R / H",
        "Comm. rate",
        "Dialogue length",
    ]
    side = Table(
        headers,
        _paper_rows(paper) + _run_rows(run_table),
        "The paper's Table 1 (validation set, analysis/table1.csv) and this run.",
    )
    modes = list(CONDITION_ORDER[1:])
    direction = Table(
        ["Agents", "Paper model", "Metric", *modes],
        _direction_rows(dirs),
        "Each mode minus no_message: the paper's difference vs this run's, and whether they "
        "point the same way.",
        "tables/paper_directions.csv",
    )
    agree = agreement(dirs)
    summary = Table(
        ["Agents", "Paper model", "Metric", "same", "opposite", "tie"],
        [
            [str(r["agents"]), str(r["model"]), METRICS[str(r["metric"])]]
            + [str(r[c]) for c in ("same", "opposite", "tie")]
            for _, r in agree.iterrows()
        ],
        "Over every pair of conditions: how many differences point the paper's way.",
    )
    note = Para(
        "The paper's agents are Llama 3.1 / 3.3 70B in Habitat; absolute numbers of another "
        "agent kind in this symbolic testbed are not expected to match, only directions."
    )
    return Section("paper", "The paper side by side", [side, note, direction, summary])
