"""The nested SimConfig: groups of options, one flat name each (flags, API, files, run.json)."""

from __future__ import annotations

import copy
import math
import shutil
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydantic import ValidationError

from cpartnr.errors import CpartnrError
from cpartnr.protocol.conditions import CONDITIONS
from cpartnr.runner.config import LLM, RUN, SIM, sweep_config, validated
from cpartnr.runner.config_file import read_file
from cpartnr.runner.resume_key import resume_key
from cpartnr.runner.sweep import SweepRequest
from cpartnr.sim.config import PARTS, ChannelOptions, SimConfig
from tests.runner.helpers import invoke

SECTIONS = {"run": RUN, "sim": SIM, "llm": LLM}

OLD_SIM = {
    "range": 7.0,
    "range_metric": "euclidean",
    "wake_up": True,
    "view_radius": 4.0,
    "seed": 0,
    "robot_sees_human": True,
    "quirks": [],
    "place_checks_open": False,
    "look_at_start": False,
    "interrupt_on_message": False,
    "loss_probability": 0.0,
    "latency": 0,
    "max_chars": None,
    "feedback_preset": "original",
    "step_limit": 20000,
    "max_planning_cycles": 50,
    "list_states": False,
    "full_observability": False,
    "channel_true_rooms": False,
    "same_room_only": False,
    "channel": "partnr",
    "channel_option": [],
    "feedback_mode": None,
}
"""run.json's ``config.sim`` of a default scripted ablate written at 0ea69e5 (flat SimConfig)."""

OLD_CONFIG = {
    "split": "val",
    "selection": {"limit": 200, "episodes": [], "categories": [], "shard": None},
    "conditions": list(CONDITIONS),
    "agents": {
        "label": "scripted",
        "robot": {"kind": "scripted", "options": {}},
        "human": {"kind": "scripted", "options": {}},
    },
    "sim": OLD_SIM,
    "llm": None,
}
"""The whole ``config`` of that run.json (``ablate --agents scripted --limit 200``)."""


def test_flat_names_and_groups_build_the_same_config() -> None:
    flat = SimConfig(range=3, channel="walls", view_radius=2.5, quirks="all", step_limit=9)
    grouped = SimConfig(
        channel={"range": 3, "model": "walls"},
        perception={"view_radius": 2.5},
        quirks={"names": "all"},
        limits={"step_limit": 9},
    )
    assert flat == grouped
    assert flat.channel.model == "walls" and flat.perception.view_radius == 2.5
    assert flat.value("channel") == "walls" and flat.value("range") == 3.0
    assert SimConfig.model_validate(flat.model_dump()) == flat
    assert SimConfig(channel=ChannelOptions(range=3, model="walls")).channel == flat.channel


def test_the_flat_form_is_todays_run_json_less_list_states() -> None:
    dumped = SimConfig().model_dump(mode="json")
    old = {k: v for k, v in OLD_SIM.items() if k != "list_states"}
    assert dumped == {"condition": "opaque", **old}
    # Every option has one flat name, declared once in one group (or SimConfig itself).
    fields = SimConfig.flat_fields()
    assert list(fields) == list(dumped)
    assert sum(len(part.model_fields) for part in PARTS.values()) + 2 == len(fields)
    assert set(SIM.fields()) == set(fields) - SIM.exclude


def test_an_option_given_twice_or_unknown_is_refused() -> None:
    with pytest.raises(ValidationError, match=r"channel\.range is given twice"):
        SimConfig(range=1, channel={"range": 2})
    with pytest.raises(ValidationError):
        SimConfig(bogus=1)
    with pytest.raises(ValidationError):
        SimConfig(channel={"bogus": 1})
    with pytest.raises(CpartnrError, match=r"^--range: Input should be greater"):
        validated(SIM, {"range": -1})
    with pytest.raises(CpartnrError, match=r"^--channel: "):
        validated(SIM, {"channel": "no-such-channel"})


def test_replace_takes_flat_names_and_whole_groups() -> None:
    base = SimConfig(latency=2)
    assert base.replace(range=5).channel.range == 5 and base.replace(range=5).channel.latency == 2
    assert base.replace(channel={"range": 1}).channel.latency == 0
    assert base.replace(condition="binary", view_radius=1).perception.view_radius == 1
    with pytest.raises(ValidationError):
        base.replace(range=-1)


def test_model_copy_with_an_update_is_replace_and_validates() -> None:
    # pydantic's own model_copy(update=) would set step_limit beside the groups, unread.
    base = SimConfig(latency=2)
    copied = base.model_copy(update={"step_limit": 7, "max_planning_cycles": 2})
    assert copied == base.replace(step_limit=7, max_planning_cycles=2)
    assert copied.limits.step_limit == 7 and copied.limits.max_planning_cycles == 2
    assert copied.channel.latency == 2 and "step_limit" not in copied.__dict__
    assert base.model_copy() == base and base.model_copy(deep=True) == base
    with pytest.raises(ValidationError):
        base.model_copy(update={"step_limit": -1})
    with pytest.raises(ValidationError):
        base.model_copy(update={"no_such_option": 1})


@given(
    st.floats(0, 50, allow_nan=False),
    st.integers(0, 9),
    st.floats(0.1, 10),
    st.integers(1, 100),
    st.sampled_from(["partnr", "walls", "fading"]),
)
def test_the_flat_form_round_trips(
    range_m: float, latency: int, radius: float, cycles: int, channel: str
) -> None:
    config = SimConfig(
        range=range_m,
        latency=latency,
        view_radius=radius,
        max_planning_cycles=cycles,
        channel=channel,
    )
    assert SimConfig.model_validate(config.model_dump()) == config
    assert SimConfig.model_validate(config.model_dump(mode="json")) == config
    assert config.capped(cycles + 1) and not config.capped(cycles)


def _file(tmp_path: Path, text: str) -> Path:
    file = tmp_path / "c.toml"
    file.write_text(text)
    return file


def test_an_old_flat_sim_table_and_the_nested_tables_load_alike(tmp_path: Path) -> None:
    old = _file(
        tmp_path,
        '[run]\nagents = "llm"\n[sim]\nrange = inf\nview-radius = 3.5\nchannel = "walls"\n'
        'quirks = "wait_substring"\nstep_limit = 99\nlist_states = true\n[llm]\nmodel = "m"\n',
    )
    old_values = read_file(old, SECTIONS)
    assert old_values["llm"] == {"model": "m", "list_states": True}  # moved to [llm]
    new = tmp_path / "n.toml"
    new.write_text(
        '[run]\nagents = "llm"\n[sim.channel]\nrange = inf\nmodel = "walls"\n'
        '[sim.perception]\nview_radius = 3.5\n[sim.quirks]\nnames = "wait_substring"\n'
        '[sim.limits]\nstep-limit = 99\n[llm]\nmodel = "m"\nlist_states = true\n'
    )
    new_values = read_file(new, SECTIONS)
    assert new_values == old_values
    a, b = sweep_config(old_values, SECTIONS), sweep_config(new_values, SECTIONS)
    assert a.sim == b.sim and a.llm == b.llm
    assert math.isinf(a.sim.channel.range) and a.sim.channel.model == "walls"
    assert a.llm is not None and a.llm.list_states


@pytest.mark.parametrize(
    ("toml", "needle"),
    [
        ("[sim]\nrange = 3\n[sim.channel]\nrange = 4\n", "sim.channel.range is given twice"),
        ("[sim.channel]\nbogus = 1\n", "line 2: unknown key sim.channel.bogus"),
        ("[sim]\nlist_states = true\n[llm]\nlist_states = false\n", "also set in [llm]"),
    ],
)
def test_a_bad_nested_table_is_one_sentence(tmp_path: Path, toml: str, needle: str) -> None:
    file = _file(tmp_path, toml)
    with pytest.raises(CpartnrError, match=needle.replace("[", r"\[").replace(".", r"\.")):
        read_file(file, SECTIONS)


def test_a_run_json_written_before_the_nesting_keeps_its_resume_key() -> None:
    values = {"run": {"agents": "scripted", "split": "val", "limit": 200}}
    request = SweepRequest.of(sweep_config(values, SECTIONS), CONDITIONS)
    assert resume_key(OLD_CONFIG) == resume_key(request.config())
    # An LLM run of then: list_states was the simulator's, it is the LLM options' now.
    old = copy.deepcopy(OLD_CONFIG)
    old["sim"]["list_states"] = True  # type: ignore[index]
    old["llm"] = {"model": "m"}
    new = copy.deepcopy(OLD_CONFIG)
    del new["sim"]["list_states"]  # type: ignore[attr-defined]
    new["llm"] = {"model": "m", "list_states": True}
    assert resume_key(old) == resume_key(new)
    new["llm"] = {"model": "m", "list_states": False}
    assert resume_key(old) != resume_key(new)


def test_a_run_directory_made_at_0ea69e5_resumes_with_nothing_to_run(tmp_path: Path) -> None:
    fixture = Path(__file__).resolve().parents[1] / "fixtures" / "run_0ea69e5"
    run = tmp_path / "old"
    shutil.copytree(fixture, run)
    before = (run / "results.jsonl").read_bytes()
    code, text = invoke(
        "run", "--agents", "scripted", "--split", "val", "--limit", "2",
        "--condition", "traceable", "--save-events", "--workers", "1",
        "--out", str(run), "--resume",
    )  # fmt: skip
    assert code == 0, text
    assert "0 episodes run (2 already done)" in text
    assert (run / "results.jsonl").read_bytes() == before
