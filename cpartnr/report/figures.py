"""The report's figures (matplotlib, Agg, object API), each saved as PNG and SVG.

matplotlib is imported inside the functions, so importing the report stays cheap. Figures
are built with :class:`matplotlib.figure.Figure` directly (no pyplot and its global
figure registry), and saved without dates so the same run gives the same files.
"""

from __future__ import annotations

import io
import math
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, TypedDict

from cpartnr.io import write_atomic
from cpartnr.report.doc import Figure
from cpartnr.report.load import CATEGORIES
from cpartnr.report.tables import BASELINE, CONDITION_ORDER, FEEDBACK_MODES

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure as MplFigure
    from matplotlib.typing import RcKeyType

    from cpartnr.report.timeline import Timeline

COLORS: dict[str, str] = {
    BASELINE: "#7f7f7f",
    "opaque": "#1f77b4",
    "binary": "#ff7f0e",
    "causal": "#2ca02c",
    "traceable": "#d62728",
}
LANE_COLORS = {True: "#4c9f70", False: "#d1495b", None: "#8d99ae"}


class Mark(TypedDict, total=False):
    """How a timeline mark is drawn (keyword arguments of ``plot`` and ``Line2D``)."""

    marker: str
    color: str
    markersize: float
    markeredgewidth: float


MARKS: dict[str, Mark] = {
    "done": {"marker": "|", "color": "black", "markersize": 14, "markeredgewidth": 2},
    "woken": {"marker": "*", "color": "#f4a259", "markersize": 11},
}
_RC: dict[RcKeyType, object] = {
    "text.parse_math": False,  # task and message texts may hold "$": never mathtext
    "svg.hashsalt": "cpartnr",
    "font.size": 9,
}


@contextmanager
def _style() -> Iterator[None]:
    import matplotlib

    with matplotlib.rc_context(_RC):
        yield


def _new(
    width: float, height: float, rows: int = 1, *, sharex: bool = False
) -> tuple[MplFigure, list[Axes]]:
    """A figure of ``rows`` panels in one column, and its panels, top first."""
    from matplotlib.figure import Figure as MplFigure

    fig = MplFigure(figsize=(width, height), layout="constrained")
    axes = fig.subplots(rows, 1, squeeze=False, sharex=sharex)
    return fig, list(axes[:, 0])


def save(fig: MplFigure, name: str, caption: str, out_dir: Path) -> Figure:
    """Write ``figures/<name>.png``, ``.svg`` and ``.pdf`` under ``out_dir``; keep the PNG."""
    folder = out_dir / "figures"
    folder.mkdir(parents=True, exist_ok=True)
    # Written under the style too: the SVG's ids come from its hash salt (else random).
    with _style():
        # Lay the figure out once, then freeze it: both formats reuse the same layout.
        fig.draw_without_rendering()
        fig.set_layout_engine("none")
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110, metadata={"Software": None})
        png = buf.getvalue()
        svg = io.BytesIO()
        fig.savefig(svg, format="svg", metadata={"Date": None})
        # No creation date: the same run gives the same bytes.
        pdf = io.BytesIO()
        fig.savefig(pdf, format="pdf", metadata={"CreationDate": None})
    write_atomic(folder / f"{name}.png", png)
    write_atomic(folder / f"{name}.svg", svg.getvalue())
    write_atomic(folder / f"{name}.pdf", pdf.getvalue())
    files = [f"figures/{name}.{ext}" for ext in ("png", "svg", "pdf")]
    return Figure(name, caption, png, files)


def _short(text: str, width: int = 40) -> str:
    return text if len(text) <= width else text[: width - 1] + "…"


def _err(low: float, est: float, high: float) -> tuple[float, float]:
    if any(math.isnan(v) for v in (low, est, high)):
        return (0.0, 0.0)
    return (est - low, high - est)


def figure3_chart(data: pd.DataFrame) -> MplFigure:
    """Grouped bars: change in success rate against no_message, per category and mode."""
    kinds = sorted(data["agents"].unique())
    with _style():
        fig, axes = _new(7.0, 2.8 * len(kinds), rows=len(kinds))
        for ax, agents in zip(axes, kinds, strict=True):
            sub = data[(data["agents"] == agents) & (data["category"] != "all")]
            modes = [m for m in CONDITION_ORDER if m in set(sub["condition"])]
            width = 0.8 / max(1, len(modes))
            for i, mode in enumerate(modes):
                part = sub[sub["condition"] == mode].set_index("category").reindex(CATEGORIES)
                xs = [j + (i - (len(modes) - 1) / 2) * width for j in range(len(CATEGORIES))]
                errs = [
                    _err(r.delta_low, r.delta, r.delta_high) for r in part.itertuples(index=False)
                ]
                ax.bar(
                    xs,
                    part["delta"].fillna(0).to_numpy(),
                    width,
                    yerr=list(zip(*errs, strict=True)) if errs else None,
                    capsize=2,
                    label=mode,
                    color=COLORS.get(mode, "#999999"),
                )
            ax.axhline(0, color="black", linewidth=0.8)
            ax.set_xticks(range(len(CATEGORIES)), [c.replace("_", "-") for c in CATEGORIES])
            ax.set_ylabel("Δ success rate vs no_message")
            ax.set_title(f"{_short(agents)}: change in success per task category (95% CI)")
            if modes:
                ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    return fig


def _plain_log_axis(ax: Axes) -> None:
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    ax.set_yscale("log")
    ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
    ax.yaxis.set_minor_formatter(NullFormatter())


def oracle_gap_chart(episodes: pd.DataFrame) -> MplFigure:
    """Box plots of sim steps over the oracle's best plan (its makespan), per condition.

    The axis is logarithmic unless an episode took no step (a ratio of 0), which a log
    axis would drop without a word.
    """
    kinds = sorted(episodes["agents"].unique())
    with _style():
        fig, axes = _new(7.0, 2.8 * len(kinds), rows=len(kinds))
        for ax, agents in zip(axes, kinds, strict=True):
            sub = episodes[(episodes["agents"] == agents) & episodes["ratio"].notna()]
            present = set(sub["condition"])
            conds = [c for c in CONDITION_ORDER if c in present] + sorted(
                present - set(CONDITION_ORDER)
            )
            values = [sub.loc[sub["condition"] == c, "ratio"].to_numpy() for c in conds]
            if conds:
                box = ax.boxplot(values, patch_artist=True, showfliers=True)
                ax.set_xticks(range(1, len(conds) + 1), conds)
                for patch, cond in zip(box["boxes"], conds, strict=True):
                    patch.set_facecolor(COLORS.get(cond, "#cccccc"))
                    patch.set_alpha(0.6)
                # A log axis cannot show an episode that took no step (ratio 0).
                if all((v > 0).all() for v in values):
                    _plain_log_axis(ax)
            ax.axhline(1.0, color="black", linewidth=0.8, linestyle="--")
            ax.set_ylabel("sim steps / oracle best plan")
            ax.set_title(f"{_short(agents)}: oracle gap per episode (1 = as fast as the oracle)")
    return fig


def dialogue_chart(dist: pd.DataFrame, bins: list[str]) -> MplFigure:
    """Share of episodes per dialogue-length bin, one bar group per bin, one bar per mode."""
    kinds = sorted(dist["agents"].unique())
    with _style():
        fig, axes = _new(7.0, 2.6 * len(kinds), rows=len(kinds))
        for ax, agents in zip(axes, kinds, strict=True):
            sub = dist[(dist["agents"] == agents) & dist["condition"].isin(FEEDBACK_MODES)]
            width = 0.8 / max(1, len(sub))
            for i, (_, d) in enumerate(sub.iterrows()):
                shares = [d[b] / d["n"] if d["n"] else 0.0 for b in bins]
                xs = [j + (i - (len(sub) - 1) / 2) * width for j in range(len(bins))]
                cond = str(d["condition"])
                ax.bar(xs, shares, width, label=cond, color=COLORS.get(cond, "#999999"))
            ax.set_xticks(range(len(bins)), bins)
            ax.set_xlabel("utterances in the episode (SendMessageTool calls)")
            ax.set_ylabel("share of episodes")
            ax.set_title(f"{_short(agents)}: dialogue length distribution")
            if len(sub):
                ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    return fig


def _draw_lanes(ax: Axes, tl: Timeline) -> None:
    lane = {a: i for i, a in enumerate(tl.agents)}
    for bar in tl.bars:
        y = lane.get(bar.agent, len(lane))
        width = max(bar.end - bar.start, 0.5)
        ax.broken_barh(
            [(bar.start, width)],
            (y - 0.3, 0.6),
            facecolors=LANE_COLORS[bar.success],
            edgecolors="white",
            linewidth=0.6,
            alpha=0.85,
        )
        if width > tl.end_step / 25:
            ax.text(bar.start + width / 2, y, bar.tool, ha="center", va="center", fontsize=7)
    for msg in tl.messages:
        y0 = lane.get(msg.sender, 0)
        for arrow in msg.arrows:
            y1 = lane.get(arrow.recipient, 0)
            style = {
                "arrowstyle": "-|>" if arrow.delivered else "-",
                "color": "#1b4965" if arrow.delivered else "#c1121f",
                "linestyle": "-" if arrow.delivered else "--",
            }
            ax.annotate("", xy=(arrow.end, y1), xytext=(msg.step, y0), arrowprops=style)
            if not arrow.delivered:
                ax.plot([arrow.end], [y1], marker="x", color="#c1121f", markersize=7)
        ax.plot([msg.step], [y0], marker="o", color="#1b4965", markersize=3)
    for mark in tl.marks:
        drawn = MARKS[mark.kind]
        ax.plot([mark.step], [lane.get(mark.agent, 0)], linestyle="none", **drawn)
    ax.axvline(tl.end_step, color="#555555", linewidth=0.8, linestyle=":")
    ax.set_yticks(range(len(tl.agents)), tl.agents)
    ax.set_ylim(-0.7, len(tl.agents) - 0.3)
    ax.set_xlim(0, max(tl.end_step, 1) * 1.02)
    ax.invert_yaxis()
    ax.set_title(f"{tl.episode_id} under {tl.condition}")


def _legend(fig: MplFigure) -> None:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = [
        Patch(color=LANE_COLORS[True], label="action succeeded"),
        Patch(color=LANE_COLORS[False], label="action failed"),
        Line2D([], [], color="#1b4965", label="message delivered"),
        Line2D([], [], color="#c1121f", linestyle="--", marker="x", label="message lost"),
        Line2D([], [], linestyle="none", label="Done", **MARKS["done"]),
        Line2D([], [], linestyle="none", label="woken by a message", **MARKS["woken"]),
        Line2D([], [], color="#555555", linestyle=":", label="episode end"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncol=4, fontsize=8)


def timeline_chart(timelines: list[Timeline]) -> MplFigure:
    """One panel per condition: a lane per agent, actions as bars, messages as arrows.

    Bars are green for a successful action, red for a failed one, grey when unknown;
    a solid blue arrow is a delivered message, a dashed red one a lost message.
    """
    with _style():
        fig, axes = _new(8.0, 1.4 + 1.3 * len(timelines), rows=len(timelines), sharex=True)
        for ax, tl in zip(axes, timelines, strict=True):
            _draw_lanes(ax, tl)
        axes[-1].set_xlabel("sim steps")
        _legend(fig)
    return fig
