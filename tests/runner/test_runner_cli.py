"""`cpartnr run` and `cpartnr ablate` on small datasets: output, files, refusals."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from cpartnr.runner.config import LLM, RUN, SIM, sweep_config
from cpartnr.runner.rundir import RESULTS_FILE, RUN_FILE
from cpartnr.runner.sweep import SweepRequest, make_executor
from cpartnr.tasks.dataset import load_dataset
from tests.runner.helpers import invoke


def test_run_writes_one_condition_and_prints_the_summary(tiny_split: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    code, text = invoke(
        "run", "--split", str(tiny_split), "--condition", "binary", "--out", str(out)
    )
    assert code == 0, text
    lines = [json.loads(x) for x in (out / RESULTS_FILE).read_text().splitlines()]
    assert len(lines) == 6 and {x["condition"] for x in lines} == {"binary"}
    assert all(x["agents"] == "scripted" and x["status"] == "ok" for x in lines)
    assert "binary" in text and "6 episodes run" in text
    assert json.loads((out / RUN_FILE).read_text())["config"]["conditions"] == ["binary"]


def test_ablate_plays_all_five_and_shows_the_deltas(tiny_split: Path, tmp_path: Path) -> None:
    out = tmp_path / "abl"
    code, text = invoke(
        "ablate", "--split", str(tiny_split), "--out", str(out), "--no-oracle", "--no-report",
        "--save-events", "--range", "inf",
    )  # fmt: skip
    assert code == 0, text
    lines = (out / RESULTS_FILE).read_text().splitlines()
    assert len(lines) == 30
    for condition in ("no_message", "opaque", "binary", "causal", "traceable"):
        assert condition in text
        assert (out / "episodes" / condition / "tiny_move.jsonl").exists()
    assert "Change in success rate against no_message" in text
    assert json.loads((out / RUN_FILE).read_text())["config"]["sim"]["range"] == "inf"
    # resuming a finished run runs nothing
    code, text = invoke(
        "ablate", "--split", str(tiny_split), "--out", str(out), "--no-oracle", "--no-report",
        "--range", "inf", "--resume",
    )  # fmt: skip
    assert code == 0 and "0 episodes run (30 already done)" in text


def test_resume_with_a_different_configuration_exits_2(tiny_split: Path, tmp_path: Path) -> None:
    out = tmp_path / "r"
    base = [sys.executable, "-m", "cpartnr", "run", "--split", str(tiny_split), "--out", str(out)]
    assert subprocess.run([*base, "--limit", "2"], capture_output=True).returncode == 0
    done = subprocess.run(
        [*base, "--limit", "2", "--range", "3", "--resume"], capture_output=True, text=True
    )
    assert done.returncode == 2
    assert done.stderr.startswith("error: ") and done.stderr.count("\n") == 1
    assert "config.sim.range" in done.stderr and "Traceback" not in done.stderr
    code, text = invoke("run", "--split", str(tiny_split), "--out", str(out), "--limit", "2")
    assert code == 2 and "--resume" in text


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--condition", "loud"], "'loud' is not one of"),
        (["--agents", "oracle"], "--agents: kind 'oracle' cannot play a sweep"),
        (["--episodes", "nope"], "no episode 'nope'"),
        (["--categories", "fun"], "unknown category 'fun'"),
        (["--range", "-1"], "--range:"),
        (["--loss-probability", "2"], "--loss-probability:"),
        (["--split", "/no/such/folder"], "no such dataset folder"),
    ],
)
def test_bad_options_are_one_sentence_and_exit_2(
    tiny_split: Path, tmp_path: Path, args: list[str], needle: str
) -> None:
    base = ["run", "--split", str(tiny_split), "--out", str(tmp_path / "x")]
    if "--split" in args:
        base = ["run", "--out", str(tmp_path / "x")]
    code, text = invoke(*base, *args)
    assert code == 2, text
    assert needle in text


def _request(run: dict[str, object], llm: dict[str, object] | None = None) -> SweepRequest:
    sections = {"run": RUN, "sim": SIM, "llm": LLM}
    cfg = sweep_config({"run": run, "llm": llm or {}}, sections)
    return SweepRequest.of(cfg, ("opaque",))


def test_llm_agents_and_mixes_are_named_and_run_in_the_async_executor(tiny_split: Path) -> None:
    req = _request(
        {"agents": "llm", "llm": ["http://127.0.0.1:9/v1"], "split": str(tiny_split)},
        {"model": "m"},
    )
    assert req.label == "llm:m" and req.uses_llm and req.save_events
    mix = _request({"robot": "llm", "human": "scripted", "split": str(tiny_split)}, {"model": "m"})
    assert mix.label == "llm:m+scripted"
    dataset = load_dataset(tiny_split)
    executor = make_executor(mix, dataset.episodes, dataset, "r", None, tasks=6)
    assert type(executor).__name__ == "AsyncExecutor"
    scripted = _request({"split": str(tiny_split), "workers": 2})
    assert not scripted.save_events and scripted.llm is None
    assert type(make_executor(scripted, dataset.episodes, dataset, "r", None, 60)).__name__ == (
        "ProcessExecutor"
    )


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["run", "--condition", "loud"], "'loud' is not one of"),
        (["oracle", "val", "--search", "fast"], "'fast' is not one of"),
        (["run", "--no-such-flag"], "No such option"),
    ],
)
def test_a_parser_error_is_one_line_and_exit_code_2(
    args: list[str],
    message: str,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    from cpartnr.cli.main import main

    monkeypatch.setattr(sys, "argv", ["cpartnr", *args])
    with pytest.raises(SystemExit) as exc:
        main()
    err = capsys.readouterr().err
    assert exc.value.code == 2
    assert err.startswith("error: ") and message in err and err.count("\n") == 1
