"""A synthetic run directory with known values, for the report's tests.

:func:`write_synthetic_run` writes ``results.jsonl`` (valid
:class:`~cpartnr.runner.records.ResultRecord` lines), ``run.json`` and, for chosen episodes,
event logs, all from closed-form patterns, so a test knows every number the report should
print. Nothing here simulates anything.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from cpartnr.report.load import ORACLE
from cpartnr.runner.records import (
    LLMCounts,
    MessageCounts,
    OracleFigures,
    PlanningCycles,
    ResultRecord,
)
from cpartnr.runner.rundir import EVENTS_DIR, RESULTS_FILE, RUN_FILE

CONDITIONS: tuple[str, ...] = ("no_message", "opaque", "binary", "causal", "traceable")
CATEGORY_CYCLE: tuple[tuple[str, ...], ...] = (
    ("constraint_free",),
    ("spatial",),
    ("temporal",),
    ("heterogeneous",),
    ("spatial", "temporal"),
)
"""Episode i has the categories ``CATEGORY_CYCLE[i % 5]``."""
GAINS: dict[str, int] = {"no_message": 0, "opaque": 3, "binary": 2, "causal": 1, "traceable": 1}
"""Among the episodes no_message fails (i % 4 == 0), a mode also succeeds on the first
``GAINS[mode]`` of every 4 (``(i // 4) % 4 < gain``)."""


def episode_id(i: int) -> str:
    """The id of synthetic episode ``i``."""
    return f"syn_{i:04d}"


def succeeds(i: int, condition: str) -> bool:
    """Whether episode ``i`` succeeds under ``condition`` in the synthetic run."""
    if i % 4 != 0:
        return True
    return (i // 4) % 4 < GAINS.get(condition, 0)


def agent_record(
    i: int, condition: str, agents: str = "scripted", run_id: str = "synthetic"
) -> ResultRecord:
    """The result line of episode ``i`` under ``condition`` (closed-form values)."""
    j = CONDITIONS.index(condition) if condition in CONDITIONS else 0
    ok = succeeds(i, condition)
    attempted = 0 if condition == "no_message" else i % 3
    failed = attempted and i % 2
    return ResultRecord(
        run_id=run_id,
        episode_id=episode_id(i),
        scene_id=f"house_{i % 3:02d}",
        condition=condition,
        agents=agents,
        categories=list(CATEGORY_CYCLE[i % 5]),
        success=ok,
        percent_complete=1.0 if ok else 0.5,
        sim_steps=1000 + 37 * i + 50 * j,
        planning_cycles=PlanningCycles(agent_0=10 + i % 5 + j, agent_1=12 + i % 3),
        messages=MessageCounts(
            attempted=attempted,
            delivered=attempted - failed,
            failed=failed,
            failed_by_reason={"out_of_range": failed} if failed else {},
        ),
        dialogue_length=attempted,
        wake_ups=1 if attempted and i % 6 == 0 else 0,
        robot_share=0.5,
        wall_s=0.01,
        llm=LLMCounts(),
    )


def oracle_record(i: int, run_id: str = "synthetic") -> ResultRecord:
    """The oracle's line of episode ``i``: solved unless ``i % 10 == 9``; makespan 600 + 20 i.

    Its best plan is its makespan; its lower bound is 100 + i; every third is optimal.
    """
    solved = i % 10 != 9
    return ResultRecord(
        run_id=run_id,
        episode_id=episode_id(i),
        scene_id=f"house_{i % 3:02d}",
        condition=ORACLE,
        agents=ORACLE,
        categories=list(CATEGORY_CYCLE[i % 5]),
        success=solved,
        percent_complete=1.0 if solved else 0.0,
        sim_steps=600 + 20 * i if solved else 0,
        makespan_steps=600 + 20 * i if solved else None,
        plan_length=8 + i % 4 if solved else None,
        solve_s=0.05,
        oracle=OracleFigures(
            best_plan_steps=600 + 20 * i if solved else None,
            lower_bound_steps=100 + i,
            lower_bound={"steps": 100 + i, "proof": "relaxation"},
            plan_status=("optimal" if i % 3 == 0 else "best found") if solved else None,
            objective="total_cost",
            schedule="parallel" if solved else None,
        ),
    )


def error_record(
    i: int, condition: str, agents: str = "scripted", run_id: str = "synthetic"
) -> ResultRecord:
    """An infrastructure failure of episode ``i`` under ``condition``."""
    rec = agent_record(i, condition, agents, run_id)
    return rec.model_copy(
        update={"status": "error", "error": "LLMError: server gone", "success": False}
    )


def synthetic_events(i: int, condition: str, text: str = "I have the cup") -> list[dict[str, Any]]:
    """A small event log: two actions per agent, one delivered and one lost message."""
    events: list[dict[str, Any]] = [
        {
            "kind": "action_started",
            "step": 0,
            "agent": "agent_0",
            "action": "Navigate[table_1]",
            "duration": 40,
        },
        {
            "kind": "action_started",
            "step": 0,
            "agent": "agent_1",
            "action": "Explore[kitchen_1]",
            "duration": 120,
        },
        {
            "kind": "action_ended",
            "step": 40,
            "agent": "agent_0",
            "action": "Navigate[table_1]",
            "result": "Successful execution!",
            "success": True,
        },
        {
            "kind": "action_started",
            "step": 40,
            "agent": "agent_0",
            "action": "Pick[cup_0]",
            "duration": 2,
        },
        {
            "kind": "action_ended",
            "step": 42,
            "agent": "agent_0",
            "action": "Pick[cup_0]",
            "result": "Unexpected failure! - Failed to pick! Not close enough to the object.",
            "success": False,
        },
    ]
    if condition != "no_message":
        events += [
            {
                "kind": "action_started",
                "step": 42,
                "agent": "agent_0",
                "action": f"SendMessageTool[{text}]",
                "duration": 1,
            },
            {
                "kind": "message_sent",
                "step": 42,
                "sender": "agent_0",
                "text": text,
                "feedback": "Message delivered.",
                "delivered_to": ["agent_1"],
                "reason": "delivered",
            },
            {
                "kind": "message_delivered",
                "step": 42,
                "sender": "agent_0",
                "recipient": "agent_1",
                "text": text,
            },
            {
                "kind": "action_ended",
                "step": 43,
                "agent": "agent_0",
                "action": f"SendMessageTool[{text}]",
                "result": "Message delivered.",
                "success": True,
            },
        ]
    events.append(
        {
            "kind": "action_ended",
            "step": 120,
            "agent": "agent_1",
            "action": "Explore[kitchen_1]",
            "result": "Successful execution!",
            "success": True,
        }
    )
    if condition != "no_message":
        events += [
            {
                "kind": "message_sent",
                "step": 121,
                "sender": "agent_1",
                "text": "where are you?",
                "feedback": "Message failed.",
                "delivered_to": [],
                "reason": "out_of_range",
            },
            {
                "kind": "message_lost",
                "step": 121,
                "sender": "agent_1",
                "recipient": "agent_0",
                "reason": "out_of_range",
            },
        ]
    events.append({"kind": "agent_done", "step": 150 + i, "agent": "agent_0", "reason": "done"})
    ok = succeeds(i, condition)
    events.append(
        {
            "kind": "episode_ended",
            "step": 150 + i,
            "success": ok,
            "percent_complete": 1.0 if ok else 0.5,
            "sim_steps": 150 + i,
            "truncated": False,
        }
    )
    return events


def write_events(
    run_dir: Path, condition: str, episode: str, events: Iterable[dict[str, Any]]
) -> Path:
    """Write one event log where the report looks for it."""
    path = Path(run_dir) / EVENTS_DIR / condition / f"{episode}.jsonl"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(json.dumps(e) + "\n" for e in events), encoding="utf-8")
    return path


def write_records(run_dir: Path | str, records: Iterable[ResultRecord]) -> Path:
    """Write ``results.jsonl`` (and a minimal ``run.json``) from records."""
    root = Path(run_dir)
    root.mkdir(parents=True, exist_ok=True)
    lines = [r.model_dump_json() + "\n" for r in records]
    (root / RESULTS_FILE).write_text("".join(lines), encoding="utf-8")
    if not (root / RUN_FILE).exists():
        config = {
            "run_id": root.name,
            "command": "synthetic",
            "config": {"split": "synthetic", "seed": 0},
        }
        (root / RUN_FILE).write_text(json.dumps(config, indent=2), encoding="utf-8")
    return root


def write_synthetic_run(
    run_dir: Path | str,
    *,
    n_episodes: int = 40,
    conditions: Sequence[str] = CONDITIONS,
    agents: Sequence[str] = ("scripted",),
    oracle: bool = True,
    errors: Iterable[tuple[int, str]] = (),
    events_for: Iterable[int] = (),
    message_text: str = "I have the cup",
) -> Path:
    """Write a synthetic run directory and return it.

    Args:
        run_dir: the directory to write (created).
        n_episodes: episodes ``syn_0000`` ... (every one under every condition).
        conditions: the conditions run.
        agents: agent kinds (each runs every condition).
        oracle: whether to add oracle lines.
        errors: (episode index, condition) pairs that end with ``status: error`` instead.
        events_for: episode indices that get an event log under every condition.
        message_text: the text of the first message in those logs.
    """
    root = Path(run_dir)
    failing = set(errors)
    records = [
        error_record(i, c, a, root.name) if (i, c) in failing else agent_record(i, c, a, root.name)
        for a in agents
        for c in conditions
        for i in range(n_episodes)
    ]
    if oracle:
        records += [oracle_record(i, root.name) for i in range(n_episodes)]
    write_records(root, records)
    for i in events_for:
        for c in conditions:
            write_events(root, c, episode_id(i), synthetic_events(i, c, message_text))
    return root
