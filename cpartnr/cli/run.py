"""`cpartnr run` and `cpartnr ablate`: sweeps of episodes x conditions into a run directory.

``run`` plays one condition; ``ablate`` plays all five on the same episodes, adds the
oracle's row when the oracle is installed, prints the Table-1-shaped summary and builds
the report. Both take the same options: the episode selection, the agents (scripted, LLM
or a mix), every channel and simulator option of semantics.md, and the LLM settings.
Only typer is imported here; everything else is imported when a command runs.
"""

import functools
import importlib
import inspect
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import typer

from cpartnr.cli import output

SWEEP_KINDS = ("scripted", "llm")
"""Agent kinds that can play a sweep (the others need per-episode inputs)."""


@dataclass(frozen=True)
class RunOptions:
    """The options ``run`` and ``ablate`` share (see ``cpartnr run --help``)."""

    agents: str
    robot: str | None
    human: str | None
    split: str
    limit: int | None
    episodes: str | None
    categories: str | None
    seed: int
    out: Path | None
    workers: int | None
    resume: bool
    save_events: bool | None
    range_m: float | None
    range_metric: str | None
    wake_up: bool | None
    view_radius: float | None
    robot_sees_human: bool | None
    place_checks_open: bool | None
    interrupt_on_message: bool | None
    loss_probability: float | None
    latency: int | None
    max_chars: int | None
    feedback_preset: str | None
    step_limit: int | None
    max_planning_cycles: int | None
    list_states: bool | None
    llm: list[str] | None
    model: str | None
    action_mode: str | None
    temperature: float | None
    max_tokens: int | None
    cache: Path | None
    max_in_flight: int | None
    prompts: Path | None
    llm_timeout: float | None
    llm_retries: int | None
    endpoint: str | None
    schema_format: str | None


def _opt(default: Any, *names: str, help: str, **kw: Any) -> Any:
    return typer.Option(default, *names, help=help, **kw)


_SIM = "Simulator"
_LLM = "LLM agents"
_SHARED: dict[str, tuple[Any, Any]] = {
    "agents": (str, _opt("scripted", "--agents", help="Kind of both agents: scripted or llm.")),
    "robot": (str | None, _opt(None, "--robot", help="Kind of the robot (agent_0), for mixes.")),
    "human": (str | None, _opt(None, "--human", help="Kind of the human (agent_1), for mixes.")),
    "split": (str, _opt("val", "--split", help="A split under tasks/ (val) or a dataset folder.")),
    "limit": (int | None, _opt(None, "--limit", min=1, help="Only the first N selected episodes.")),
    "episodes": (str | None, _opt(None, "--episodes", help="Comma-separated episode ids.")),
    "categories": (
        str | None,
        _opt(None, "--categories", help="Comma-separated categories (any of): spatial, ..."),
    ),
    "seed": (int, _opt(0, "--seed", help="The episodes' seed (message loss draws).")),
    "out": (Path | None, _opt(None, "--out", help="Run directory (default runs/<cmd>-<time>).")),
    "workers": (
        int | None,
        _opt(None, "--workers", min=1, help="Worker processes (default: the number of cores)."),
    ),
    "resume": (bool, _opt(False, "--resume", help="Run only what results.jsonl lacks.")),
    "save_events": (
        bool | None,
        _opt(
            None,
            "--save-events/--no-save-events",
            help="Write episodes/<condition>/<id>.jsonl (default: on for LLM agents only).",
        ),
    ),
    "range_m": (
        float | None,
        _opt(
            None,
            "--range",
            help="Delivery range in metres; inf, or 0 for same room only (default: 7.0).",
            rich_help_panel=_SIM,
        ),
    ),
    "range_metric": (
        str | None,
        _opt(
            None,
            "--range-metric",
            help="euclidean (walls do not block) or geodesic.",
            rich_help_panel=_SIM,
        ),
    ),
    "wake_up": (
        bool | None,
        _opt(
            None,
            "--wake-up/--no-wake-up",
            help="A message wakes a Done agent (default: on).",
            rich_help_panel=_SIM,
        ),
    ),
    "view_radius": (
        float | None,
        _opt(
            None,
            "--view-radius",
            help="How far an agent sees, in metres (default: 4.0).",
            rich_help_panel=_SIM,
        ),
    ),
    "robot_sees_human": (
        bool | None,
        _opt(
            None,
            "--robot-sees-human/--no-robot-sees-human",
            help="The robot's graph gets what the human sees and does (default: on).",
            rich_help_panel=_SIM,
        ),
    ),
    "place_checks_open": (
        bool | None,
        _opt(
            None,
            "--place-checks-open/--no-place-checks-open",
            help="Placing within a closed furniture fails (default: on).",
            rich_help_panel=_SIM,
        ),
    ),
    "interrupt_on_message": (
        bool | None,
        _opt(
            None,
            "--interrupt-on-message/--no-interrupt-on-message",
            help="A message cuts Wait and Explore short (default: off).",
            rich_help_panel=_SIM,
        ),
    ),
    "loss_probability": (
        float | None,
        _opt(
            None,
            "--loss-probability",
            help="Chance a deliverable message is lost (default: 0).",
            rich_help_panel=_SIM,
        ),
    ),
    "latency": (
        int | None,
        _opt(
            None,
            "--latency",
            help="Steps between a send and its delivery (default: 0).",
            rich_help_panel=_SIM,
        ),
    ),
    "max_chars": (
        int | None,
        _opt(
            None,
            "--max-chars",
            help="Longer messages are cut to this length (default: none).",
            rich_help_panel=_SIM,
        ),
    ),
    "feedback_preset": (
        str | None,
        _opt(
            None,
            "--feedback-preset",
            help="Feedback wording: paper or original.",
            rich_help_panel=_SIM,
        ),
    ),
    "step_limit": (
        int | None,
        _opt(
            None,
            "--step-limit",
            help="Steps before an episode is cut (default: 20000).",
            rich_help_panel=_SIM,
        ),
    ),
    "max_planning_cycles": (
        int | None,
        _opt(
            None,
            "--max-planning-cycles",
            help="Cycles before an agent is made Done (default: 50).",
            rich_help_panel=_SIM,
        ),
    ),
    "list_states": (
        bool | None,
        _opt(
            None,
            "--list-states/--no-list-states",
            help="List object states in world texts (default: off).",
            rich_help_panel=_SIM,
        ),
    ),
    "llm": (
        list[str] | None,
        _opt(
            None,
            "--llm",
            help="'local' (embedded server) or a server URL; repeat for several.",
            rich_help_panel=_LLM,
        ),
    ),
    "model": (
        str | None,
        _opt(None, "--model", help="Model name sent to the server.", rich_help_panel=_LLM),
    ),
    "action_mode": (
        str | None,
        _opt(None, "--action-mode", help="react or constrained.", rich_help_panel=_LLM),
    ),
    "temperature": (
        float | None,
        _opt(
            None, "--temperature", help="Sampling temperature (default: 0).", rich_help_panel=_LLM
        ),
    ),
    "max_tokens": (
        int | None,
        _opt(None, "--max-tokens", help="Completion budget per call.", rich_help_panel=_LLM),
    ),
    "cache": (
        Path | None,
        _opt(None, "--cache", help="SQLite response cache file.", rich_help_panel=_LLM),
    ),
    "max_in_flight": (
        int | None,
        _opt(
            None,
            "--max-in-flight",
            help="Requests (and episodes) in flight at once.",
            rich_help_panel=_LLM,
        ),
    ),
    "prompts": (
        Path | None,
        _opt(None, "--prompts", help="A folder of prompt templates.", rich_help_panel=_LLM),
    ),
    "llm_timeout": (
        float | None,
        _opt(None, "--llm-timeout", help="Timeout of one request, s.", rich_help_panel=_LLM),
    ),
    "llm_retries": (
        int | None,
        _opt(None, "--llm-retries", help="Retries after a failed request.", rich_help_panel=_LLM),
    ),
    "endpoint": (
        str | None,
        _opt(
            None,
            "--endpoint",
            help="chat (/v1/chat/completions) or completions (raw prompt).",
            rich_help_panel=_LLM,
        ),
    ),
    "schema_format": (
        str | None,
        _opt(
            None,
            "--schema-format",
            help="How constrained mode sends its schema: json_object (llama.cpp) or "
            "json_schema (vLLM, OpenAI).",
            rich_help_panel=_LLM,
        ),
    ),
}
assert set(_SHARED) == {f.name for f in fields(RunOptions)}


def shared_options(func: Callable[..., None]) -> Callable[..., None]:
    """Give a command the shared options; it receives them as ``opts: RunOptions``."""
    sig = inspect.signature(func)
    own = [p for name, p in sig.parameters.items() if name != "opts"]
    extra = [
        inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=opt, annotation=tp)
        for name, (tp, opt) in _SHARED.items()
    ]

    @functools.wraps(func)
    def wrapper(**kwargs: Any) -> None:
        shared = {name: kwargs.pop(name) for name in _SHARED}
        func(opts=RunOptions(**shared), **kwargs)

    params = own + extra
    wrapper.__signature__ = sig.replace(parameters=params)  # type: ignore[attr-defined]
    wrapper.__annotations__ = {p.name: p.annotation for p in params}
    return wrapper


def run_command(
    condition: str = typer.Option(
        "opaque", "--condition", help="no_message, opaque, binary, causal or traceable."
    ),
    opts: RunOptions | None = None,
) -> None:
    """Play episodes under one condition into a run directory."""
    from cpartnr.sim.config import CONDITIONS

    assert opts is not None
    if condition not in CONDITIONS:
        raise _error(
            f"--condition: unknown condition {condition!r}; use one of {', '.join(CONDITIONS)}"
        )
    _execute("run", (condition,), opts, oracle=False, report=False)


def ablate_command(
    oracle: bool = typer.Option(True, "--oracle/--no-oracle", help="Add the oracle's row."),
    report: bool = typer.Option(True, "--report/--no-report", help="Build the report at the end."),
    opts: RunOptions | None = None,
) -> None:
    """Play all five conditions on the same episodes, then print the Table-1-shaped summary."""
    from cpartnr.sim.config import CONDITIONS

    assert opts is not None
    _execute("ablate", CONDITIONS, opts, oracle=oracle, report=report)


def register(app: typer.Typer) -> None:
    """Add ``run`` and ``ablate`` to the app."""
    app.command("run")(shared_options(run_command))
    app.command("ablate")(shared_options(ablate_command))


def _error(message: str) -> Exception:
    from cpartnr.errors import CpartnrError

    return CpartnrError(message)


def _execute(
    command: str, conditions: tuple[str, ...], opts: RunOptions, *, oracle: bool, report: bool
) -> None:
    from cpartnr.runner.progress import RichProgress
    from cpartnr.runner.sweep import sweep

    request = _request(opts, conditions)
    out = opts.out or Path("runs") / f"{command}-{time.strftime('%Y%m%d-%H%M%S')}"
    console = output.console()
    outcome = sweep(
        request, out, resume=opts.resume, command=sys.argv, progress=RichProgress(command)
    )
    stats = outcome.stats
    how = (
        f"up to {request.llm.max_in_flight} in flight"
        if request.uses_llm
        else f"{request.workers} workers"
    )
    console.print(
        f"{stats.ran} episodes run ({stats.skipped} already done) in {stats.wall_s:.2f} s "
        f"({stats.rate:,.1f} episodes/s, {how}); {stats.errors} errors"
    )
    if oracle:
        console.print(_run_oracle(outcome.path, request.split, outcome.episodes, request.workers))
    _print_summary(outcome.path, console)
    console.print(f"results: {outcome.path / 'results.jsonl'}")
    if report:
        console.print(_build_report(outcome.path))


def _request(opts: RunOptions, conditions: tuple[str, ...]) -> Any:
    from cpartnr.runner.episode import AgentSpec
    from cpartnr.runner.sweep import SweepRequest, default_workers

    robot, human = opts.robot or opts.agents, opts.human or opts.agents
    for flag, kind in (("--robot", robot), ("--human", human)):
        if kind not in SWEEP_KINDS:
            name = "--agents" if kind == opts.agents else flag
            raise _error(
                f"{name}: kind {kind!r} cannot play a sweep; use one of {', '.join(SWEEP_KINDS)}"
            )
    uses_llm = "llm" in (robot, human)
    return SweepRequest(
        split=opts.split,
        conditions=conditions,
        robot=AgentSpec(robot),
        human=AgentSpec(human),
        sim=_sim_config(opts),
        limit=opts.limit,
        episode_ids=_split_list(opts.episodes),
        categories=_split_list(opts.categories),
        save_events=uses_llm if opts.save_events is None else opts.save_events,
        workers=opts.workers or default_workers(),
        llm=_llm_options(opts) if uses_llm else None,
    )


def _split_list(text: str | None) -> tuple[str, ...]:
    return tuple(p.strip() for p in (text or "").split(",") if p.strip())


_SIM_FIELDS = {
    "range": "range_m",
    "range_metric": "range_metric",
    "wake_up": "wake_up",
    "view_radius": "view_radius",
    "robot_sees_human": "robot_sees_human",
    "place_checks_open": "place_checks_open",
    "interrupt_on_message": "interrupt_on_message",
    "loss_probability": "loss_probability",
    "latency": "latency",
    "max_chars": "max_chars",
    "feedback_preset": "feedback_preset",
    "step_limit": "step_limit",
    "max_planning_cycles": "max_planning_cycles",
    "list_states": "list_states",
}
"""SimConfig field -> the RunOptions attribute that holds its flag's value."""


def _sim_config(opts: RunOptions) -> Any:
    from cpartnr.runner.options import sim_config

    values = {field: getattr(opts, attr) for field, attr in _SIM_FIELDS.items()}
    return sim_config({"seed": opts.seed, **values})


def _llm_options(opts: RunOptions) -> Any:
    from cpartnr.runner.options import llm_options

    values = {
        "model": opts.model,
        "action_mode": opts.action_mode,
        "temperature": opts.temperature,
        "max_tokens": opts.max_tokens,
        "cache_path": opts.cache,
        "max_in_flight": opts.max_in_flight,
        "prompts_dir": opts.prompts,
        "timeout_s": opts.llm_timeout,
        "max_retries": opts.llm_retries,
        "endpoint": opts.endpoint,
        "schema_format": opts.schema_format,
        "seed": opts.seed,
    }
    return llm_options(opts.llm or [], values)


def _print_summary(path: Path, console: Any) -> None:
    from cpartnr.runner.rundir import RESULTS_FILE, read_results
    from cpartnr.runner.summary import render

    records = [record for record, _ in read_results(path / RESULTS_FILE)[0]]
    render(records, console, title=f"{path.name}: Table 1 shape")


def _run_oracle(path: Path, split: str, episodes: list[Any], workers: int) -> str:
    """Add the oracle's lines for these episodes to the run directory, if the oracle exists.

    The oracle caches its plans by episode checksum, so a second ablation costs little.
    """
    try:
        importlib.import_module("cpartnr.planning")
        command = importlib.import_module("cpartnr.cli.oracle").oracle
    except (ImportError, AttributeError):
        return "oracle: not installed here; no oracle row"
    try:
        command(
            dataset=split, scene=None, episodes=None,
            episode_id=[e.episode_id for e in episodes], planner="fast-downward",
            search="lama-first", time_limit=60.0, workers=workers, out=path,
            cache=Path(".cache/oracle"), no_cache=False, replay=True, as_json=False,
        )  # fmt: skip
    except typer.Exit as exc:
        if exc.exit_code:
            return "oracle: some episodes were not solved or not replayed (see above)"
    return "oracle: rows added"


def _build_report(path: Path) -> str:
    try:
        module = importlib.import_module("cpartnr.report")
    except ImportError:
        return "report: not installed here"
    build = getattr(module, "build_report", None)
    if build is None:
        return "report: cpartnr.report has no build_report"
    return f"report: {build(path)}"
