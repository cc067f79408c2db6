"""What the viewer extracts: true trajectories, holding, messages and their fates, propositions."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from typing import Any

import pytest

from cpartnr.agents import registry
from cpartnr.errors import CpartnrError
from cpartnr.scene.models import load_scene
from cpartnr.sim.config import SimConfig
from cpartnr.sim.engine import play_episode
from cpartnr.sim.events import Event, LLMCall
from cpartnr.tasks.dataset import load_dataset
from cpartnr.tasks.models import load_episodes
from cpartnr.view.episode import episode_data, transcript
from cpartnr.view.html import embed_json, page
from cpartnr.view.replay import replay
from cpartnr.view.source import RunSource

from .conftest import DATA, PAYLOAD


def _tiny() -> tuple[Any, Any]:
    scene = load_scene(DATA / "tiny_scene.json")
    episode = {e.episode_id: e for e in load_episodes(DATA / "tiny_episodes.jsonl")}["tiny_move"]
    return scene, episode


def _events(played: Path, condition: str) -> list[Event]:
    return RunSource.open(played / f"run_{condition}").events(condition, "tiny_move")


def test_trajectory_at_known_steps_of_the_tiny_house(played: Path) -> None:
    _scene, episode = _tiny()
    moves = replay(episode, _events(played, "opaque"))
    # The robot walks 1.80 m from (2, 2.5) to counter_0 at (1, 1): 10 steps of turning,
    # then 1/12 m per step; at step 16 it has walked 0.5 m.
    assert moves.position_at("agent_0", 5) == pytest.approx((2.0, 2.5))
    length = math.hypot(1.0, 1.5)
    x, y = moves.position_at("agent_0", 16)
    assert (x, y) == pytest.approx((2.0 - 0.5 / length, 2.5 - 0.75 / length))
    assert moves.position_at("agent_0", 33) == pytest.approx((1.0, 1.0))
    # The human walks 0.5 m to table_5; at step 13 it is half way.
    assert moves.position_at("agent_1", 13) == pytest.approx((12.0, 2.75))
    # Robot: kitchen -> hallway -> living room through the two door points.
    corners = [(x, y) for _, x, y in moves.trajectory("agent_0")]
    assert (6.0, 2.5) in corners and (9.0, 2.5) in corners
    assert moves.position_at("agent_0", 10_000) == pytest.approx((12.0, 2.5))
    # The cup is held from the Pick (step 32) to the Place, then on table_5.
    ((agent, obj, start, stop),) = moves.holding
    assert (agent, obj, start) == ("agent_0", "cup_0", 32.0) and stop is not None
    assert moves.objects["cup_0"][-1][1] == "table_5"


@pytest.mark.parametrize("interrupt", [False, True])
def test_replayed_positions_and_holders_are_the_engines_at_every_instant(interrupt: bool) -> None:
    dataset = load_dataset("val")
    checked = 0
    for episode in dataset.episodes[:25]:
        scene = dataset.scene_of(episode)
        samples: list[tuple[float, str, tuple[float, float], dict[str, str | None]]] = []

        def probe(kind: str, rt: Any, agent: str, samples: list[Any] = samples) -> None:
            for a in rt.bodies:
                samples.append((rt.env.now, a, rt.position(a), dict(rt.state.holder)))

        agents = {a: registry.make("scripted", a) for a in ("agent_0", "agent_1")}
        config = SimConfig(condition="traceable", interrupt_on_message=interrupt)
        outcome = play_episode(scene, episode, agents, config, probe=probe)
        moves = replay(episode, list(outcome.events))
        for t, agent, point, holders in samples:
            assert moves.position_at(agent, t) == pytest.approx(point, abs=1e-6), (episode, t)
            for obj, holder in holders.items():
                held = [h for h in moves.holding if h[1] == obj and h[2] <= t]
                now = [h[0] for h in held if h[3] is None or h[3] > t]
                if t not in {h[2] for h in held} | {h[3] for h in held}:
                    assert now == ([holder] if holder else []), (episode.episode_id, t, obj)
            checked += 1
    assert checked > 1000


def test_messages_carry_delivery_failure_and_feedback(played: Path) -> None:
    source = RunSource.open(played / "run_traceable")
    data = episode_data(source, "tiny_move", ["traceable"])
    first, second = data["conditions"][0]["messages"]
    assert first["t"] == PAYLOAD and first["ok"] == 0 and first["why"] == "out_of_range"
    assert first["to"] == {"agent_1": [0, first["s"], "out_of_range"]}
    assert "within 7.0 meters" in first["f"]
    assert second["ok"] == 1 and second["to"]["agent_1"][0] == 1
    opaque = episode_data(RunSource.open(played / "run_opaque"), "tiny_move", ["opaque"])
    assert opaque["conditions"][0]["messages"][0]["f"] == (
        "Message sent done, but it's unclear if the other agent received it."
    )


def test_propositions_and_the_transcript_in_step_order(played: Path) -> None:
    data = episode_data(RunSource.open(played / "run_opaque"), "tiny_move", ["opaque"])
    cond = data["conditions"][0]
    assert data["propositions"] == ["cup_0 is on table_5"]
    ((step, index, actor),) = cond["props"]
    assert index == 0 and actor == "agent_0"
    place = [e for e in cond["transcript"]["agent_0"] if e["k"] == "end" and "Place" in e["a"]]
    assert step == place[0]["s"] - 2  # the Place takes effect when it starts
    kinds = [e["k"] for e in cond["transcript"]["agent_0"][:4]]
    assert kinds == ["obs", "act", "end", "obs"]
    steps = [e["s"] for e in cond["transcript"]["agent_0"]]
    assert steps == sorted(steps)
    assert cond["outcome"]["success"] is True
    assert cond["motion"] == 1 and len(cond["traj"]["agent_0"]) > 2


def test_prompts_are_stored_as_differences_that_rebuild_exactly() -> None:
    prompts = [[{"role": "system", "content": "S"}, {"role": "user", "content": "u1"}]]
    prompts.append([*prompts[0], {"role": "assistant", "content": "a1"}])
    prompts.append([{"role": "system", "content": "other"}])
    events: list[Event] = [
        LLMCall(step=i, agent="agent_0", prompt=p, output="Thought: t\nWait[]",
                prompt_tokens=3, completion_tokens=2, latency_s=0.25)
        for i, p in enumerate(prompts)
    ]  # fmt: skip
    entries = transcript(events)["agent_0"]
    text = ""
    rebuilt = []
    for e in entries:
        keep, suffix = e["p"]
        text = text[:keep] + suffix
        rebuilt.append(text)
    assert rebuilt[1].startswith(rebuilt[0]) and entries[1]["p"][0] == len(rebuilt[0])
    assert rebuilt[2] == "[system]\nother"
    assert entries[0]["th"] == "t"


def test_embedded_json_cannot_close_its_script_block() -> None:
    data = {"t": "</script><script>alert(1)</script><!-- & \u2028"}
    text = embed_json(data)
    assert "<" not in text and ">" not in text and "&" not in text
    assert json.loads(text) == data
    html = page("x</title><script>", "episode.js", data)
    assert html.count("<script") == 2 and "x&lt;/title&gt;&lt;script&gt;" in html


def test_a_run_without_its_dataset_asks_for_one(tmp_path: Path) -> None:
    (tmp_path / "episodes").mkdir()
    (tmp_path / "run.json").write_text('{"config": {"split": "/nowhere/at/all"}}')
    with pytest.raises(CpartnrError, match="give --dataset"):
        RunSource.open(tmp_path).episode("val_0000")


def test_a_copied_sweep_with_event_logs_is_viewed_without_its_split(tmp_path: Path) -> None:
    from cpartnr.view import write_episode_view

    from .conftest import invoke

    out = tmp_path / "run"
    invoke("run", "--limit", "2", "--save-events", "--condition", "causal", "--out", str(out))
    copied = tmp_path / "elsewhere"
    shutil.copytree(out, copied)
    meta = json.loads((copied / "run.json").read_text())
    meta["config"]["split"] = str(tmp_path / "no-such-split")
    (copied / "run.json").write_text(json.dumps(meta))
    assert len(list((copied / "dataset" / "scenes").iterdir())) >= 1
    episode_id = json.loads((copied / "results.jsonl").read_text().splitlines()[0])["episode_id"]
    view = write_episode_view(copied, episode_id, ("causal",))
    assert episode_id in view.read_text(encoding="utf-8")


def test_both_pages_inline_the_shared_plan_script_under_their_hash() -> None:
    import base64
    import hashlib
    import re

    from cpartnr.view.html import ASSETS
    from cpartnr.web import server

    shared = (ASSETS / "plan.js").read_text(encoding="utf-8")
    for script in ("episode.js", "index.js"):
        html = page("t", script, {})
        (code,) = re.findall(r"<script>(.*?)</script>", html, re.S)
        digest = base64.b64encode(hashlib.sha256(code.encode()).digest()).decode()
        assert code.startswith(shared) and f"'sha256-{digest}'" in html
    play = server.with_plan(server._asset("play.js"))
    assert play.startswith(shared) and "function el(" not in play[len(shared) :]
