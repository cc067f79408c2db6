"""The grid view: success and sim steps per cell of a parameter grid, with 95% intervals.

A grid root (``cpartnr grid``) holds ``grid.json`` and one run directory per cell.
:func:`grid_frame` reads every cell's results: one row per cell, agent kind and condition,
with the success rate and the mean sim steps over the episodes that ended ``ok``, each
with its seeded percentile bootstrap interval (:mod:`cpartnr.report.stats`). With exactly
two axes of more than one value, :func:`heatmap_chart` draws them as heat maps, one column
per condition (success on top, sim steps below). :func:`grid_report_sections` gives the
report's sections; :func:`cpartnr.report.build_report` writes them, with the table and the
figure, into ``ROOT/report`` when it is given a grid root.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cpartnr.jsontypes import as_list, as_object
from cpartnr.report import figures
from cpartnr.report.doc import DASH, Block, Figure, Para, Section, Table, ci
from cpartnr.report.load import ORACLE, load_results
from cpartnr.report.stats import Interval, bootstrap_mean_ci, derive_seed
from cpartnr.report.tables import CONDITION_ORDER

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure as MplFigure
    from matplotlib.image import AxesImage
    from numpy.typing import ArrayLike, NDArray

    from cpartnr.jsontypes import JSONObject, JSONValue

GRID_FILE = "grid.json"


def is_grid(root: Path | str) -> bool:
    """Whether ``root`` is a grid root (has grid.json, no results.jsonl of its own)."""
    path = Path(root)
    return (path / GRID_FILE).is_file() and not (path / "results.jsonl").exists()


def _interval(values: ArrayLike, seed: int, *key: str) -> Interval:
    return bootstrap_mean_ci(np.asarray(values, dtype=np.float64), seed=derive_seed(seed, *key))


def _cell_rows(
    name: str, values: JSONObject, df: pd.DataFrame, seed: int
) -> list[dict[str, object]]:
    ok = df[(df["status"] == "ok") & (df["agents"] != ORACLE)]
    present = set(ok["condition"])
    order = [c for c in CONDITION_ORDER if c in present] + sorted(present - set(CONDITION_ORDER))
    rows: list[dict[str, object]] = []
    for agents in sorted(set(ok["agents"])):
        for condition in order:
            sub = ok[(ok["agents"] == agents) & (ok["condition"] == condition)]
            if sub.empty:
                continue
            key = (name, agents, condition)
            success = _interval(sub["success"], seed, *key, "success")
            steps = _interval(sub["sim_steps"], seed, *key, "steps")
            rows.append(
                {
                    "cell": name,
                    **values,
                    "agents": agents,
                    "condition": condition,
                    "n": len(sub),
                    "n_error": int((df["status"] != "ok").sum()),
                    "success_rate": success.estimate,
                    "success_rate_low": success.low,
                    "success_rate_high": success.high,
                    "sim_steps": steps.estimate,
                    "sim_steps_low": steps.low,
                    "sim_steps_high": steps.high,
                }
            )
    return rows


def grid_frame(root: Path | str, document: JSONObject, *, seed: int = 0) -> pd.DataFrame:
    """One row per cell x agent kind x condition (cells without results are left out)."""
    import pandas as pd

    rows: list[dict[str, object]] = []
    for cell in map(as_object, as_list(document["cells"])):
        path = Path(root) / str(cell["name"])
        if not (path / "results.jsonl").is_file():
            continue
        values = dict(as_object(cell["values"]))
        rows.extend(_cell_rows(str(cell["name"]), values, load_results(path), seed))
    return pd.DataFrame(rows)


def _axes(document: JSONObject) -> list[JSONObject]:
    return [as_object(a) for a in as_list(document["axes"])]


def varying_axes(document: JSONObject) -> list[str]:
    """The axes with more than one value, in the grid's order."""
    return [str(a["field"]) for a in _axes(document) if len(as_list(a["values"])) > 1]


def _label(value: object) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    return str(value).lower() if isinstance(value, bool) else str(value)


def _draw(
    ax: Axes,
    grid: NDArray[np.float64],
    xs: list[JSONValue],
    ys: list[JSONValue],
    cmap: str,
    lim: tuple[float, float],
) -> AxesImage:
    percent = lim == (0.0, 1.0)
    image = ax.imshow(grid, origin="lower", aspect="auto", cmap=cmap, vmin=lim[0], vmax=lim[1])
    ax.set_xticks(range(len(xs)), [_label(x) for x in xs])
    ax.set_yticks(range(len(ys)), [_label(y) for y in ys])
    for (i, j), value in np.ndenumerate(grid):
        if not math.isnan(value):
            red, green, blue, _ = image.cmap(image.norm(np.asarray(value)))
            # Light text on dark cells: luminance of the cell's colour.
            dark = 0.299 * red + 0.587 * green + 0.114 * blue < 0.5
            text = f"{value:.2f}" if percent else f"{value:.0f}"
            ax.text(
                j, i, text, ha="center", va="center", fontsize=7, color="white" if dark else "black"
            )
    return image


def heatmap_chart(
    frame: pd.DataFrame, x: str, y: str, xs: list[JSONValue], ys: list[JSONValue]
) -> MplFigure:
    """Heat maps over two axes: success rate (top) and mean sim steps (bottom) per condition."""
    from matplotlib.figure import Figure as MplFigure

    kinds = sorted(set(frame["agents"]))
    conds = [c for c in CONDITION_ORDER if c in set(frame["condition"])]
    conds += sorted(set(frame["condition"]) - set(conds))
    columns = [(a, c) for a in kinds for c in conds]
    steps = frame["sim_steps"].to_numpy(dtype=np.float64)
    low, high = float(np.nanmin(steps)), float(np.nanmax(steps))
    steps_lim = (low, high if high > low else low + 1.0)
    import matplotlib

    with matplotlib.rc_context(figures._RC):
        fig = MplFigure(figsize=(2.2 * len(columns) + 1.0, 4.6), layout="constrained")
        axes = fig.subplots(2, len(columns), squeeze=False)
        for col, (agents, condition) in enumerate(columns):
            sub = frame[(frame["agents"] == agents) & (frame["condition"] == condition)]
            for row, (metric, cmap, lim) in enumerate(
                (("success_rate", "viridis", (0.0, 1.0)), ("sim_steps", "magma_r", steps_lim))
            ):
                grid = np.full((len(ys), len(xs)), np.nan)
                for r in sub.itertuples(index=False):
                    values = r._asdict()
                    grid[ys.index(values[y]), xs.index(values[x])] = values[metric]
                ax = axes[row, col]
                image = _draw(ax, grid, xs, ys, cmap, lim)
                ax.set_xlabel(x)
                ax.set_ylabel(y)
                title = condition if len(kinds) == 1 else f"{agents}: {condition}"
                ax.set_title(f"{title}\n{metric.replace('_', ' ')}", fontsize=8)
                if col == len(columns) - 1:
                    fig.colorbar(image, ax=axes[row, :].tolist(), shrink=0.8)
    return fig


def _table(frame: pd.DataFrame, axes: list[str]) -> Table:
    headers = [*axes, "agents", "condition", "n", "success rate [95% CI]", "sim steps [95% CI]"]
    rows = []
    for r in frame.to_dict("records"):
        success = Interval(r["success_rate"], r["success_rate_low"], r["success_rate_high"])
        steps = Interval(r["sim_steps"], r["sim_steps_low"], r["sim_steps_high"])
        cells = [_label(r[a]) for a in axes]
        rows.append([*cells, r["agents"], r["condition"], str(r["n"]), ci(success), ci(steps, 0)])
    caption = "Success rate and mean sim steps per cell and condition (episodes with status ok)."
    return Table(headers, rows or [[DASH] * len(headers)], caption, "tables/grid.csv")


def grid_section(frame: pd.DataFrame, document: JSONObject, figure: Figure | None) -> Section:
    """The grid's section: what was swept, the table, the heat maps if any."""
    axes = [str(a["field"]) for a in _axes(document)]
    swept = "; ".join(
        f"{a['field']}: {', '.join(_label(v) for v in as_list(a['values']))}"
        for a in _axes(document)
    )
    done = len(set(frame["cell"])) if not frame.empty else 0
    intro = f"{len(as_list(document['cells']))} cells ({done} with results) over {swept}."
    blocks: list[Block] = [Para(intro), _table(frame, axes)]
    if figure is not None:
        blocks.append(figure)
    elif len(varying_axes(document)) != 2:
        blocks.append(
            Para("Heat maps are drawn for grids with exactly two axes of several values.")
        )
    return Section("grid", "Parameter grid", blocks)


def grid_report_sections(
    root: Path | str, out: Path, *, seed: int = 0
) -> tuple[str, list[Section]]:
    """The grid report's title and sections; writes its table and figure under ``out``.

    :func:`cpartnr.report.build_report` renders them when it is given a grid root.

    Raises:
        CpartnrError: ``root`` holds no readable grid.json.
        InputFileError: a cell's results.jsonl has a bad line.
    """
    from cpartnr.runner.grid import read_grid

    top = Path(root)
    document = as_object(read_grid(top))  # grid.json, read as JSON
    frame = grid_frame(top, document, seed=seed)
    (out / "tables").mkdir(parents=True, exist_ok=True)
    from cpartnr.io import write_atomic

    write_atomic(out / "tables" / "grid.csv", frame.to_csv(index=False, float_format="%.6g"))
    figure = None
    varying = varying_axes(document)
    if len(varying) == 2 and not frame.empty:
        values = {str(a["field"]): list(as_list(a["values"])) for a in _axes(document)}
        x, y = varying
        chart = heatmap_chart(frame, x, y, values[x], values[y])
        caption = f"Success rate and mean sim steps over {x} and {y}, per condition."
        figure = figures.save(chart, "grid_heatmap", caption, out)
    return f"cpartnr grid report: {top.name}", [grid_section(frame, document, figure)]
