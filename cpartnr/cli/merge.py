"""`cpartnr merge DIR... --out DIR`: the shards of one sweep as one run directory."""

from __future__ import annotations

import sys
from pathlib import Path

import typer


def register(app: typer.Typer) -> None:
    """Add ``merge`` to the app."""

    @app.command()
    def merge(
        dirs: list[Path] = typer.Argument(..., help="The run directories of the shards."),
        out: Path = typer.Option(..., "--out", help="The new run directory to write."),
    ) -> None:
        """Merge the shards of one sweep (--shard K/N) into one run that reports and resumes."""
        from cpartnr.runner.merge import merge as merge_runs

        done = merge_runs(dirs, out, command=sys.argv)
        typer.echo(
            f"merged {len(dirs)} runs into {done.path}: {done.lines} result lines "
            f"({done.duplicates} duplicates dropped), {done.event_logs} event logs"
        )
