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
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import typer

if TYPE_CHECKING:
    from cpartnr.runner.grid import CellOutcome
    from cpartnr.runner.interrupts import SweepInterrupted
    from cpartnr.runner.sweep import SweepRequest

GRID_AXES: tuple[str, ...] = (
    "seed",
    "range",
    "range_metric",
    "wake_up",
    "loss_probability",
    "latency",
    "max_chars",
    "feedback_preset",
    "channel_true_rooms",
    "same_room_only",
    "channel",
    "channel_option",
    "feedback_mode",
    "view_radius",
    "robot_sees_human",
    "look_at_start",
    "step_limit",
    "max_planning_cycles",
    "place_checks_open",
    "interrupt_on_message",
)
"""The SimConfig fields a grid sweeps (a test keeps this list equal to the model's)."""
LLM_GRID_AXES: tuple[str, ...] = ("context", "list_states")
"""The LLM options a grid of LLM agents sweeps (``--context full,window:4,digest``)."""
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
    agents: str = typer.Option("scripted", "--agents", help="scripted, or llm (both agents)."),
    llm: str | None = typer.Option(
        None, "--llm", help="With --agents llm: local, or a server URL (http://host:8000/v1)."
    ),
    model: str | None = typer.Option(None, "--model", help="With --agents llm: the model."),
    prompts: Path | None = typer.Option(None, "--prompts", help="With --agents llm: a pack."),
    endpoint: str = typer.Option("chat", "--endpoint", help="With --agents llm: the endpoint."),
    **axes: str | None,
) -> None:
    """Sweep scripted (or LLM) agents over every combination of the given option values."""
    from cpartnr.runner.grid import parse_axis, run_grid
    from cpartnr.runner.progress import progress_for

    base = _base_request(split, limit, episodes, categories, conditions, workers)
    if agents not in ("scripted", "llm"):
        raise _error(f"--agents: {agents!r}; use scripted or llm")
    if agents == "llm":
        base = _with_llm(base, llm, model, prompts, endpoint)
    parsed = [parse_axis(name, text) for name, text in axes.items() if text is not None]
    root = out or Path("runs") / f"grid-{time.strftime('%Y%m%d-%H%M%S')}"

    from cpartnr.runner.interrupts import SweepInterrupted

    try:
        run_grid(
            parsed,
            base,
            root,
            command=sys.argv,
            progress=lambda cell: progress_for(cell.name),
            on_cell=_shown,
        )
    except SweepInterrupted as stop:
        print(_interrupted(stop, root), file=sys.stderr)
        raise typer.Exit(130) from None
    typer.echo(f"grid: {root}")
    if report:
        from cpartnr.report import build_report

        typer.echo(f"report: {build_report(root)}")


def _shown(item: CellOutcome) -> None:
    """The line of a finished cell."""
    what = "complete, skipped" if item.stats is None else f"{item.stats.ran} episodes run"
    typer.echo(f"{item.cell.name}: {what}")


def _interrupted(stop: SweepInterrupted, root: Path) -> str:
    """The one line after Ctrl-C: which cell stopped, and the command that finishes the grid."""
    import shlex

    args = sys.argv[1:]
    if not any(a == "--out" or a.startswith("--out=") for a in args):
        args = [*args, "--out", str(root)]
    return (
        f"interrupted: cell {stop.path.name} stopped at {stop.done} of {stop.stats.total} "
        f"episodes, every finished line kept in {root}; to finish, run the same command "
        f"again: {shlex.join(['cpartnr', *args])}"
    )


def _base_request(
    split: str,
    limit: int | None,
    episodes: str | None,
    categories: str | None,
    conditions: str,
    workers: int | None,
) -> SweepRequest:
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


def _with_llm(
    base: SweepRequest, llm: str | None, model: str | None, prompts: Path | None, endpoint: str
) -> SweepRequest:
    """The base sweep played by two LLM agents (the pack checked, answers cached)."""
    import dataclasses

    from pydantic import ValidationError

    from cpartnr.agents.llm.prompt import with_pack
    from cpartnr.llm.cache import default_cache_path
    from cpartnr.llm.options import LLMOptions
    from cpartnr.runner.episode import AgentSpec

    given: dict[str, object] = {"prompts_dir": prompts, "endpoint": endpoint}
    if llm == "local":
        given["local"] = True
    elif llm:
        given["urls"] = [llm]
    if model:
        given["model"] = model
    try:
        options = LLMOptions.model_validate({**given, "cache_path": default_cache_path()})
    except ValidationError as exc:
        raise _error(f"--llm: {exc.errors(include_url=False)[0]['msg']}") from None
    spec = AgentSpec("llm")
    return dataclasses.replace(base, robot=spec, human=spec, llm=with_pack(options))


def _split(text: str | None) -> tuple[str, ...]:
    return tuple(p.strip() for p in (text or "").split(",") if p.strip())


def _error(message: str) -> Exception:
    from cpartnr.errors import CpartnrError

    return CpartnrError(message)


def _with_axes() -> Callable[..., None]:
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
        for name in (*GRID_AXES, *LLM_GRID_AXES)
    ]

    def command(**kwargs: object) -> None:
        grid_command(**kwargs)  # type: ignore[arg-type]  # typer gives each its own type

    command.__doc__ = grid_command.__doc__
    command.__signature__ = sig.replace(parameters=own + extra)  # type: ignore[attr-defined]
    command.__annotations__ = {p.name: p.annotation for p in own + extra}
    return command


def register(app: typer.Typer) -> None:
    """Add ``grid`` to the app."""
    app.command("grid")(_with_axes())
