"""Channel plugins: a package installed with pip plays an ablation and a grid, and its laws pass.

The package (a channel model and a feedback mode) is a wheel made here (no build backend,
no network), installed with ``pip install --no-deps --target`` into the test's own folder:
it is on ``PYTHONPATH`` for the commands this test runs, never in the shared virtualenv.
"""

from __future__ import annotations

import base64
import hashlib
import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import cpartnr
from cpartnr.errors import CpartnrError
from cpartnr.sim.config import SimConfig
from cpartnr.sim.plugins import CHANNELS, FEEDBACK, make_channel, make_feedback
from tests.runner.helpers import invoke

ROOT = Path(cpartnr.__file__).resolve().parents[1]

PLUGIN = '''
"""A whisper: the paper's rule, but only short messages get through."""
from collections.abc import Mapping

from cpartnr.protocol.channel import Delivery, Send
from cpartnr.protocol.tools import MessageFeedback


class Whisper:
    name = "whisper"
    waives: Mapping[str, str] = {"same_room_in_range": "a long message is lost in a room too"}

    def __init__(self, max_len: int = 40) -> None:
        self.max_len = max_len

    def deliver(self, send: Send) -> Delivery:
        s, to = send.settings, send.recipient
        text = send.text.strip()[: s.max_chars]
        near = send.sender.room == to.room != "unknown"
        if not text:
            reason = "empty"
        elif to.done and not s.wake_up:
            reason = "partner_done"
        elif not (near or (not s.same_room_only and (s.range == 0 or send.distance <= s.range))):
            reason = "out_of_range"
        elif len(text) > self.max_len:
            reason = "lost"
        else:
            reason = "delivered"
        ok = reason == "delivered"
        return Delivery(ok, reason, to.agent_id, to.room, round(send.distance, 2), text,
                        woken=ok and to.done, delay=s.latency if ok else 0)


class Summary:
    name = "summary"
    refines = "binary"
    waives: Mapping[str, str] = {}

    def __init__(self, preset: str = "original") -> None:
        self.preset = preset

    def observe(self, delivery: Delivery, *, range_m: float) -> tuple[str, MessageFeedback]:
        if delivery.delivered:
            return f"SUMMARY to {delivery.recipient}", MessageFeedback("message_delivered", None)
        kind = "message_empty" if delivery.reason == "empty" else "message_failed"
        return f"SUMMARY {delivery.reason}", MessageFeedback(kind, None)
'''


def _wheel(folder: Path) -> Path:
    """The wheel of the package ``chanplug`` (entry point ``whisper`` in cpartnr.channels)."""
    files = {
        "chanplug/__init__.py": PLUGIN,
        "chanplug-0.1.dist-info/METADATA": "Metadata-Version: 2.1\nName: chanplug\nVersion: 0.1\n",
        "chanplug-0.1.dist-info/WHEEL": (
            "Wheel-Version: 1.0\nGenerator: hand\nRoot-Is-Purelib: true\nTag: py3-none-any\n"
        ),
        "chanplug-0.1.dist-info/entry_points.txt": (
            "[cpartnr.channels]\nwhisper = chanplug:Whisper\n"
            "[cpartnr.feedback]\nsummary = chanplug:Summary\n"
        ),
    }
    record = []
    for name, text in files.items():
        digest = base64.urlsafe_b64encode(hashlib.sha256(text.encode()).digest()).rstrip(b"=")
        record.append(f"{name},sha256={digest.decode()},{len(text.encode())}")
    record.append("chanplug-0.1.dist-info/RECORD,,")
    files["chanplug-0.1.dist-info/RECORD"] = "\n".join(record) + "\n"
    path = folder / "chanplug-0.1-py3-none-any.whl"
    with zipfile.ZipFile(path, "w") as z:
        for name, text in files.items():
            z.writestr(name, text)
    return path


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The folder pip installed the plugin into."""
    folder = tmp_path_factory.mktemp("plugin")
    target = folder / "site"
    pip = [sys.executable, "-m", "pip", "install", "--no-deps", "--no-index", "--quiet"]
    done = subprocess.run(
        [*pip, "--target", str(target), str(_wheel(folder))], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    assert (target / "chanplug-0.1.dist-info" / "entry_points.txt").is_file()
    return target


def _cli(site: Path, tmp: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = dict(
        os.environ,
        PYTHONPATH=os.pathsep.join([str(ROOT), str(site)]),
        CPARTNR_CACHE_DIR=str(tmp / "cache"),
    )
    return subprocess.run(
        [sys.executable, "-m", "cpartnr", *args],
        cwd=tmp, env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip


def _lines(run: Path) -> list[dict[str, object]]:
    text = (run / "results.jsonl").read_text(encoding="utf-8")
    return [json.loads(line) for line in text.splitlines()]


def test_the_plugin_passes_the_laws_by_entry_point_and_by_module_attr(
    installed: Path, tmp_path: Path
) -> None:
    for target in ("whisper", "chanplug:Whisper"):
        done = _cli(installed, tmp_path, "test-channel", target, "--max-examples", "25")
        assert done.returncode == 0, done.stdout + done.stderr
        assert "whisper: 7 passed, 0 failed, 1 waived" in done.stdout
    done = _cli(installed, tmp_path, "test-channel", "summary", "--max-examples", "25")
    assert done.returncode == 0, done.stdout + done.stderr
    assert "summary: 4 passed, 0 failed, 0 waived" in done.stdout


def test_the_plugin_plays_an_ablation_and_run_json_records_it(
    installed: Path, tmp_path: Path
) -> None:
    out = tmp_path / "abl"
    common = ["--agents", "scripted", "--split", "val", "--limit", "3", "--workers", "1"]
    done = _cli(
        installed, tmp_path, "ablate", *common, "--no-oracle", "--no-report",
        "--channel", "whisper", "--channel-option", "max_len=2", "--out", str(out),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    sim = json.loads((out / "run.json").read_text())["config"]["sim"]
    assert (sim["channel"], sim["channel_option"]) == ("whisper", ["max_len=2"])
    lines = [line for line in _lines(out) if line["condition"] != "no_message"]
    messages = [line["messages"] for line in lines]
    assert sum(m["attempted"] for m in messages) > 0  # type: ignore[index]
    assert sum(m["delivered"] for m in messages) == 0  # type: ignore[index]
    told = _cli(
        installed, tmp_path, "run", *common, "--condition", "binary", "--save-events",
        "--feedback-mode", "summary", "--out", str(tmp_path / "summary"),
    )  # fmt: skip
    assert told.returncode == 0, told.stderr
    events = "".join(p.read_text() for p in (tmp_path / "summary").rglob("*.jsonl"))
    assert '"feedback":"SUMMARY ' in events and "Message send failed" not in events
    # a resume with another option is another run: refused, naming the option
    again = _cli(
        installed, tmp_path, "ablate", *common, "--no-oracle", "--no-report", "--resume",
        "--channel", "whisper", "--channel-option", "max_len=99", "--out", str(out),
    )  # fmt: skip
    assert again.returncode == 2 and "channel_option" in again.stderr, again.stderr


def test_the_plugin_plays_a_grid_beside_the_built_in_model(installed: Path, tmp_path: Path) -> None:
    out = tmp_path / "grid"
    done = _cli(
        installed, tmp_path, "grid", "--split", "val", "--limit", "2", "--workers", "1",
        "--conditions", "traceable", "--channel", "partnr,chanplug:Whisper", "--no-report",
        "--out", str(out),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    cells = sorted(p.name for p in out.iterdir() if p.is_dir())
    assert cells == ["channel=chanplug:Whisper", "channel=partnr"]
    for cell in cells:
        assert {line["condition"] for line in _lines(out / cell)} == {"traceable"}


def test_bad_channel_flags_are_one_sentence_and_exit_2(tmp_path: Path) -> None:
    for args, words in (
        (["--channel", "nope"], "unknown channel model 'nope'"),
        (["--channel", "walls", "--channel-option", "walls=3"], "has no option 'walls'"),
        (["--channel", "walls", "--channel-option", "max_walls=-1"], "max_walls must be"),
        (["--channel-option", "nokey"], "is not key=value"),
        (["--feedback-mode", "loud"], "unknown feedback mode 'loud'"),
    ):
        code, text = invoke("run", "--limit", "1", "--out", str(tmp_path / "r"), *args)
        assert code == 2, text
        assert words in text and text.count("\n") <= 1, text
    assert not (tmp_path / "r").exists()  # refused before anything ran


def test_the_registries_list_the_built_ins_and_refuse_what_is_not_a_model() -> None:
    assert {"partnr", "walls", "fading"} <= set(CHANNELS.names())
    assert {"opaque", "binary", "causal", "traceable"} <= set(FEEDBACK.names())
    assert CHANNELS.source("walls") == "cpartnr"
    with pytest.raises(CpartnrError, match="lacks name, waives or deliver"):
        make_channel("cpartnr.sim.channel:rounded_distance", {"a": (0, 0), "b": (1, 1)})
    with pytest.raises(CpartnrError, match="cannot be imported"):
        make_channel("no_such_module_here:X")
    assert make_feedback("causal", "paper").refines == "binary"
    assert SimConfig(channel="fading", channel_option="half_distance=2").channel.model_options == {
        "half_distance": 2
    }
