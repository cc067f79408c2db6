"""`cpartnr grid`: one sweep per combination of channel and simulator options.

Every axis option takes a comma-separated list (``--range 3,7,15 --loss-probability
0,0.3 --seed 0,1``); each combination runs every ``--conditions`` as one run directory
under ``--out`` (``ROOT/range=3,loss_probability=0.3/``). Running the same command again
skips the complete cells and finishes the others. Only typer is imported here.
"""

from __future__ import annotations

import inspect
import sys
import time
from pathlib import Path
from typing import Any

import typer

GRID_AXES: tuple[str, ...] = (
    "range",
    "range_metric",
    "wake_up",
    "view_radius",
    "seed",
    "robot_sees_human",
    "place_checks_open",
    "look_at_start",
    "interrupt_on_message",
    "loss_probability",
    "latency",
    "max_chars",
    "feedback_preset",
    "step_limit",
    "max_planning_cycles",
    "list_states",
    "channel_true_rooms",
    "same_room_only",
    "channel",
    "channel_option",
    "feedback_mode",
)
"""The SimConfig fields a grid sweeps (a test keeps this list equal to the model's)."""
_PANEL = "Grid axes (comma-separated values)"


def _flag(field: str) -> str:
    return "--" + field.replace("_", "-")


def grid_command(
    split: str = typer.Option("val", "--split", help="A split under tasks/ or a dataset folder."),
    limit: int | None = typer.Option(None, "--limit", min=1, help="Only the first N episodes."),
    episodes: str | None = typer.Option(None, "--episodes", help="Comma-separated episode ids."),
    categories: str | None = typer.Option(
        None, "--categories", help="Comma-separated categories (any of)."
    ),
    conditions: str = typer.Option(
        "all",
        "--conditions",
        help="The conditions every cell plays, comma-separated (all: the five of ablate).",
    ),
    workers: int | None = typer.Option(
        None, "--workers", min=1, help="Worker processes (default: the number of cores)."
    ),
    out: Path | None = typer.Option(
        None, "--out", help="The grid's folder (default runs/grid-<time>)."
    ),
    report: bool = typer.Option(True, "--report/--no-report", help="Build the grid report."),
    **axes: str | None,
) -> None:
    """Sweep scripted agents over every combination of the given option values."""
    from cpartnr.runner.grid import parse_axis, run_grid
    from cpartnr.runner.progress import RichProgress

    base = _base_request(split, limit, episodes, categories, conditions, workers)
    parsed = [parse_axis(name, text) for name, text in axes.items() if text is not None]
    root = out or Path("runs") / f"grid-{time.strftime('%Y%m%d-%H%M%S')}"

    def shown(item: Any) -> None:
        what = "complete, skipped" if item.stats is None else f"{item.stats.ran} episodes run"
        typer.echo(f"{item.cell.name}: {what}")

    run_grid(
        parsed,
        base,
        root,
        command=sys.argv,
        progress=lambda cell: RichProgress(cell.name),
        on_cell=shown,
    )
    typer.echo(f"grid: {root}")
    if report:
        from cpartnr.report import build_report

        typer.echo(f"report: {build_report(root)}")


def _base_request(
    split: str,
    limit: int | None,
    episodes: str | None,
    categories: str | None,
    conditions: str,
    workers: int | None,
) -> Any:
    """The sweep every cell runs (scripted agents), from the plain options."""
    from cpartnr.protocol.conditions import CONDITIONS, is_condition
    from cpartnr.runner.episode import AgentSpec
    from cpartnr.runner.sweep import SweepRequest, default_workers

    listed = tuple(c.strip() for c in conditions.split(",") if c.strip())
    conds = tuple(c for c in (CONDITIONS if listed == ("all",) else listed) if is_condition(c))
    if not conds or len(conds) < len(listed):
        raise _error(f"--conditions: {conditions!r}; use some of {', '.join(CONDITIONS)}")
    scripted = AgentSpec("scripted")
    return SweepRequest(
        split=split,
        conditions=conds,
        robot=scripted,
        human=scripted,
        limit=limit,
        episode_ids=_split(episodes),
        categories=_split(categories),
        workers=workers or default_workers(),
    )


def _split(text: str | None) -> tuple[str, ...]:
    return tuple(p.strip() for p in (text or "").split(",") if p.strip())


def _error(message: str) -> Exception:
    from cpartnr.errors import CpartnrError

    return CpartnrError(message)


def _with_axes() -> Any:
    """``grid_command`` with one ``--<axis>`` option per field of :data:`GRID_AXES`."""
    sig = inspect.signature(grid_command)
    own = [p for p in sig.parameters.values() if p.kind is not inspect.Parameter.VAR_KEYWORD]
    extra = [
        inspect.Parameter(
            name,
            inspect.Parameter.KEYWORD_ONLY,
            default=typer.Option(
                None, _flag(name), help="Values of " + name, rich_help_panel=_PANEL
            ),
            annotation=str | None,
        )
        for name in GRID_AXES
    ]

    def command(**kwargs: Any) -> None:
        grid_command(**kwargs)

    command.__doc__ = grid_command.__doc__
    command.__signature__ = sig.replace(parameters=own + extra)  # type: ignore[attr-defined]
    command.__annotations__ = {p.name: p.annotation for p in own + extra}
    return command


def register(app: typer.Typer) -> None:
    """Add ``grid`` to the app."""
    app.command("grid")(_with_axes())
