"""``cpartnr oracle``: solve episodes with the PDDL oracle and replay each plan in the simulator.

Two ways to name the episodes: a split or dataset folder (``cpartnr oracle tasks/val``),
or ``--scene S.json --episodes E.jsonl [--episode-id X]``. Each episode is solved (Fast
Downward by default, cached in the user cache folder, ``~/.cache/cpartnr/oracle``),
scheduled for the two agents, and played by two OracleAgents with full observability
(:mod:`cpartnr.runner.oracle`). ``--json`` prints one JSON object per episode; otherwise
a summary table. ``--out RUN_DIR`` adds ``agents: "oracle"`` lines to a run directory
under a sweep's resume rules. The exit code is 1 when some episode is not solved or its
replay does not succeed.
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TYPE_CHECKING

import typer

from cpartnr.cli import output
from cpartnr.cli.options import Given, add_lazy, with_sections

if TYPE_CHECKING:
    from cpartnr.runner.oracle import Row


def register(app: typer.Typer) -> None:
    """Add the ``oracle`` command to the app."""
    add_lazy(app, "oracle", _command)


def _command() -> Callable[..., None]:
    """Solve episodes with the PDDL oracle; replay every plan in the simulator."""
    from cpartnr.runner.config import ORACLE

    return with_sections(oracle_command, [ORACLE])


def oracle_command(
    dataset: str | None = typer.Argument(None, help="A split name or dataset folder."),
    scene: Path | None = typer.Option(None, help="A scene file (with --episodes)."),
    episodes: Path | None = typer.Option(None, help="An episodes file (with --scene)."),
    episode_id: list[str] = typer.Option([], help="Only these episodes (repeatable)."),
    as_json: bool = typer.Option(False, "--json", help="One JSON object per episode."),
    given: Given | None = None,
) -> None:
    """Solve episodes with the PDDL oracle; replay every plan in the simulator."""
    assert given is not None
    from cpartnr.runner.config import OracleConfig

    cfg = given.model("oracle", OracleConfig)
    oracle(
        dataset, scene, episodes, episode_id, cfg.planner, cfg.search, cfg.time_limit,
        cfg.workers, cfg.out, cfg.cache, cfg.no_cache, cfg.replay, as_json,
        ray=(cfg.executor, cfg.ray_address),
    )  # fmt: skip


def oracle(
    dataset: str | None,
    scene: Path | None,
    episodes: Path | None,
    episode_id: list[str],
    planner: str,
    search: str,
    time_limit: float,
    workers: int,
    out: Path | None,
    cache: Path | None,
    no_cache: bool,
    replay: bool,
    as_json: bool,
    ray: tuple[str, str | None] = ("auto", None),
) -> None:
    """Solve episodes with the PDDL oracle; replay every plan in the simulator."""
    from rich.progress import Progress

    from cpartnr.planning.cache import default_cache_dir
    from cpartnr.runner.oracle import OracleOptions, OracleRequest, load_pairs, run_oracle

    folder = None if no_cache else (cache if cache is not None else default_cache_dir())
    opts = OracleOptions(planner, search, time_limit, folder, replay)
    pairs, checksum = load_pairs(dataset, scene, episodes, episode_id)
    request = OracleRequest(pairs, checksum, opts, workers, out, tuple(sys.argv), *ray)
    started = time.perf_counter()
    with Progress(transient=True, disable=as_json or not sys.stderr.isatty()) as bar:
        job = bar.add_task("oracle", total=len(pairs))

        def skipped(n: int) -> None:
            typer.echo(f"{n} episodes already have oracle results in {out}", err=True)
            bar.advance(job, n)

        def shown(row: Row) -> None:
            bar.advance(job)
            if as_json:
                typer.echo(json.dumps(row))

        rows = run_oracle(request, on_row=shown, on_skip=skipped)
    if not as_json:
        _summary(rows, time.perf_counter() - started, workers)
    if any(not _ok(r) for r in rows):
        raise typer.Exit(1)


def _ok(row: Row) -> bool:
    from cpartnr.runner.oracle import row_ok

    return row_ok(row)


def _summary(rows: list[Row], wall: float, workers: int) -> None:
    from collections import Counter

    from rich.markup import escape
    from rich.table import Table

    console = output.console()
    statuses = Counter(r["status"] for r in rows)
    solve = _numbers(r["solve_s"] for r in rows if not r["cached"])
    spans = _numbers(r["makespan_steps"] for r in rows)
    table = Table(title=f"oracle: {len(rows)} episodes")
    table.add_column("figure")
    table.add_column("value", justify="right")
    for status in ("solved", "unsolvable", "unsolved", "timeout", "error"):
        table.add_row(status, str(statuses.get(status, 0)))
    table.add_row("replay success", str(sum(1 for r in rows if r["sim_success"])))
    table.add_row("cached", str(sum(1 for r in rows if r["cached"])))
    table.add_row("median solve s", f"{statistics.median(solve):.3f}" if solve else "-")
    table.add_row("worst solve s", f"{max(solve):.3f}" if solve else "-")
    best = _numbers(r.get("best_plan_steps") for r in rows)
    bounds = [b for b in _numbers(r.get("lower_bound_steps") for r in rows) if b]
    optimal = sum(1 for r in rows if r.get("plan_status") == "optimal")
    table.add_row("proven optimal", str(optimal))
    table.add_row("replayed as planned", str(len(best)))
    table.add_row("median makespan", f"{statistics.median(spans):.0f}" if spans else "-")
    table.add_row("median best plan", f"{statistics.median(best):.0f}" if best else "-")
    table.add_row("median lower bound", f"{statistics.median(bounds):.0f}" if bounds else "-")
    table.add_row(f"wall s ({workers} workers)", f"{wall:.1f}")
    console.print(table)
    for r in rows:
        if not _ok(r):
            sim = r["sim"]
            failures = sim.get("failures") if isinstance(sim, dict) else None
            detail = str(r["reason"] or json.dumps(failures))
            console.print(
                f"{r['episode_id']}: {r['status']}, replay {r['sim_success']}: {escape(detail)}"
            )


def _numbers(values: Iterable[object]) -> list[float]:
    """The numbers among some row values (None and the rest left out)."""
    return [float(v) for v in values if isinstance(v, int | float) and not isinstance(v, bool)]
