"""``cpartnr bench [NAME...] [--quick] [--json PATH]``: the performance benchmarks."""

from __future__ import annotations

from pathlib import Path

import typer

from cpartnr.cli import output


def register(app: typer.Typer) -> None:
    """Add ``bench`` to the app."""

    @app.command()
    def bench(
        names: list[str] = typer.Argument(
            None,
            help="sweep, decision, llm-pipeline, llm-history, embedded-llm, oracle, memory, "
            "startup, ray-sweep, prompt-context, people (default: all)",
        ),
        quick: bool = typer.Option(
            False, "--quick", help="small sizes: proves each runs (< 1 min)"
        ),
        json_path: Path = typer.Option(Path("bench.json"), "--json", help="where to write figures"),
    ) -> None:
        """Run the performance benchmarks; print each figure and its ratio to the target."""
        from rich.table import Table

        from cpartnr.bench.core import Figure
        from cpartnr.bench.suite import resolve, run_benchmarks, write

        console = output.console()
        selected = resolve(list(names or []))

        def show(name: str, figures: list[Figure]) -> None:
            table = Table(title=f"bench {name}", title_justify="left")
            table.add_column("figure", no_wrap=True)
            for col in ("median", "min", "max", "unit"):
                table.add_column(col, justify="right", no_wrap=True)
            table.add_column("target")
            table.add_column("ratio", justify="right", no_wrap=True)
            for f in figures:
                ratio = "" if f.ratio is None else f"{f.ratio:.2f}"
                if f.target is not None:
                    ratio += " ok" if f.target.met(f.median) else " MISSED"
                table.add_row(
                    f.name,
                    f"{f.median:.4g}",
                    f"{f.min:.4g}",
                    f"{f.max:.4g}",
                    f.unit,
                    f.target.text if f.target else "",
                    ratio,
                )
            console.print(table)

        doc = run_benchmarks(selected, quick, on_figures=show)
        write(doc, json_path)
        console.print(f"figures written to {json_path}")
