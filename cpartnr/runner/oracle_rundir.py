"""The oracle's lines in a run directory, under the resume rules of every sweep.

``cpartnr oracle --out RUN_DIR`` writes into a new run directory, or adds the oracle's
lines to an existing one (an ``ablate`` run, or an earlier oracle run). Either way, as on
a sweep's resume, finished (``ok``) lines are kept and their episodes skipped, ``error``
lines are dropped and their episodes solved again, and a configuration other than the
one the directory's oracle lines were made with is refused, naming the field. A run the
oracle made keeps its configuration in run.json's ``config``; a sweep's run keeps the
oracle's under ``oracle`` (with the dataset checksum, which must be the run's).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Final

from cpartnr.errors import ConfigMismatchError
from cpartnr.runner.records import ResultRecord
from cpartnr.runner.rundir import RUN_FILE, RunDir, jsonable, load_results, write_atomic

ORACLE: Final = "oracle"
"""The ``condition`` and ``agents`` of every oracle line."""


def oracle_config(planner: str, search: str, time_limit: float) -> dict[str, str]:
    """The run.json configuration of the oracle's lines.

    With the oracle's version tag: lines of an older oracle (other schedules, no bound)
    are refused on resume, never mixed with new ones.
    """
    from cpartnr.planning.cache import ORACLE_VERSION

    return {
        "agents": ORACLE, "planner": planner, "search": search, "time_limit": str(time_limit),
        "oracle_version": ORACLE_VERSION,
    }  # fmt: skip


def open_oracle_rundir(
    path: Path, config: dict[str, str], checksum: str, command: list[str] | None = None
) -> tuple[RunDir, set[str]]:
    """Open (or create) a run directory for oracle lines: it, and the episodes already done.

    Raises:
        ConfigMismatchError: the directory's oracle lines (or its data) were made with
            another configuration.
        CpartnrError: ``results.jsonl`` without ``run.json``.
        InputFileError: a broken run.json or results line.
    """
    run_file = path / RUN_FILE
    argv = command or []
    if not run_file.exists():
        return RunDir.open(
            path, config, resume=False, dataset_checksum=checksum, command=argv
        ), set()
    meta = json.loads(run_file.read_text(encoding="utf-8"))
    if (meta.get("config") or {}).get("agents") == ORACLE:
        rundir = RunDir.open(path, config, resume=True, dataset_checksum=checksum, command=argv)
    else:
        _check_or_store(path, meta, {**config, "dataset_checksum": checksum})
        rundir = RunDir(
            path, str(meta.get("run_id", path.name)), load_results(path / "results.jsonl")
        )
    done = {r.episode_id for r in rundir.records if r.agents == ORACLE and r.status == "ok"}
    return rundir, done


def _check_or_store(path: Path, meta: dict[str, object], wanted: dict[str, str]) -> None:
    """Refuse another oracle configuration than the run's; record it on its first use."""
    wanted = jsonable(wanted)
    before = meta.get("oracle")
    if before is None:
        checksum = meta.get("dataset_checksum")
        if checksum is not None and checksum != wanted["dataset_checksum"]:
            _refuse(path, "oracle.dataset_checksum", checksum, wanted["dataset_checksum"])
        meta["oracle"] = wanted
        write_atomic(path / RUN_FILE, json.dumps(meta, indent=2) + "\n")
        return
    if not isinstance(before, dict):
        before = {}
    for key in sorted(set(before) | set(wanted)):
        if before.get(key) != wanted.get(key):
            _refuse(path, f"oracle.{key}", before.get(key), wanted.get(key))


def _refuse(path: Path, field: str, then: object, now: object) -> None:
    # Lines of an older oracle cannot be made again: only leaving the oracle out resumes.
    fix = (
        "resume with --no-oracle (the agents' lines) or choose another --out"
        if field == "oracle.oracle_version"
        else "use the same options or choose another --out"
    )
    raise ConfigMismatchError(
        f"{path} was made with a different configuration ({field}: {json.dumps(then)} then, "
        f"{json.dumps(now)} now); {fix}"
    )


def record_of(row: dict[str, object], run_id: str) -> ResultRecord:
    """An oracle row as a ``results.jsonl`` line (condition and agents ``oracle``)."""
    sim = row["sim"] if isinstance(row["sim"], dict) else {}
    solved = row["status"] == "solved"
    error = None if solved else f"oracle {row['status']}: {row['reason']}"
    if solved and sim.get("error"):
        error = f"replay: {sim['error']}"
    elif solved and row["sim_success"] and row["best_plan_steps"] is None:
        # The schedule is the plan the simulator must play: another length is an error.
        error = (
            f"replay: ended at step {row['sim_steps']}, not at the makespan {row['makespan_steps']}"
        )
    return ResultRecord.model_validate(
        {
            "run_id": run_id,
            "episode_id": row["episode_id"],
            "scene_id": row["scene_id"],
            "condition": ORACLE,
            "agents": ORACLE,
            "categories": row["categories"],
            "status": "ok" if error is None else "error",
            "error": error,
            "success": bool(row["sim_success"]),
            "percent_complete": sim.get("percent_complete", 0.0),
            "sim_steps": row["sim_steps"] or 0,
            "truncated": bool(sim.get("truncated", False)),
            "planning_cycles": sim.get("planning_cycles", {}),
            "robot_share": row["robot_share"],
            "wall_s": row["wall_s"],
            "makespan_steps": row["makespan_steps"],
            "plan_length": row["plan_length"] if solved else None,
            "solve_s": row["solve_s"],
            "oracle": {
                "best_plan_steps": row["best_plan_steps"],
                "lower_bound_steps": row["lower_bound_steps"],
                "lower_bound": row["lower_bound"],
                "plan_status": row["plan_status"],
                "objective": row["objective"],
                "schedule": row["schedule"],
            },
        }
    )
