"""The run directory: run.json, results lines, resume, truncated lines, refusals."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cpartnr.errors import ConfigMismatchError, CpartnrError, InputFileError
from cpartnr.runner.records import ResultRecord
from cpartnr.runner.rundir import RESULTS_FILE, RUN_FILE, RunDir, load_results, redact_argv

CONFIG: dict[str, object] = {
    "split": "val",
    "sim": {"range": float("inf"), "seed": 0},
    "conditions": ["opaque"],
}


def line(episode: str, status: str = "ok", condition: str = "opaque") -> str:
    return ResultRecord(
        run_id="r",
        episode_id=episode,
        scene_id="s",
        condition=condition,
        agents="scripted",
        categories=["spatial"],
        status=status,
        error=None if status == "ok" else "server gone",
    ).model_dump_json()


def open_run(path: Path, resume: bool = False, config: dict[str, object] = CONFIG) -> RunDir:
    return RunDir.open(
        path, config, resume=resume, dataset_checksum="abc", command=["cpartnr", "run"]
    )


def test_run_json_records_the_run(tmp_path: Path) -> None:
    with open_run(tmp_path / "r1"):
        pass
    meta = json.loads((tmp_path / "r1" / RUN_FILE).read_text())
    assert meta["run_id"] == "r1" and meta["dataset_checksum"] == "abc"
    assert meta["config"]["sim"]["range"] == "inf"  # plain JSON, no Infinity
    assert {"python", "cpartnr", "pydantic", "simpy"} <= set(meta["versions"])
    assert "git_commit" in meta and meta["started_at"].endswith("Z")
    assert meta["command"] == ["cpartnr", "run"]


def test_lines_are_appended_and_resume_skips_them(tmp_path: Path) -> None:
    with open_run(tmp_path) as run:
        run.append(line("e1"))
        run.append(line("e2"))
    with pytest.raises(CpartnrError, match="already holds a run"):
        open_run(tmp_path)
    with open_run(tmp_path, resume=True) as run:
        assert run.finished() == {("e1", "opaque", "scripted"), ("e2", "opaque", "scripted")}
        run.append(line("e3"))
    assert len((tmp_path / RESULTS_FILE).read_text().splitlines()) == 3
    meta = json.loads((tmp_path / RUN_FILE).read_text())
    assert len(meta["resumed"]) == 1


def test_resume_with_another_configuration_is_refused(tmp_path: Path) -> None:
    open_run(tmp_path).close()
    other = {**CONFIG, "sim": {"range": 5.0, "seed": 0}}
    with pytest.raises(ConfigMismatchError, match=r"config\.sim\.range"):
        open_run(tmp_path, resume=True, config=other)
    with pytest.raises(ConfigMismatchError, match="dataset_checksum"):
        RunDir.open(tmp_path, CONFIG, resume=True, dataset_checksum="other")


def test_a_cut_last_line_is_dropped_and_the_file_repaired(tmp_path: Path) -> None:
    path = tmp_path / RESULTS_FILE
    good = line("e1") + "\n" + line("e2") + "\n"
    path.write_text(good + line("e3")[:40])
    records = load_results(path)
    assert [r.episode_id for r in records] == ["e1", "e2"]
    assert path.read_text() == good


def test_error_lines_run_again_and_duplicates_keep_the_first(tmp_path: Path) -> None:
    path = tmp_path / RESULTS_FILE
    path.write_text("\n".join([line("e1"), line("e2", "error"), line("e1")]) + "\n")
    records = load_results(path)
    assert [(r.episode_id, r.status) for r in records] == [("e1", "ok")]
    assert path.read_text() == line("e1") + "\n"


def test_a_broken_line_in_the_middle_names_its_line(tmp_path: Path) -> None:
    path = tmp_path / RESULTS_FILE
    path.write_text(line("e1") + "\n{not json}\n" + line("e2") + "\n")
    with pytest.raises(InputFileError, match="line 2"):
        load_results(path)


def test_results_without_run_json_are_not_touched(tmp_path: Path) -> None:
    (tmp_path / RESULTS_FILE).write_text(line("e1") + "\n")
    with pytest.raises(CpartnrError, match=r"no run\.json"):
        open_run(tmp_path)
    assert (tmp_path / RESULTS_FILE).read_text() == line("e1") + "\n"


def test_secrets_never_reach_the_command_line_record() -> None:
    argv = ["cpartnr", "ablate", "--api-key", "sk-1", "--token=abc", "--llm", "https://u:pw@h/v1"]
    assert redact_argv(argv) == [
        "cpartnr", "ablate", "--api-key", "***", "--token=***", "--llm", "https://***@h/v1",
    ]  # fmt: skip


@settings(max_examples=60, deadline=None)
@given(cut=st.integers(min_value=0, max_value=10_000))
def test_a_kill_at_any_byte_leaves_a_clean_prefix(
    tmp_path_factory: pytest.TempPathFactory, cut: int
) -> None:
    path = tmp_path_factory.mktemp("cut") / RESULTS_FILE
    lines = [line(f"e{k}") + "\n" for k in range(8)]
    data = "".join(lines).encode()
    path.write_bytes(data[: cut % (len(data) + 1)])
    records = load_results(path)
    kept = [r.episode_id for r in records]
    assert kept == [f"e{k}" for k in range(len(kept))]  # a prefix, nothing invented
    text = path.read_text()
    assert text == "".join(lines[: len(kept)])  # repaired to whole lines only
