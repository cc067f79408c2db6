"""The terminal summary of a run in the shape of the paper's Table 1, and Figure 3's deltas.

One row per (agents, condition): mean sim steps, success rate, completion rate (mean
percent_complete), mean planning cycles robot / human, communication rate (share of
episodes with at least one SendMessageTool call) and dialogue length (mean ± sd of
utterances over the episodes that communicated). Episodes with ``status: error`` are not
task failures: they are left out of every rate and counted apart. Then, per category, the
change in success rate against ``no_message`` on the same episodes.

Plain Python (no pandas), so the summary prints in milliseconds after a sweep.
"""

from __future__ import annotations

import statistics
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from cpartnr.protocol.conditions import CONDITIONS, NO_MESSAGE, Condition
from cpartnr.runner.records import ResultRecord
from cpartnr.tasks.models import CATEGORIES

if TYPE_CHECKING:
    from rich.console import Console

BEST_PLAN, LOWER_BOUND = "best plan", "lower bound"
ORDER = (*CONDITIONS, BEST_PLAN, LOWER_BOUND)
"""Row order: the paper's, then the oracle's best plan and the lower bound."""
BASELINE: Condition = NO_MESSAGE
NONE3 = (None, None, None)


@dataclass(frozen=True)
class Row:
    """One line of the Table-1-shaped summary."""

    agents: str
    condition: str
    episodes: int
    errors: int
    sim_steps: float
    success_rate: float
    completion_rate: float
    cycles_robot: float
    cycles_human: float
    comm_rate: float | None
    dialogue_mean: float | None
    dialogue_sd: float | None


def _mean(values: Sequence[float]) -> float:
    return sum(values) / len(values) if values else float("nan")


def summarize(records: Iterable[ResultRecord]) -> list[Row]:
    """Aggregate records into rows, ordered by agents then the paper's condition order."""
    groups: dict[tuple[str, str], list[ResultRecord]] = {}
    for record in records:
        groups.setdefault((record.agents, record.condition), []).append(record)
    rows = [_row(agents, cond, group) for (agents, cond), group in groups.items()]
    rows += _bound_rows(groups.get(("oracle", "oracle"), []))
    rank = {c: i for i, c in enumerate(ORDER)}
    return sorted(rows, key=lambda r: (r.agents == "oracle", r.agents, rank.get(r.condition, 99)))


def _bound_rows(group: list[ResultRecord]) -> list[Row]:
    """The oracle's ``lower bound`` row: the mean of its episodes' lower bounds."""
    bounds = [float(r.oracle.lower_bound_steps) for r in group if r.oracle is not None]
    if not bounds:
        return []
    nan = float("nan")
    return [Row("oracle", LOWER_BOUND, len(bounds), 0, _mean(bounds), nan, nan, nan, nan, *NONE3)]


def _row(agents: str, condition: str, group: list[ResultRecord]) -> Row:
    ok = [r for r in group if r.status == "ok"]
    talked = [r.dialogue_length for r in ok if r.dialogue_length > 0]
    has_channel = condition not in (BASELINE, "oracle")
    return Row(
        agents=agents,
        # The oracle's sim steps are its best plans' replays, which equal their makespans.
        condition=BEST_PLAN if condition == "oracle" else condition,
        episodes=len(ok),
        errors=len(group) - len(ok),
        sim_steps=_mean([float(r.sim_steps) for r in ok]),
        success_rate=_mean([float(r.success) for r in ok]),
        completion_rate=_mean([r.percent_complete for r in ok]),
        cycles_robot=_mean([float(r.planning_cycles.agent_0) for r in ok]),
        cycles_human=_mean([float(r.planning_cycles.agent_1) for r in ok]),
        comm_rate=(len(talked) / len(ok) if ok else None) if has_channel else None,
        dialogue_mean=_mean([float(t) for t in talked]) if has_channel and talked else None,
        dialogue_sd=statistics.stdev(talked) if has_channel and len(talked) > 1 else None,
    )


def category_deltas(records: Iterable[ResultRecord]) -> dict[tuple[str, str], dict[str, float]]:
    """Per (agents, condition): success-rate change against no_message, per category.

    Only episodes that have an ``ok`` line in both the condition and ``no_message`` (for
    the same agents) count, so the comparison is paired.
    """
    success: dict[tuple[str, str], dict[str, ResultRecord]] = {}
    for r in records:
        if r.status == "ok":
            success.setdefault((r.agents, r.condition), {})[r.episode_id] = r
    out: dict[tuple[str, str], dict[str, float]] = {}
    for (agents, cond), by_episode in success.items():
        base = success.get((agents, BASELINE))
        if cond == BASELINE or base is None:
            continue
        deltas: dict[str, float] = {}
        for category in CATEGORIES:
            paired = [e for e, r in by_episode.items() if e in base and category in r.categories]
            if paired:
                now = _mean([float(by_episode[e].success) for e in paired])
                then = _mean([float(base[e].success) for e in paired])
                deltas[category] = now - then
        out[(agents, cond)] = deltas
    return out


def _fmt(value: float | None, digits: int = 3) -> str:
    if value is None or value != value:  # None or NaN
        return "-"
    return f"{value:.{digits}f}"


def table_rows(rows: Sequence[Row], with_agents: bool = True) -> list[list[str]]:
    """The summary's cells as text (also what tests read); ``HEADERS`` names the columns."""
    out = []
    for r in rows:
        dialogue = "-"
        if r.dialogue_mean is not None:
            sd = _fmt(r.dialogue_sd, 2)
            dialogue = f"{r.dialogue_mean:.2f} ± {sd}"
        out.append(
            [r.agents] * with_agents
            + [
                r.condition,
                str(r.episodes) + (f" (+{r.errors} err)" if r.errors else ""),
                _fmt(r.sim_steps, 1),
                _fmt(r.success_rate),
                _fmt(r.completion_rate),
                f"{_fmt(r.cycles_robot, 2)} / {_fmt(r.cycles_human, 2)}",
                _fmt(r.comm_rate),
                dialogue,
            ]
        )
    return out


HEADERS = (
    "agents",
    "condition",
    "n",
    "sim steps",
    "success",
    "completion",
    "cycles R / H",
    "comm rate",
    "dialogue",
)


def render(
    records: Sequence[ResultRecord], console: Console | None = None, title: str = ""
) -> None:
    """Print the Table-1-shaped summary and the per-category deltas with rich."""
    from rich.console import Console
    from rich.table import Table

    console = console or Console()
    rows = summarize(records)
    labels = sorted({r.agents for r in rows})
    many = len(labels) > 1
    heading = title or "Summary (Table 1 shape)"
    if not many and labels:
        heading += f", agents: {labels[0]}"
    table = Table(title=heading, title_justify="left")
    headers = HEADERS if many else HEADERS[1:]
    for k, header in enumerate(headers):
        table.add_column(header, justify="left" if k < 1 + many else "right", no_wrap=True)
    for cells in table_rows(rows, with_agents=many):
        table.add_row(*cells)
    console.print(table)
    deltas = category_deltas(records)
    if not deltas:
        return
    cats = [c for c in CATEGORIES if any(c in d for d in deltas.values())]
    title = "Change in success rate against no_message, per category"
    delta_table = Table(title=title, title_justify="left")
    if many:
        delta_table.add_column("agents", no_wrap=True)
    delta_table.add_column("condition", no_wrap=True)
    for c in cats:
        delta_table.add_column(c, justify="right", no_wrap=True)
    rank = {c: i for i, c in enumerate(ORDER)}
    for (agents, cond), d in sorted(
        deltas.items(), key=lambda kv: (kv[0][0], rank.get(kv[0][1], 99))
    ):
        cells = [f"{d[c]:+.3f}" if c in d else "-" for c in cats]
        delta_table.add_row(*([agents] * many), cond, *cells)
    console.print(delta_table)
