"""Feedback modes in a run: --feedback-mode picks a built-in or a plugin's texts; walls in play."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import cpartnr

ROOT = Path(cpartnr.__file__).resolve().parents[1]

SUMMARY = '''
"""A summary: binary's verdict, then the reason, as one word."""
from collections.abc import Mapping

from cpartnr.protocol.channel import Delivery
from cpartnr.protocol.tools import MessageFeedback


class Summary:
    name = "summary"
    refines = "binary"
    waives: Mapping[str, str] = {}

    def observe(self, delivery: Delivery, *, range_m: float) -> tuple[str, MessageFeedback]:
        if delivery.reason == "delivered":
            return f"SUMMARY delivered to {delivery.recipient}", MessageFeedback(
                "message_delivered", None
            )
        kind = "message_empty" if delivery.reason == "empty" else "message_failed"
        return f"SUMMARY failed: {delivery.reason}", MessageFeedback(kind, None)
'''


def _cli(tmp: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = dict(
        os.environ,
        PYTHONPATH=os.pathsep.join([str(ROOT), str(tmp)]),
        CPARTNR_CACHE_DIR=str(tmp / "cache"),
    )
    return subprocess.run(
        [sys.executable, "-m", "cpartnr", *args],
        cwd=tmp, env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip


def _feedbacks(run: Path) -> list[str]:
    out = []
    for path in sorted((run / "episodes").rglob("*.jsonl")):
        for line in path.read_text(encoding="utf-8").splitlines():
            event = json.loads(line)
            if event["kind"] == "message_sent":
                out.append(event["feedback"])
    return out


def _run(tmp: Path, name: str, *args: str) -> list[str]:
    out = tmp / name
    common = ["run", "--split", "val", "--limit", "4", "--workers", "1", "--save-events"]
    done = _cli(tmp, *common, "--out", str(out), *args)
    assert done.returncode == 0, done.stderr
    return _feedbacks(out)


def test_a_built_in_mode_under_another_condition_tells_that_modes_texts(tmp_path: Path) -> None:
    opaque = _run(tmp_path, "opaque", "--condition", "opaque")
    told = _run(tmp_path, "mixed", "--condition", "opaque", "--feedback-mode", "causal")
    assert opaque and told
    assert set(opaque) == {"Message sent done, but it's unclear if the other agent received it."}
    causal = ("Successfully sent message: Agent ", "Message send failed (not in the same room")
    assert all(text.startswith(causal) for text in told), told


def test_a_plugin_mode_passes_the_laws_and_tells_its_texts(tmp_path: Path) -> None:
    (tmp_path / "summary_mode.py").write_text(SUMMARY, encoding="utf-8")
    laws = _cli(tmp_path, "test-channel", "summary_mode:Summary", "--max-examples", "25")
    assert laws.returncode == 0, laws.stdout + laws.stderr
    assert "summary: 4 passed, 0 failed, 0 waived" in laws.stdout
    told = _run(
        tmp_path, "summary", "--condition", "binary", "--feedback-mode", "summary_mode:Summary"
    )
    assert told and all(text.startswith("SUMMARY ") for text in told)


def test_walls_plays_and_blocks_more_than_an_open_house(tmp_path: Path) -> None:
    walls = tmp_path / "walls"
    args = ["run", "--split", "val", "--limit", "6", "--workers", "1", "--condition", "causal"]
    for name, extra in (("open", ["--range", "inf"]), ("walls", ["--channel", "walls"])):
        done = _cli(tmp_path, *args, "--out", str(tmp_path / name), *extra)
        assert done.returncode == 0, done.stderr

    def delivered(run: Path) -> tuple[int, int]:
        lines = [json.loads(x) for x in (run / "results.jsonl").read_text().splitlines()]
        return (
            sum(line["messages"]["delivered"] for line in lines),
            sum(line["messages"]["attempted"] for line in lines),
        )

    reached, sent = delivered(tmp_path / "open")
    assert sent > 0 and reached == sent  # an infinite range reaches everyone
    reached, sent = delivered(walls)
    assert sent > 0 and reached < sent  # more than one wall stops some
