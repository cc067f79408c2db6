"""Reading a run directory (schemas.md, "A run directory") into pandas, for reports and notebooks.

:func:`load_results` gives one row per episode x condition x agents, with the nested fields
of :class:`~cpartnr.runner.records.ResultRecord` flattened into columns. Nothing here
re-runs anything: the run directory is the only input.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

from cpartnr.errors import InputFileError
from cpartnr.runner.rundir import EVENTS_DIR, RESULTS_FILE, RUN_FILE

if TYPE_CHECKING:
    import pandas as pd

    from cpartnr.jsontypes import JSONObject
    from cpartnr.runner.records import ResultRecord

ORACLE = "oracle"
CATEGORIES: tuple[str, ...] = ("constraint_free", "spatial", "temporal", "heterogeneous")
"""PARTNR's task categories, in the order the report shows them."""
KEY = ("episode_id", "condition", "agents")

COLUMNS: tuple[str, ...] = (
    "run_id",
    "episode_id",
    "scene_id",
    "condition",
    "agents",
    "categories",
    *(f"cat_{c}" for c in CATEGORIES),
    "status",
    "error",
    "success",
    "percent_complete",
    "sim_steps",
    "truncated",
    "planning_cycles_robot",
    "planning_cycles_human",
    "messages_attempted",
    "messages_delivered",
    "messages_failed",
    "messages_failed_by_reason",
    "dialogue_length",
    "communicated",
    "wake_ups",
    "robot_share",
    "wall_s",
    "llm_calls",
    "llm_prompt_tokens",
    "llm_completion_tokens",
    "llm_cache_hits",
    "llm_parse_errors",
    "makespan_steps",
    "plan_length",
    "solve_s",
    "best_plan_steps",
    "lower_bound_steps",
    "plan_status",
)
"""The columns of :func:`load_results`, in order."""


def _flatten(rec: ResultRecord) -> dict[str, object]:
    cats = tuple(rec.categories)
    row: dict[str, object] = {
        "run_id": rec.run_id,
        "episode_id": rec.episode_id,
        "scene_id": rec.scene_id,
        "condition": rec.condition,
        "agents": rec.agents,
        "categories": cats,
        **{f"cat_{c}": c in cats for c in CATEGORIES},
        "status": rec.status,
        "error": rec.error,
        "success": rec.success,
        "percent_complete": rec.percent_complete,
        "sim_steps": rec.sim_steps,
        "truncated": rec.truncated,
        "planning_cycles_robot": rec.planning_cycles.agent_0,
        "planning_cycles_human": rec.planning_cycles.agent_1,
        "messages_attempted": rec.messages.attempted,
        "messages_delivered": rec.messages.delivered,
        "messages_failed": rec.messages.failed,
        "messages_failed_by_reason": dict(rec.messages.failed_by_reason),
        "dialogue_length": rec.dialogue_length,
        "communicated": rec.dialogue_length > 0 or rec.messages.attempted > 0,
        "wake_ups": rec.wake_ups,
        "robot_share": rec.robot_share,
        "wall_s": rec.wall_s,
        "llm_calls": rec.llm.calls,
        "llm_prompt_tokens": rec.llm.prompt_tokens,
        "llm_completion_tokens": rec.llm.completion_tokens,
        "llm_cache_hits": rec.llm.cache_hits,
        "llm_parse_errors": rec.llm.parse_errors,
        "makespan_steps": rec.makespan_steps,
        "plan_length": rec.plan_length,
        "solve_s": rec.solve_s,
        "best_plan_steps": rec.oracle.best_plan_steps if rec.oracle else None,
        "lower_bound_steps": rec.oracle.lower_bound_steps if rec.oracle else None,
        "plan_status": rec.oracle.plan_status if rec.oracle else None,
    }
    return row


def records_frame(records: Iterable[ResultRecord]) -> pd.DataFrame:
    """The frame of :func:`load_results` from records already in memory.

    A key (episode, condition, agents) that occurs more than once keeps its last line: a
    resumed run appends the re-run of an episode that had ended with ``status: error``.
    """
    import pandas as pd

    rows = {(r.episode_id, r.condition, r.agents): _flatten(r) for r in records}
    frame = pd.DataFrame(list(rows.values()), columns=list(COLUMNS))
    numeric = ("robot_share", "makespan_steps", "plan_length", "solve_s")
    for col in (*numeric, "best_plan_steps", "lower_bound_steps"):
        frame[col] = pd.to_numeric(frame[col], errors="coerce").astype("float64")
    for col in ("success", "truncated", "communicated", *(f"cat_{c}" for c in CATEGORIES)):
        frame[col] = frame[col].astype(bool)
    return frame.reset_index(drop=True)


def results_path(run_dir: Path | str) -> Path:
    """The ``results.jsonl`` of a run directory, or a one-line error if there is none."""
    root = Path(run_dir)
    if not root.is_dir():
        raise InputFileError(root, "", "no such run directory")
    path = root / RESULTS_FILE
    if not path.is_file():
        raise InputFileError(path, "", "no such file (is this a run directory?)")
    return path


def load_results(run_dir: Path | str) -> pd.DataFrame:
    """Load a run's ``results.jsonl``: one row per episode x condition x agents.

    Every line is validated as a :class:`~cpartnr.runner.records.ResultRecord`; a bad line
    raises :class:`~cpartnr.errors.InputFileError` naming the line, field and reason, but
    a cut-off last line (the run was killed mid-write) is left out with a note on stderr.
    Columns are :data:`COLUMNS`: nested fields are flattened (``planning_cycles_robot``,
    ``messages_failed_by_reason`` ...), ``cat_<category>`` flags membership of each task
    category, and ``communicated`` is true when an agent called SendMessageTool.
    Oracle lines have ``agents == condition == "oracle"``; their ``best_plan_steps``
    (the best plan's makespan, equal to its replay), ``lower_bound_steps`` and
    ``plan_status`` come from the line's ``oracle`` figures (NaN / None elsewhere).

    Args:
        run_dir: the run directory (``runs/<run_id>``).
    """
    from cpartnr.io import iter_jsonl_models, torn_notice
    from cpartnr.runner.records import ResultRecord

    path = results_path(run_dir)
    # A cut-off last line (a kill mid-write) is left out, and said so in one line.
    return records_frame(iter_jsonl_models(ResultRecord, path, torn_notice(path)))


def load_run_config(run_dir: Path | str) -> JSONObject:
    """The run's ``run.json`` as a dict; empty when the run has none."""
    from cpartnr.io import read_json

    path = Path(run_dir) / RUN_FILE
    if not path.is_file():
        return {}
    data = read_json(path)
    if not isinstance(data, dict):
        raise InputFileError(path, "", "must hold a JSON object")
    return data


def events_path(run_dir: Path | str, condition: str, episode_id: str) -> Path:
    """Where the event log of one episode under one condition lives."""
    return Path(run_dir) / EVENTS_DIR / condition / f"{episode_id}.jsonl"


def _read_with_events_module(path: Path) -> list[JSONObject] | None:
    try:
        from cpartnr.sim.events import EventLog
    except ImportError:
        return None
    try:
        return [event.model_dump(mode="json") for event in EventLog.read_jsonl(path)]
    except InputFileError:
        # A log from another version of the engine: fall back to the raw lines, which the
        # timeline reads defensively anyway.
        return None


def _read_raw(path: Path) -> list[JSONObject]:
    from cpartnr.io import iter_json_lines

    return [
        data
        for _, data in iter_json_lines(path)
        if isinstance(data, dict) and isinstance(data.get("kind"), str)
    ]


def read_events(path: Path | str) -> list[JSONObject]:
    """The events of one event log as dicts with a ``kind`` (lines without one are skipped).

    Validated with :meth:`cpartnr.sim.events.EventLog.read_jsonl`; a log that does not
    validate (written by another engine version) is read line by line instead, keeping
    every JSON object that has a ``kind``.
    """
    p = Path(path)
    if not p.is_file():
        raise InputFileError(p, "", "no such event log")
    parsed = _read_with_events_module(p)
    return parsed if parsed is not None else _read_raw(p)


def logged_conditions(run_dir: Path | str, episode_id: str) -> list[str]:
    """The conditions that have an event log of ``episode_id``, sorted."""
    root = Path(run_dir) / EVENTS_DIR
    if not root.is_dir():
        return []
    return sorted(d.name for d in root.iterdir() if (d / f"{episode_id}.jsonl").is_file())


def logged_episodes(run_dir: Path | str) -> set[str]:
    """Every episode id that has an event log under some condition."""
    root = Path(run_dir) / EVENTS_DIR
    if not root.is_dir():
        return set()
    return {p.stem for d in root.iterdir() if d.is_dir() for p in d.glob("*.jsonl")}
