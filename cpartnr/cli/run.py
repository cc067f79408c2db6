"""`cpartnr run` and `cpartnr ablate`: sweeps of episodes x conditions into a run directory.

``run`` plays one condition; ``ablate`` plays all five on the same episodes, adds the
oracle's row when the oracle is installed, prints the Table-1-shaped summary and builds
the report. Their options are generated from the configuration models
(:mod:`cpartnr.runner.config`); the sweep itself is :func:`cpartnr.runner.sweep.run_sweep`.
Only typer is imported here; everything else is imported when a command runs.
"""

import importlib
import sys
from pathlib import Path
from typing import Any

import typer

from cpartnr.cli import output
from cpartnr.cli.options import Given, add_lazy, with_sections


def run_command(given: Given) -> None:
    """Play episodes under one condition into a run directory."""
    cfg = given.sweep()
    _execute("run", (cfg.sim.condition,), cfg, oracle=False, report=False)


def ablate_command(
    oracle: bool = typer.Option(True, "--oracle/--no-oracle", help="Add the oracle's row."),
    report: bool = typer.Option(True, "--report/--no-report", help="Build the report at the end."),
    given: Given | None = None,
) -> None:
    """Play all five conditions on the same episodes, then print the Table-1-shaped summary."""
    from cpartnr.sim.config import CONDITIONS

    assert given is not None
    _execute("ablate", CONDITIONS, given.sweep(), oracle=oracle, report=report)


def _run() -> Any:
    """Play episodes under one condition into a run directory."""
    from cpartnr.runner.config import LLM, RUN, SIM

    return with_sections(run_command, [RUN, SIM, LLM])


def _ablate() -> Any:
    """Play all five conditions on the same episodes, then print the Table-1-shaped summary."""
    from cpartnr.runner.config import LLM, RUN, SIM

    sim = SIM.with_(exclude=SIM.exclude | {"condition"})
    return with_sections(ablate_command, [RUN, sim, LLM])


def register(app: typer.Typer) -> None:
    """Add ``run`` and ``ablate`` to the app."""
    add_lazy(app, "run", _run)
    add_lazy(app, "ablate", _ablate)


def _execute(
    command: str, conditions: tuple[str, ...], cfg: Any, *, oracle: bool, report: bool
) -> None:
    from cpartnr.runner.progress import LineProgress, RichProgress
    from cpartnr.runner.sweep import run_sweep

    console = output.console()
    every = cfg.run.progress_every
    progress = RichProgress(command) if sys.stderr.isatty() else LineProgress(command, every)
    outcome = run_sweep(command, conditions, cfg, argv=sys.argv, progress=progress)
    stats, request = outcome.stats, outcome.request
    assert request is not None
    how = (
        f"up to {request.llm.max_in_flight} in flight"
        if request.uses_llm
        else f"{request.workers} workers"
    )
    console.print(
        f"{stats.ran} episodes run ({stats.skipped} already done) in {stats.wall_s:.2f} s "
        f"({stats.rate:,.1f} episodes/s, {how}); {stats.errors} errors"
    )
    if request.uses_llm:
        console.print(_llm_line(request, stats))
    if oracle:
        console.print(_run_oracle(outcome.path, request.split, outcome.episodes, request.workers))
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


def _llm_line(request: Any, stats: Any) -> str:
    """The LLM side of the summary: models, schema dialect, how tokens were counted."""
    agents = request.agent_llm()
    models = ", ".join(f"{a} {o.model}" for a, o in agents.items())
    schema = "/".join(sorted({o.resolved_schema_format for o in agents.values()}))
    mode = "/".join(sorted({o.action_mode for o in agents.values()}))
    counted = ", ".join(stats.token_methods) or "not counted (no context limit)"
    return f"llm: {models}; {mode} answers, schema dialect {schema}; prompt tokens: {counted}"


def _check_errors(records: list[Any], limit: float) -> None:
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


def _print_summary(path: Path, console: Any) -> list[Any]:
    from cpartnr.runner.rundir import RESULTS_FILE, read_results
    from cpartnr.runner.summary import render

    records = [record for record, _ in read_results(path / RESULTS_FILE)[0]]
    render(records, console, title=f"{path.name}: Table 1 shape")
    return records


def _run_oracle(path: Path, split: str, episodes: list[Any], workers: int) -> str:
    """Add the oracle's lines for these episodes to the run directory, if the oracle exists.

    The oracle caches its plans by episode checksum (in the user cache folder), so a
    second ablation costs little.
    """
    try:
        oracle = importlib.import_module("cpartnr.runner.oracle")
        cache = importlib.import_module("cpartnr.planning.cache")
    except ImportError:
        return "oracle: not installed here; no oracle row"
    ids = [e.episode_id for e in episodes]
    pairs, checksum = oracle.load_pairs(split, None, None, ids)
    options = oracle.OracleOptions(cache=cache.default_cache_dir())
    request = oracle.OracleRequest(pairs, checksum, options, workers, path, tuple(sys.argv))
    rows = oracle.run_oracle(request)
    failed = [r["episode_id"] for r in rows if not oracle.row_ok(r)]
    if failed:
        return f"oracle: {len(failed)} episodes not solved or not replayed, e.g. {failed[0]}"
    return f"oracle: {len(rows)} rows added"


def _check_bounds(records: list[Any], split: str, episodes: list[Any]) -> Any:
    """Every successful line against its episode's lower bound (None: no oracle here)."""
    try:
        oracle = importlib.import_module("cpartnr.runner.oracle")
        check = importlib.import_module("cpartnr.runner.oracle_bound")
    except ImportError:
        return None
    pairs, _ = oracle.load_pairs(split, None, None, [e.episode_id for e in episodes])
    return check.check_bounds(records, pairs)


def _build_report(path: Path) -> str:
    try:
        module = importlib.import_module("cpartnr.report")
    except ImportError:
        return "report: not installed here"
    build = getattr(module, "build_report", None)
    if build is None:
        return "report: cpartnr.report has no build_report"
    return f"report: {build(path)}"
