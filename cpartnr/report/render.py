"""Building a report: a run directory in; ``report.md``, ``report.html``, tables and figures out.

:func:`build_report` reads only the run directory (and, for ``vs``, a second one) and the
paper's Table 1; it never re-runs anything. The HTML is one self-contained file: figures
are embedded as data URIs, styles inline, no script; every text that reaches it passes
through jinja2's autoescape.
"""

from __future__ import annotations

import base64
import re
from pathlib import Path
from typing import TYPE_CHECKING

from cpartnr.errors import CpartnrError, InputFileError, UnknownNameError
from cpartnr.report import comm, figures, tables
from cpartnr.report.compare import compare_runs, comparison_section
from cpartnr.report.doc import Figure, Para, Section, Table
from cpartnr.report.latex import write_latex
from cpartnr.report.load import (
    ORACLE,
    events_path,
    load_results,
    load_run_config,
    logged_conditions,
    logged_episodes,
    read_events,
    results_path,
)
from cpartnr.report.paper import directions, load_paper_table, paper_section
from cpartnr.report.sections import (
    communication_section,
    figure3_section,
    method_section,
    oracle_gap_section,
    overview_section,
    table1_section,
    timeline_section,
)
from cpartnr.report.stats import N_RESAMPLES
from cpartnr.report.timeline import Timeline, build_timeline

if TYPE_CHECKING:
    import jinja2
    import pandas as pd

    from cpartnr.jsontypes import JSONObject

TEMPLATES = Path(__file__).resolve().parent / "templates"
REPORT_DIR = "report"


def _b64(data: bytes) -> str:
    return base64.b64encode(data).decode("ascii")


_TAG_START = re.compile(r"<(?=[A-Za-z/!?])")
_ENTITY_START = re.compile(r"&(?=[A-Za-z#])")


def md_cell(value: object) -> str:
    """A text made safe for one markdown table cell or line (no HTML, no pipes, one line).

    Only a ``<`` that could open a tag and an ``&`` that could open an entity are escaped,
    so ``<0.001`` stays readable in the raw file.
    """
    text = _ENTITY_START.sub("&amp;", str(value))
    text = _TAG_START.sub("&lt;", text)
    return text.replace("|", "\\|").replace("\r", " ").replace("\n", " ")


def md_table(table: Table) -> str:
    """A :class:`Table` as a GitHub markdown table."""
    lines = ["| " + " | ".join(md_cell(h) for h in table.headers) + " |"]
    lines.append("|" + "---|" * len(table.headers))
    lines.extend("| " + " | ".join(md_cell(c) for c in row) + " |" for row in table.rows)
    return "\n".join(lines)


def _environment(autoescape: bool) -> jinja2.Environment:
    import jinja2

    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(TEMPLATES),
        autoescape=autoescape,
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
    )
    env.filters["b64"] = _b64
    env.filters["cell"] = md_cell
    env.filters["md_table"] = md_table
    return env


def render_html(title: str, sections: list[Section]) -> str:
    """The self-contained HTML page (autoescaped)."""
    template = _environment(autoescape=True).get_template("report.html.j2")
    return str(template.render(title=title, sections=sections))


def unfold(sections: list[Section]) -> list[Section]:
    """The sections with their folded tables moved to the end, each under its own heading.

    Markdown has no folding: reference tables (the run's configuration) go last.
    """
    kept: list[Section] = []
    moved: list[Section] = []
    for section in sections:
        blocks = [b for b in section.blocks if not (isinstance(b, Table) and b.folded)]
        for block in section.blocks:
            if isinstance(block, Table) and block.folded:
                name = "configuration" if not moved else f"{section.id}-folded-{len(moved)}"
                title = block.caption.rstrip(".") or "Reference"
                table = Table(block.headers, block.rows, "", block.csv)
                moved.append(Section(name, title, [table]))
        kept.append(Section(section.id, section.title, blocks))
    return kept + moved


def render_markdown(title: str, sections: list[Section]) -> str:
    """The markdown report (cells escaped by :func:`md_cell`; folded tables at the end)."""
    template = _environment(autoescape=False).get_template("report.md.j2")
    text = str(template.render(title=title, sections=unfold(sections)))
    while "\n\n\n" in text:
        text = text.replace("\n\n\n", "\n\n")
    return text


def _write_csv(frame: pd.DataFrame, out: Path, name: str) -> None:
    folder = out / "tables"
    folder.mkdir(parents=True, exist_ok=True)
    from cpartnr.io import write_atomic

    write_atomic(folder / f"{name}.csv", frame.to_csv(index=False, float_format="%.6g"))


def choose_episode(df: pd.DataFrame, run_dir: Path) -> str | None:
    """The episode to draw when none is asked for: the logged one with the most messages."""
    logged = logged_episodes(run_dir)
    rows = df[(df["status"] == "ok") & (df["agents"] != ORACLE) & df["episode_id"].isin(logged)]
    if rows.empty:
        return None
    ranked = rows.sort_values(["messages_attempted", "episode_id"], ascending=[False, True])
    return str(ranked["episode_id"].iloc[0])


def _timelines(df: pd.DataFrame, run_dir: Path, episode: str) -> list[Timeline]:
    if episode not in set(df["episode_id"]):
        raise UnknownNameError(f"episode {episode!r} is not in {run_dir / 'results.jsonl'}")
    conds = logged_conditions(run_dir, episode)
    if not conds:
        raise InputFileError(
            run_dir / "episodes", "", f"no event log of episode {episode} (run with --save-events)"
        )
    order: dict[str, int] = {c: i for i, c in enumerate(tables.CONDITION_ORDER)}
    conds.sort(key=lambda c: (order.get(c, len(order)), c))
    return [
        build_timeline(read_events(events_path(run_dir, c, episode)), episode, c) for c in conds
    ]


def _resolve_timelines(
    df: pd.DataFrame, run_dir: Path, episode: str | None
) -> tuple[str, list[Timeline]] | None:
    chosen = episode if episode is not None else choose_episode(df, run_dir)
    if chosen is None:
        return None
    return chosen, _timelines(df, run_dir, chosen)


def _timeline_section(chosen: str, tls: list[Timeline], out: Path, asked: bool) -> Section:
    how = "chosen with --episode" if asked else "the logged episode with most messages"
    fig = figures.save(
        figures.timeline_chart(tls),
        "timeline",
        f"Timeline of {chosen}: actions as bars (green ok, red failed), messages as arrows "
        "(solid delivered, dashed lost).",
        out,
    )
    return timeline_section(tls, fig, f"Episode {chosen} ({how}), every condition with a log.")


def _view_link(root: Path, episode: str, out: Path) -> Para:
    """The episode's view on the floor plan (cpartnr view), written beside the report."""
    from cpartnr.view.build import write_episode_view

    try:
        path = write_episode_view(root, episode, (), out / "view" / f"{episode}.html")
    except CpartnrError as exc:
        return Para(f"No floor-plan view of {episode}: {exc}")
    return Para("The episode on the floor plan:", href=path.relative_to(out).as_posix())


def _analysis_sections(
    df: pd.DataFrame, out: Path, seed: int, config: JSONObject
) -> tuple[list[Section], pd.DataFrame]:
    t1 = tables.table1(df, seed=seed)
    fig3 = tables.figure3_data(df, seed=seed)
    gap_eps = tables.oracle_gap_episodes(df)
    gap = tables.oracle_gap(gap_eps, seed=seed)
    by_cond, by_cat, dist = (
        comm.by_condition(df),
        comm.by_category(df),
        comm.dialogue_distribution(df),
    )
    for frame, name in (
        (t1, "table1"),
        (fig3, "figure3"),
        (gap, "oracle_gap"),
        (gap_eps, "oracle_gap_episodes"),
        (by_cond, "communication_by_condition"),
        (by_cat, "communication_by_category"),
        (dist, "dialogue_length"),
    ):
        _write_csv(frame, out, name)
    fig3_fig: Figure | None = None
    if not fig3.empty:
        caption = "Figure 3: change in success rate against no_message per task category (95% CI)."
        fig3_fig = figures.save(figures.figure3_chart(fig3), "figure3", caption, out)
    gap_fig: Figure | None = None
    if gap_eps["ratio"].notna().any():
        caption = "Sim steps over the oracle's best plan per episode (log scale; 1 = oracle)."
        gap_fig = figures.save(figures.oracle_gap_chart(gap_eps), "oracle_gap", caption, out)
    dist_fig: Figure | None = None
    if not dist.empty and dist["condition"].isin(tables.FEEDBACK_MODES).any():
        bins = [b[0] for b in comm.DIALOGUE_BINS]
        caption = "Dialogue length distribution per feedback mode."
        dist_fig = figures.save(figures.dialogue_chart(dist, bins), "dialogue_length", caption, out)
    sections = [
        table1_section(t1, df, config),
        figure3_section(fig3, fig3_fig),
        oracle_gap_section(gap, gap_fig),
        communication_section(by_cond, by_cat, dist, comm.failure_reasons(df), dist_fig),
    ]
    return sections, t1


def build_report(
    run_dir: Path | str,
    out_dir: Path | str | None = None,
    *,
    episode: str | None = None,
    vs: Path | str | None = None,
    paper: bool = True,
    seed: int = 0,
) -> Path:
    """Write the report of a run and return the path of its ``report.html``.

    Writes ``report.md``, ``report.html``, ``tables/*.csv|tex`` (LaTeX, booktabs) and
    ``figures/*.png|svg|pdf`` into ``out_dir`` (default ``RUN_DIR/report``).

    Args:
        run_dir: the run directory (``results.jsonl``, ``run.json``, ``episodes/``), or a
            grid root (``grid.json``), whose report is the grid view.
        out_dir: where to write; created if missing.
        episode: an episode id to draw as a timeline (default: the logged episode with the
            most messages, if the run saved event logs).
        vs: a second run directory to compare with.
        paper: whether to add the paper's Table 1 side by side.
        seed: the seed of every bootstrap and permutation test.

    Raises:
        InputFileError: a missing or malformed input file.
        UnknownNameError: ``episode`` is not in the run.
    """
    root = Path(run_dir)
    if (root / "grid.json").is_file() and not (root / "results.jsonl").exists():
        from cpartnr.report.grid import grid_report_sections

        out = Path(out_dir) if out_dir is not None else root / REPORT_DIR
        return _write(out, *grid_report_sections(root, out, seed=seed))
    from cpartnr.report import people

    if people.is_study(root):  # one run directory per participant
        out = Path(out_dir) if out_dir is not None else root / REPORT_DIR
        return _write(out, *people.study_sections(root, out, Path(vs) if vs else None))
    df = load_results(root)
    if df.empty:
        raise InputFileError(results_path(root), "", "holds no result lines")
    # Every input is read before anything is written, so a bad one fails fast.
    config = load_run_config(root)
    timelines = _resolve_timelines(df, root, episode)
    paper_table = load_paper_table() if paper else None
    other = load_results(vs) if vs is not None else None
    out = Path(out_dir) if out_dir is not None else root / REPORT_DIR
    out.mkdir(parents=True, exist_ok=True)
    sections = [overview_section(df, config, str(root))]
    analysis, t1 = _analysis_sections(df, out, seed, config)
    sections.extend(analysis)
    sections.extend(people.people_sections(root, df, out, Path(vs) if vs else None))
    if timelines is not None:
        sections.append(_timeline_section(*timelines, out, asked=episode is not None))
        sections[-1].blocks.insert(1, _view_link(root, timelines[0], out))
    else:
        note = (
            "This run saved no event logs: run it with --save-events to draw an episode "
            "(cpartnr report RUN_DIR --episode ID)."
        )
        sections.append(timeline_section([], None, note))
    if paper_table is not None:
        dirs = directions(t1, paper_table)
        _write_csv(dirs, out, "paper_directions")
        sections.append(paper_section(t1, paper_table, dirs))
    if vs is not None and other is not None:
        cmp = compare_runs(df, other, seed=seed)
        _write_csv(cmp, out, "comparison")
        sections.append(comparison_section(cmp, str(root), str(vs)))
    sections.append(method_section(seed, N_RESAMPLES))
    return _write(out, f"cpartnr report: {', '.join(sorted(df['run_id'].unique()))}", sections)


def _write(out: Path, title: str, sections: list[Section]) -> Path:
    """Write ``report.md`` and ``report.html`` into ``out``; returns the HTML's path."""
    out.mkdir(parents=True, exist_ok=True)
    write_latex(sections, out)
    from cpartnr.io import write_atomic

    # Atomic: a full disk or a kill leaves the report before, never half of one.
    write_atomic(out / "report.md", render_markdown(title, sections))
    html_path = out / "report.html"
    write_atomic(html_path, render_html(title, sections))
    return html_path
