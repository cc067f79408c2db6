"""Loading a run directory: the frame, its columns, duplicates, bad lines, event logs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cpartnr.errors import InputFileError
from cpartnr.report import load_results
from cpartnr.report.load import COLUMNS, events_path, logged_conditions, read_events
from cpartnr.sim.events import EventLog
from tests.report.synthetic import (
    agent_record,
    error_record,
    synthetic_events,
    write_events,
    write_records,
    write_synthetic_run,
)


def test_one_row_per_episode_condition_agents(tmp_path: Path) -> None:
    run = write_synthetic_run(tmp_path / "r", n_episodes=12, agents=("scripted", "llm:x"))
    df = load_results(run)
    assert list(df.columns) == list(COLUMNS)
    assert len(df) == 12 * 5 * 2 + 12
    assert not df.duplicated(["episode_id", "condition", "agents"]).any()
    oracle = df[df["agents"] == "oracle"]
    assert set(oracle["condition"]) == {"oracle"}
    assert oracle["makespan_steps"].notna().sum() == 11  # episode 9 is unsolved


def test_flattened_fields_keep_their_values(tmp_path: Path) -> None:
    run = write_synthetic_run(tmp_path / "r", n_episodes=6, oracle=False)
    df = load_results(run).set_index(["episode_id", "condition"])
    row = df.loc[("syn_0005", "causal")]
    rec = agent_record(5, "causal")
    assert row["planning_cycles_robot"] == rec.planning_cycles.agent_0
    assert row["messages_attempted"] == 2 and row["messages_failed"] == 1
    assert row["messages_failed_by_reason"] == {"out_of_range": 1}
    assert bool(row["communicated"]) and bool(row["cat_constraint_free"])
    four = df.loc[("syn_0004", "causal")]
    assert bool(four["cat_spatial"]) and bool(four["cat_temporal"])
    assert not bool(four["cat_constraint_free"]) and not bool(four["cat_heterogeneous"])
    assert not bool(df.loc[("syn_0000", "no_message"), "communicated"])


def test_a_rerun_line_replaces_the_earlier_one(tmp_path: Path) -> None:
    run = write_records(
        tmp_path / "r",
        [error_record(0, "opaque"), agent_record(1, "opaque"), agent_record(0, "opaque")],
    )
    df = load_results(run)
    assert len(df) == 2
    assert df.set_index("episode_id").loc["syn_0000", "status"] == "ok"


def test_a_bad_line_names_file_line_and_field(tmp_path: Path) -> None:
    run = write_records(tmp_path / "r", [agent_record(0, "opaque")])
    bad = json.loads(agent_record(1, "opaque").model_dump_json())
    del bad["episode_id"]
    with (run / "results.jsonl").open("a") as fh:
        fh.write(json.dumps(bad) + "\n")
    with pytest.raises(InputFileError, match=r"results\.jsonl: line 2\.episode_id: field required"):
        load_results(run)


def test_missing_run_directory_and_results(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match="no such run directory"):
        load_results(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputFileError, match="is this a run directory"):
        load_results(tmp_path / "empty")


def test_synthetic_logs_are_valid_engine_logs(tmp_path: Path) -> None:
    path = write_events(tmp_path, "opaque", "syn_0004", synthetic_events(4, "opaque", "<b>"))
    log = EventLog.read_jsonl(path)
    assert [e.kind for e in log][:2] == ["action_started", "action_started"]
    events = read_events(path)
    sent = [e for e in events if e["kind"] == "message_sent"]
    assert sent[0]["text"] == "<b>" and sent[0]["delivered_to"] == ["agent_1"]


def test_a_log_of_another_engine_version_is_read_raw(tmp_path: Path) -> None:
    path = events_path(tmp_path, "binary", "e1")
    path.parent.mkdir(parents=True)
    lines = [
        {"kind": "action_started", "step": 0, "agent": "agent_0", "action": "Wait[]"},
        {"kind": "future_kind", "step": 3, "whatever": 1},
        ["not", "an", "event"],
        {"no_kind": True},
    ]
    path.write_text("\n".join(json.dumps(x) for x in lines) + "\n\n")
    events = read_events(path)
    assert [e["kind"] for e in events] == ["action_started", "future_kind"]
    assert logged_conditions(tmp_path, "e1") == ["binary"]
    assert logged_conditions(tmp_path, "e2") == []


def test_a_log_that_is_not_json_names_its_line(tmp_path: Path) -> None:
    path = events_path(tmp_path, "binary", "e1")
    path.parent.mkdir(parents=True)
    path.write_text('{"kind": "x", "step": 0}\n{oops\n')
    with pytest.raises(InputFileError, match="line 2"):
        read_events(path)
