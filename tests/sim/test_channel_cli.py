"""test-channel on a broken model, grid axes of the channel options, old run dirs' resume key."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings

import cpartnr
from cpartnr.errors import CpartnrError
from cpartnr.runner.episode import AgentSpec
from cpartnr.runner.grid import cell_request, expand, parse_axis
from cpartnr.runner.resume_key import resume_key
from cpartnr.runner.sweep import SweepRequest
from cpartnr.sim.config import SimConfig
from cpartnr.sim.plugins import make_feedback
from cpartnr.testing import strategies as cst

ROOT = Path(cpartnr.__file__).resolve().parents[1]

OVERTAKING = """
from cpartnr.protocol.channel import Delivery, Send
from cpartnr.sim.channel_models import PartnrChannel


class Overtaking(PartnrChannel):
    name = "overtaking"

    def deliver(self, send: Send) -> Delivery:
        d = super().deliver(send)
        if not d.delivered:
            return d
        return Delivery(True, "delivered", d.recipient, d.partner_room, d.distance, d.text,
                        woken=d.woken, delay=send.settings.latency + len(d.text))
"""


def test_test_channel_prints_the_failing_law_with_its_counter_example_and_exits_1(
    tmp_path: Path,
) -> None:
    (tmp_path / "overtaking.py").write_text(OVERTAKING, encoding="utf-8")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), str(tmp_path)]))
    done = subprocess.run(
        [sys.executable, "-m", "cpartnr", "test-channel", "overtaking:Overtaking",
         "--max-examples", "40"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 1, done.stdout + done.stderr
    lines = done.stdout.splitlines()
    failed = [line for line in lines if line.startswith("FAILED")]
    assert failed and failed[0].startswith("FAILED  fifo_per_pair:")
    example = lines[lines.index(failed[0]) + 1]
    assert "counter-example:" in example and "text='00'" in example
    assert lines[-1] == "overtaking: 7 passed, 1 failed, 0 waived"


def test_a_grid_sweeps_the_channel_its_options_and_the_feedback_mode() -> None:
    channel = parse_axis("channel", "fading,walls")
    options = parse_axis("channel_option", "max_walls=0,max_walls=2")  # checked per cell
    modes = parse_axis("feedback_mode", "causal,traceable")
    assert options.values == (("max_walls=0",), ("max_walls=2",))
    names = [cell.name for cell in expand([channel, options, modes])]
    assert names[:2] == [
        "channel=fading,channel_option=max_walls=0,feedback_mode=causal",
        "channel=fading,channel_option=max_walls=0,feedback_mode=traceable",
    ]
    base = SweepRequest("val", ("causal",), AgentSpec("scripted"), AgentSpec("scripted"))
    with pytest.raises(CpartnrError, match="grid cell channel=fading,channel_option=max_walls=0"):
        cell_request(base, expand([channel, options])[0])
    walls = cell_request(base, expand([channel, options])[2])
    assert walls.sim.channel.model_options == {"max_walls": 0}
    config = SimConfig(channel="walls", channel_option=["max_walls=2"])
    assert config.channel.model_options == {"max_walls": 2}
    assert hash(config) != hash(SimConfig())  # a frozen config stays hashable
    assert config.model_dump()["channel_option"] == ["max_walls=2"]


def test_a_run_json_written_before_the_channel_options_resumes_as_the_default() -> None:
    today = {"split": "val", "sim": SimConfig().model_dump(exclude={"condition"})}
    before = {"split": "val", "sim": dict(today["sim"])}
    for name in ("channel", "channel_option", "feedback_mode"):
        del before["sim"][name]
    assert resume_key(before) == resume_key(today)
    walls = {"split": "val", "sim": SimConfig(channel="walls").model_dump(exclude={"condition"})}
    assert resume_key(walls) != resume_key(before)


@settings(max_examples=10)
@given(cst.feedback_settings())
def test_every_feedback_setting_makes_a_mode(setting: tuple[str, str]) -> None:
    mode, preset = setting
    made = make_feedback(mode, preset)
    assert made.name == mode
