"""The motion events (event log version 2): what the engine logs of each walk and phase."""

from __future__ import annotations

import bisect
from pathlib import Path

import pytest

from cpartnr.agents import registry
from cpartnr.cli.schema import SchemaName, json_schema
from cpartnr.sim.config import SimConfig
from cpartnr.sim.engine import play_episode
from cpartnr.sim.events import ADDED_KINDS, EVENTS_VERSION, SkillPhase, Walk
from cpartnr.sim.runtime import Runtime
from cpartnr.tasks.dataset import load_dataset

Sample = tuple[float, str, tuple[float, float], dict[str, str | None]]
OLD_RUN = Path(__file__).resolve().parents[1] / "fixtures" / "run_0ea69e5"


def _agents() -> dict[str, object]:
    return {a: registry.make("scripted", a) for a in ("agent_0", "agent_1")}


def test_a_log_is_the_previous_versions_bytes_plus_the_motion_events() -> None:
    # The fixture was written at 0ea69e5 (version 1); the same episodes now, with the
    # kinds version 2 adds dropped, give its bytes exactly.
    dataset = load_dataset(OLD_RUN / "dataset")
    added = {f'{{"kind":"{kind}",'.encode() for kind in ADDED_KINDS[EVENTS_VERSION]}
    for episode in dataset.episodes:
        outcome = play_episode(
            dataset.scene_of(episode), episode, _agents(), SimConfig(condition="traceable")
        )
        lines = outcome.events.to_jsonl().encode().splitlines(keepends=True)
        kept = [line for line in lines if not line.startswith(tuple(added))]
        old = (OLD_RUN / "episodes" / "traceable" / f"{episode.episode_id}.jsonl").read_bytes()
        assert b"".join(kept) == old, episode.episode_id
        assert len(kept) < len(lines)


def _at(walk: Walk, t: float) -> tuple[float, float]:
    i = bisect.bisect_right(walk.times, t) - 1
    if i + 1 >= len(walk.times):
        return walk.points[-1]
    (t0, t1), (p0, p1) = walk.times[i : i + 2], walk.points[i : i + 2]
    u = 0.0 if t1 == t0 else (t - t0) / (t1 - t0)
    return p0[0] + u * (p1[0] - p0[0]), p0[1] + u * (p1[1] - p0[1])


@pytest.mark.parametrize("interrupt", [False, True])
def test_walks_and_phases_are_the_engines_positions_and_holders(interrupt: bool) -> None:
    dataset = load_dataset("val")
    checked = 0
    for episode in dataset.episodes[:8]:
        samples: list[Sample] = []

        def probe(kind: str, rt: Runtime, agent: str, samples: list[Sample] = samples) -> None:
            for a in rt.bodies:
                samples.append((rt.env.now, a, rt.position(a), dict(rt.state.holder)))

        config = SimConfig(condition="traceable", interrupt_on_message=interrupt)
        scene = dataset.scene_of(episode)
        outcome = play_episode(scene, episode, _agents(), config, probe=probe)
        walks = [e for e in outcome.events if isinstance(e, Walk)]
        moves = ("Pick", "Place")
        phases = [e for e in outcome.events if isinstance(e, SkillPhase) and e.skill in moves]
        assert walks and all(w.times == sorted(w.times) and w.times[-1] == w.step for w in walks)
        for t, agent, point in ((t, a, p) for t, a, p, _ in samples):
            walk = next((w for w in walks if w.agent == agent and w.times[0] <= t <= w.step), None)
            if walk is not None:
                assert _at(walk, t) == pytest.approx(point, abs=1e-6), (episode.episode_id, t)
                checked += 1
        # Each object's holder is the last successful Pick or Place before the instant.
        for t, _, _, holders in samples:
            for obj, holder in holders.items():
                done = [p for p in phases if p.success and p.args[:1] == (obj,) and p.step <= t]
                last = max(done, key=lambda p: p.step, default=None)
                if last is None or last.step == t:
                    continue
                assert holder == (last.agent if last.skill == "Pick" else None), (t, obj)
    assert checked > 200


def test_the_schema_names_the_version_and_its_kinds() -> None:
    schema = json_schema(SchemaName.events)
    assert schema["x-events-version"] == EVENTS_VERSION == 2
    kinds = {d.get("properties", {}).get("kind", {}).get("const") for d in schema["$defs"].values()}
    assert set(ADDED_KINDS[2]) <= kinds and "version 2" in schema["description"]
