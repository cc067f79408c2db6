"""`cpartnr run` and `cpartnr ablate`: sweeps of episodes x conditions into a run directory.

``run`` plays one condition; ``ablate`` plays all five on the same episodes, adds the
oracle's row when the oracle is installed, prints the Table-1-shaped summary and builds
the report. Their options are generated from the configuration models
(:mod:`cpartnr.runner.config`); the sweep itself is :func:`cpartnr.runner.sweep.run_sweep`.
Only typer is imported here; everything else is imported when a command runs.
"""

import importlib
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import typer

from cpartnr.cli import output
from cpartnr.cli.options import Given, add_lazy, with_sections

if TYPE_CHECKING:
    from rich.console import Console

    from cpartnr.protocol.conditions import Condition
    from cpartnr.runner.config import OracleConfig, SweepConfig
    from cpartnr.runner.interrupts import SweepInterrupted
    from cpartnr.runner.oracle_bound import BoundCheck
    from cpartnr.runner.records import ResultRecord
    from cpartnr.runner.sweep import SweepRequest, SweepStats
    from cpartnr.tasks.models import Episode


def run_command(given: Given) -> None:
    """Play episodes under one condition into a run directory."""
    cfg = given.sweep()
    if "condition" not in given.merged()["sim"]:
        # One condition, said out loud: a user who expected all five learns of ablate.
        output.console().print(
            f"condition: {cfg.sim.condition} (the default; --condition NAME plays another, "
            "cpartnr ablate plays all five)"
        )
    _execute("run", (cfg.sim.condition,), cfg, oracle=None, report=False)


def ablate_command(given: Given | None = None) -> None:
    """Play all five conditions on the same episodes, then print the Table-1-shaped summary."""
    from cpartnr.runner.config import AblateConfig, OracleConfig
    from cpartnr.sim.config import CONDITIONS

    assert given is not None
    cfg = given.sweep()
    run = cfg.run
    assert isinstance(run, AblateConfig)
    # [oracle] checked first
    oracle = given.model("oracle", OracleConfig) if run.oracle else None
    workers = given.merged()["oracle"].get("workers")
    assert workers is None or isinstance(workers, int)
    _execute("ablate", CONDITIONS, cfg, oracle=oracle, report=run.report, oracle_workers=workers)


def _run() -> Callable[..., None]:
    """Play episodes under one condition into a run directory."""
    from cpartnr.runner.config import LLM, RUN, SIM

    return with_sections(run_command, [RUN, SIM, LLM])


def _ablate() -> Callable[..., None]:
    """Play all five conditions on the same episodes, then print the Table-1-shaped summary."""
    from cpartnr.runner.config import ABLATE_ORACLE, ABLATE_RUN, LLM, SIM

    sim = SIM.with_(exclude=SIM.exclude | {"condition"})
    return with_sections(ablate_command, [ABLATE_RUN, sim, LLM, ABLATE_ORACLE])


def register(app: typer.Typer) -> None:
    """Add ``run`` and ``ablate`` to the app."""
    add_lazy(app, "run", _run)
    add_lazy(app, "ablate", _ablate)


def _execute(
    command: str,
    conditions: "tuple[Condition, ...]",
    cfg: "SweepConfig",
    *,
    oracle: "OracleConfig | None",
    report: bool,
    oracle_workers: int | None = None,
) -> None:
    from cpartnr.runner.progress import progress_for
    from cpartnr.runner.sweep import run_sweep

    console = output.console()
    every = cfg.run.progress_every
    progress = progress_for(command, every)
    from cpartnr.runner.interrupts import SweepInterrupted

    try:
        outcome = run_sweep(command, conditions, cfg, argv=sys.argv, progress=progress)
    except SweepInterrupted as stop:
        print(_interrupted_line(command, stop), file=sys.stderr, flush=True)
        raise typer.Exit(130) from None
    stats, request = outcome.stats, outcome.request
    assert request is not None
    llm = request.llm
    flying = llm.max_in_flight if request.uses_llm and llm is not None else None
    how = f"up to {flying} in flight" if flying is not None else f"{request.workers} workers"
    console.print(
        f"{stats.ran} episodes run ({stats.skipped} already done) in {stats.wall_s:.2f} s "
        f"({stats.rate:,.1f} episodes/s, {how}); {stats.errors} errors"
    )
    if request.uses_llm:
        console.print(_llm_line(request, stats))
    if oracle is not None:
        workers = oracle_workers or request.workers
        try:
            row = _run_oracle(outcome.path, request.split, outcome.episodes, workers, oracle)
        except KeyboardInterrupt:
            halted = SweepInterrupted(outcome.path, stats)
            print(_interrupted_line(command, halted, "during the oracle row"), file=sys.stderr)
            raise typer.Exit(130) from None
        console.print(row)
    records = _print_summary(outcome.path, console)
    console.print(f"results: {outcome.path / 'results.jsonl'}")
    bounds = _check_bounds(records, request.split, outcome.episodes)
    if bounds is not None:
        console.print(bounds.summary())
    if report:
        console.print(_build_report(outcome.path))
    _check_errors(records, cfg.run.max_error_rate)
    if bounds is not None and bounds.below:
        for line in bounds.below:
            print(f"error: {line.sentence()}", file=sys.stderr)
        raise typer.Exit(1)


def _interrupted_line(command: str, stop: "SweepInterrupted", when: str = "") -> str:
    """One line after Ctrl-C: what finished, where, and the command that finishes the run."""
    import shlex

    args = [a for a in sys.argv[1:] if a != "--resume"]
    if not any(a == "--out" or a.startswith("--out=") for a in args):
        args += ["--out", str(stop.path)]
    again = shlex.join(["cpartnr", *args, "--resume"])
    stats = stop.stats
    before = f" ({stats.skipped} before this run)" if stats.skipped else ""
    during = f" {when}" if when else ""
    return (
        f"interrupted{during}: {stop.done} of {stats.total} episodes finished{before}, "
        f"kept in {stop.path}; to finish: {again}"
    )


def _llm_line(request: "SweepRequest", stats: "SweepStats") -> str:
    """The LLM side of the summary: models, schema dialect, how tokens were counted."""
    agents = request.agent_llm()
    models = ", ".join(f"{a} {o.model}" for a, o in agents.items())
    schema = "/".join(sorted({o.resolved_schema_format for o in agents.values()}))
    mode = "/".join(sorted({o.action_mode for o in agents.values()}))
    counted = ", ".join(stats.token_methods) or "not counted (no context limit)"
    return f"llm: {models}; {mode} answers, schema dialect {schema}; prompt tokens: {counted}"


def _check_errors(records: "list[ResultRecord]", limit: float) -> None:
    """Exit 1 with one sentence when the share of ``error`` lines is above ``limit``."""
    errors = [r for r in records if r.status == "error"]
    share = len(errors) / len(records) if records else 0.0
    if share > limit:
        print(
            f"error: {len(errors)} of {len(records)} episodes failed ({share:.1%}, above "
            f"--max-error-rate {limit:g}), e.g. {errors[0].episode_id}: {errors[0].error}; "
            "the results are kept, and --resume reruns the failed ones",
            file=sys.stderr,
        )
        raise typer.Exit(1)


def _print_summary(path: Path, console: "Console") -> "list[ResultRecord]":
    from cpartnr.runner.rundir import RESULTS_FILE, read_results
    from cpartnr.runner.summary import render

    records = [record for record, _ in read_results(path / RESULTS_FILE)[0]]
    render(records, console, title=f"{path.name}: Table 1 shape")
    return records


def _run_oracle(
    path: Path, split: str, episodes: "list[Episode]", workers: int, cfg: "OracleConfig"
) -> str:
    """Add the oracle's lines for these episodes to the run directory, if the oracle exists.

    ``cfg`` is the :class:`~cpartnr.runner.config.OracleConfig` of the ``[oracle]`` table
    (its ``out`` is the run directory itself). The oracle caches its plans by episode
    checksum (in the user cache folder), so a second ablation costs little.
    """
    try:
        oracle = importlib.import_module("cpartnr.runner.oracle")
        cache = importlib.import_module("cpartnr.planning.cache")
    except ImportError:
        return "oracle: not installed here; no oracle row"
    ids = [e.episode_id for e in episodes]
    pairs, checksum = oracle.load_pairs(split, None, None, ids)
    folder = None if cfg.no_cache else (cfg.cache or cache.default_cache_dir())
    options = oracle.OracleOptions(cfg.planner, cfg.search, cfg.time_limit, folder, cfg.replay)
    ray = (cfg.executor, cfg.ray_address)
    request = oracle.OracleRequest(pairs, checksum, options, workers, path, tuple(sys.argv), *ray)
    rows = oracle.run_oracle(request)
    failed = [r["episode_id"] for r in rows if not oracle.row_ok(r)]
    if failed:
        return f"oracle: {len(failed)} episodes not solved or not replayed, e.g. {failed[0]}"
    return f"oracle: {len(rows)} rows added"


def _check_bounds(
    records: "list[ResultRecord]", split: str, episodes: "list[Episode]"
) -> "BoundCheck | None":
    """Every successful line against its episode's lower bound (None: no oracle here)."""
    try:
        oracle = importlib.import_module("cpartnr.runner.oracle")
        check = importlib.import_module("cpartnr.runner.oracle_bound")
    except ImportError:
        return None
    pairs, _ = oracle.load_pairs(split, None, None, [e.episode_id for e in episodes])
    found: BoundCheck = check.check_bounds(records, pairs)
    return found


def _build_report(path: Path) -> str:
    try:
        module = importlib.import_module("cpartnr.report")
    except ImportError:
        return "report: not installed here"
    build = getattr(module, "build_report", None)
    if build is None:
        return "report: cpartnr.report has no build_report"
    return f"report: {build(path)}"
