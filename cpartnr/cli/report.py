"""`cpartnr report RUN_DIR`: tables, statistics, figures, markdown and HTML of a run."""

from __future__ import annotations

from pathlib import Path

import typer


def register(app: typer.Typer) -> None:
    """Add this module's commands to the app."""

    @app.command()
    def report(
        run_dir: Path = typer.Argument(..., help="A run directory (holds results.jsonl)."),
        out: Path | None = typer.Option(
            None, "--out", "-o", help="Where to write (default RUN_DIR/report)."
        ),
        episode: str | None = typer.Option(
            None, "--episode", help="Draw the timeline of this episode (needs its event logs)."
        ),
        vs: Path | None = typer.Option(None, "--vs", help="A second run directory to compare."),
        paper: bool = typer.Option(
            True, "--paper/--no-paper", help="Show the paper's Table 1 side by side."
        ),
        seed: int = typer.Option(0, "--seed", help="Seed of the bootstrap and permutation tests."),
    ) -> None:
        """Write report.md, report.html, tables/*.csv and figures of RUN_DIR (never re-runs)."""
        from cpartnr.report import build_report

        html_path = build_report(run_dir, out, episode=episode, vs=vs, paper=paper, seed=seed)
        typer.echo(f"report: {html_path}")
        typer.echo(f"markdown: {html_path.with_name('report.md')}")
