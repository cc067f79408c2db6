"""``cpartnr view``: write the HTML view of a run's episodes (docs/view.md)."""

from __future__ import annotations

from pathlib import Path

import typer


def view(
    run_dir: Path = typer.Argument(..., help="The run directory (or a play --save-events DIR)."),
    episode: str | None = typer.Option(
        None, "--episode", help="View this episode (default: the run's index)."
    ),
    condition: list[str] | None = typer.Option(
        None, "--condition", help="A condition to show; repeat to put several side by side."
    ),
    out: Path | None = typer.Option(
        None, "--out", help="The HTML file (default: RUN_DIR/view/<episode or index>.html)."
    ),
    dataset: Path | None = typer.Option(
        None, "--dataset", help="The dataset folder, if the run's split is not found here."
    ),
) -> None:
    """Write one self-contained HTML file: an episode on the floor plan, or the run's index."""
    from cpartnr.errors import CpartnrError
    from cpartnr.view import write_episode_view, write_index

    if episode is None:
        if condition:
            raise CpartnrError("--condition needs --episode (the index lists every condition)")
        path, count = write_index(run_dir, out, dataset)
        typer.echo(f"index: {path} ({count} episode views beside it)")
        return
    path = write_episode_view(run_dir, episode, tuple(condition or ()), out, dataset)
    typer.echo(f"view: {path}")


def register(app: typer.Typer) -> None:
    """Add ``view`` to the app."""
    app.command("view")(view)
