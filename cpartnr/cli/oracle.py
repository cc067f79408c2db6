"""``cpartnr oracle``: solve episodes with the PDDL oracle and replay each plan in the simulator.

Two ways to name the episodes: a split or dataset folder (``cpartnr oracle tasks/val``),
or ``--scene S.json --episodes E.jsonl [--episode-id X]``. Each episode is solved (Fast
Downward by default, cached under ``.cache/oracle``), scheduled for the two agents, and
played by two OracleAgents with full observability. ``--json`` prints one JSON object
per episode; otherwise a summary table. ``--out RUN_DIR`` appends ``agents: "oracle"``
lines to the run directory's results.jsonl. The exit code is 1 when some episode is
not solved or its replay does not succeed.

``makespan_steps`` is the schedule's length, the oracle's bound on ``sim_steps``; the
replay's ``sim_steps`` can be longer, because an agent that waits for the other issues
``Wait[]``, which lasts 600 steps (results.jsonl's ``sim_steps`` is the replay's).
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer

from cpartnr.cli import output
from cpartnr.cli.options import Given, add_lazy, with_sections

if TYPE_CHECKING:
    from cpartnr.scene.models import Scene
    from cpartnr.tasks.models import Episode

ORACLE = "oracle"


@dataclass(frozen=True)
class Options:
    """What every episode of one command is solved and replayed with."""

    planner: str
    search: str
    time_limit: float
    cache: str | None
    replay: bool


def register(app: typer.Typer) -> None:
    """Add the ``oracle`` command to the app."""
    add_lazy(app, "oracle", _command)


def _command() -> Any:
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
    cfg = given.model("oracle")
    oracle(
        dataset, scene, episodes, episode_id, cfg.planner, cfg.search, cfg.time_limit,
        cfg.workers, cfg.out, cfg.cache, cfg.no_cache, cfg.replay, as_json,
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
    cache: Path,
    no_cache: bool,
    replay: bool,
    as_json: bool,
) -> None:
    """Solve episodes with the PDDL oracle; replay every plan in the simulator."""
    from cpartnr.errors import CpartnrError
    from cpartnr.planning.planners import PlannerSettings

    PlannerSettings(planner, search, time_limit)  # type: ignore[arg-type]  # checks the names
    if workers < 1:
        raise CpartnrError("--workers must be at least 1")
    pairs, checksum = _episodes(dataset, scene, episodes, episode_id)
    opts = Options(planner, search, time_limit, None if no_cache else str(cache), replay)
    started = time.perf_counter()
    sink = _ResultSink.open(out, opts, checksum) if out is not None else None
    if sink is not None and sink.done:
        typer.echo(f"{len(sink.done)} episodes already have oracle results in {out}", err=True)
        pairs = [(s, e) for s, e in pairs if e.episode_id not in sink.done]
    rows: list[dict[str, Any]] = []
    try:
        for row in _rows(pairs, opts, workers, show_progress=not as_json):
            rows.append(row)
            if sink is not None:
                sink.write(row)
            if as_json:
                typer.echo(json.dumps(row))
    finally:
        if sink is not None:
            sink.close()
    if not as_json:
        _summary(rows, time.perf_counter() - started, workers)
    if any(not _ok(r) for r in rows):
        raise typer.Exit(1)


def _ok(row: dict[str, Any]) -> bool:
    return bool(row["status"] == "solved" and row["sim_success"] is not False)


def _episodes(
    dataset: str | None, scene: Path | None, episodes: Path | None, ids: list[str]
) -> tuple[list[tuple[Scene, Episode]], str]:
    """The (scene, episode) pairs to solve, and the checksum of where they come from."""
    from cpartnr.errors import CpartnrError, UnknownNameError

    if (dataset is None) == (scene is None or episodes is None):
        raise CpartnrError("give a dataset, or both --scene and --episodes (not both ways)")
    if dataset is not None:
        from cpartnr.tasks.dataset import dataset_checksum, load_dataset

        ds = load_dataset(dataset)
        pairs = [(ds.scene_of(e), e) for e in ds.episodes]
        checksum = dataset_checksum(ds.path)
    else:
        assert scene is not None and episodes is not None
        pairs, checksum = _file_pairs(scene, episodes)
    if ids:
        known = {e.episode_id for _, e in pairs}
        missing = [i for i in ids if i not in known]
        if missing:
            raise UnknownNameError(f"no episode {missing[0]!r} among the given episodes")
        wanted = set(ids)
        pairs = [(s, e) for s, e in pairs if e.episode_id in wanted]
    return pairs, checksum


def _file_pairs(scene_path: Path, episodes_path: Path) -> tuple[list[tuple[Scene, Episode]], str]:
    import hashlib

    from cpartnr.errors import InputFileError
    from cpartnr.scene.models import load_scene
    from cpartnr.tasks.models import load_episodes

    scene = load_scene(scene_path)
    episodes = load_episodes(episodes_path)
    for line, e in enumerate(episodes, start=1):
        if e.scene_id != scene.scene_id:
            reason = f"scene {e.scene_id!r} is not the given scene {scene.scene_id!r}"
            raise InputFileError(episodes_path, f"episode {line}", reason)
    digest = hashlib.sha256(scene_path.read_bytes() + episodes_path.read_bytes()).hexdigest()
    return [(scene, e) for e in episodes], digest


# --- one episode, end to end ----------------------------------------------------------


def oracle_row(scene: Scene, episode: Episode, opts: Options) -> dict[str, Any]:
    """Solve, schedule and replay one episode; the JSON object ``--json`` prints."""
    from cpartnr.planning import PlanStatus, build_schedule, compile_task, solve_episode

    wall = time.perf_counter()
    result = solve_episode(
        scene,
        episode,
        planner=opts.planner,
        search=opts.search,
        time_limit=opts.time_limit,
        cache_dir=opts.cache,
    )
    row: dict[str, Any] = {
        "episode_id": episode.episode_id,
        "scene_id": scene.scene_id,
        "categories": list(episode.categories),
        "status": result.status.value,
        "reason": result.reason,
        "plan": [],
        "plan_length": result.plan_length,
        "cost_steps": result.cost_steps,
        "makespan_steps": None,
        "robot_share": None,
        "solve_s": round(result.solve_s, 4),
        "cached": result.cached,
        "sim_success": None,
        "sim_steps": None,
        "sim": None,
    }
    if result.status == PlanStatus.SOLVED:
        schedule = build_schedule(compile_task(scene, episode), result.plan)
        row["plan"] = [_scheduled(a) for a in schedule.actions]
        row["makespan_steps"] = schedule.makespan
        row["robot_share"] = schedule.robot_share
        if opts.replay:
            row.update(_replay(scene, episode, schedule))
    row["wall_s"] = round(time.perf_counter() - wall, 4)
    return row


def _scheduled(action: Any) -> dict[str, Any]:
    return {
        "agent": action.agent,
        "action": str(action.step),
        "calls": [text for text, _ in action.calls],
        "start": action.start,
        "end": action.end,
    }


def _replay(scene: Scene, episode: Episode, schedule: Any) -> dict[str, Any]:
    import asyncio

    from cpartnr.agents.oracle import replay_schedule

    outcome, failures = asyncio.run(replay_schedule(scene, episode, schedule))
    m = outcome.metrics
    return {
        "sim_success": m.success,
        "sim_steps": m.sim_steps,
        "robot_share": m.robot_share,
        "sim": {
            "percent_complete": m.percent_complete,
            "truncated": m.truncated,
            "planning_cycles": dict(m.planning_cycles),
            "error": outcome.error,
            "failures": [list(f) for f in failures],
        },
    }


def _rows(
    pairs: list[tuple[Scene, Episode]], opts: Options, workers: int, show_progress: bool
) -> Iterator[dict[str, Any]]:
    """Every episode's row, in the given order, with a progress bar on a terminal."""
    from rich.progress import Progress

    with Progress(transient=True, disable=not (show_progress and sys.stderr.isatty())) as bar:
        job = bar.add_task("oracle", total=len(pairs))
        for row in _map(pairs, opts, workers):
            bar.advance(job)
            yield row


def _map(
    pairs: list[tuple[Scene, Episode]], opts: Options, workers: int
) -> Iterator[dict[str, Any]]:
    if workers == 1 or len(pairs) <= 1:
        for scene, episode in pairs:
            yield oracle_row(scene, episode, opts)
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from cpartnr.planning import load_domain

    load_domain()  # read once here; forked workers inherit it
    context = multiprocessing.get_context("fork")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        scenes = [s for s, _ in pairs]
        eps = [e for _, e in pairs]
        yield from pool.map(oracle_row, scenes, eps, [opts] * len(pairs), chunksize=4)


# --- output ---------------------------------------------------------------------------


class _ResultSink:
    """results.jsonl of a run directory: a new run, or an existing run's (appended to).

    ``done`` holds the episodes that already have an ``ok`` oracle line there; they are
    not solved again.
    """

    def __init__(self, rundir: Any, done: set[str]) -> None:
        self.rundir = rundir
        self.done = done

    @classmethod
    def open(cls, path: Path, opts: Options, checksum: str) -> _ResultSink:
        from cpartnr.runner.rundir import RUN_FILE, RunDir, load_results

        if (path / RUN_FILE).exists():
            meta = json.loads((path / RUN_FILE).read_text(encoding="utf-8"))
            records = load_results(path / "results.jsonl")
            done = {r.episode_id for r in records if r.agents == ORACLE and r.status == "ok"}
            return cls(RunDir(path, str(meta.get("run_id", path.name)), records), done)
        config = {"agents": ORACLE, "planner": opts.planner, "search": opts.search}
        config["time_limit"] = str(opts.time_limit)
        return cls(RunDir.open(path, config, resume=False, dataset_checksum=checksum), set())

    def write(self, row: dict[str, Any]) -> None:
        self.rundir.append(record_of(row, self.rundir.run_id).model_dump_json())

    def close(self) -> None:
        self.rundir.close()


def record_of(row: dict[str, Any], run_id: str) -> Any:
    """A row as a ``results.jsonl`` line (condition and agents ``oracle``)."""
    from cpartnr.runner.records import PlanningCycles, ResultRecord

    sim = row["sim"] or {}
    solved = row["status"] == "solved"
    error = None if solved else f"oracle {row['status']}: {row['reason']}"
    if solved and sim.get("error"):
        error = f"replay: {sim['error']}"
    return ResultRecord(
        run_id=run_id,
        episode_id=row["episode_id"],
        scene_id=row["scene_id"],
        condition=ORACLE,
        agents=ORACLE,
        categories=row["categories"],
        status="ok" if error is None else "error",
        error=error,
        success=bool(row["sim_success"]),
        percent_complete=float(sim.get("percent_complete", 0.0)),
        sim_steps=int(row["sim_steps"] or 0),
        truncated=bool(sim.get("truncated", False)),
        planning_cycles=PlanningCycles(**sim.get("planning_cycles", {})),
        robot_share=row["robot_share"],
        wall_s=float(row["wall_s"]),
        makespan_steps=row["makespan_steps"],
        plan_length=row["plan_length"] if solved else None,
        solve_s=row["solve_s"],
    )


def _summary(rows: list[dict[str, Any]], wall: float, workers: int) -> None:
    from collections import Counter

    from rich.markup import escape
    from rich.table import Table

    console = output.console()
    statuses = Counter(r["status"] for r in rows)
    solve = [r["solve_s"] for r in rows if not r["cached"]]
    spans = [r["makespan_steps"] for r in rows if r["makespan_steps"] is not None]
    table = Table(title=f"oracle: {len(rows)} episodes")
    table.add_column("figure")
    table.add_column("value", justify="right")
    for status in ("solved", "unsolvable", "timeout", "error"):
        table.add_row(status, str(statuses.get(status, 0)))
    table.add_row("replay success", str(sum(1 for r in rows if r["sim_success"])))
    table.add_row("cached", str(sum(1 for r in rows if r["cached"])))
    table.add_row("median solve s", f"{statistics.median(solve):.3f}" if solve else "-")
    table.add_row("worst solve s", f"{max(solve):.3f}" if solve else "-")
    table.add_row("median makespan", f"{statistics.median(spans):.0f}" if spans else "-")
    table.add_row(f"wall s ({workers} workers)", f"{wall:.1f}")
    console.print(table)
    for r in rows:
        if not _ok(r):
            detail = r["reason"] or json.dumps((r["sim"] or {}).get("failures"))
            console.print(
                f"{r['episode_id']}: {r['status']}, replay {r['sim_success']}: {escape(detail)}"
            )
