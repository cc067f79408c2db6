"""The oracle's disk cache: a miss, then a hit; keys follow what changes the answer."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cpartnr.planning import DomainModel, OracleResult, PlanStatus, solve_episode
from cpartnr.planning.cache import ResultCache, result_key
from cpartnr.scene.models import Scene
from cpartnr.tasks.models import Episode


def test_a_miss_then_a_hit_with_the_same_result(
    tmp_path: Path, tiny_scene: Scene, catalogue: dict[str, Episode], domain: DomainModel
) -> None:
    episode = catalogue["cat_temporal"]
    first = solve_episode(tiny_scene, episode, domain=domain, cache_dir=tmp_path)
    files = list(tmp_path.glob("*.json"))
    assert not first.cached and len(files) == 1
    assert json.loads(files[0].read_text())["status"] == "solved"  # plain JSON, never pickle
    second = solve_episode(tiny_scene, episode, domain=domain, cache_dir=tmp_path)
    assert second.cached
    assert (second.plan, second.cost_steps, second.stage_sizes) == (
        first.plan,
        first.cost_steps,
        first.stage_sizes,
    )
    other = solve_episode(tiny_scene, episode, search="lmcut", domain=domain, cache_dir=tmp_path)
    assert not other.cached and len(list(tmp_path.glob("*.json"))) == 2


def test_keys_follow_what_changes_the_answer(
    tiny_scene: Scene, catalogue: dict[str, Episode], domain: DomainModel
) -> None:
    episode = catalogue["cat_move"]
    settings = {"planner": "fast-downward", "search": "lama-first", "time_limit": 60.0}
    key = result_key(tiny_scene, episode, domain.text, settings)
    reworded = episode.model_copy(update={"instruction": "Bring the cup over to the table."})
    assert result_key(tiny_scene, reworded, domain.text, settings) == key
    moved = Episode.model_validate(
        {
            **episode.model_dump(),
            "agents": {"agent_0": {"x": 1.0, "y": 1.0}, "agent_1": {"x": 12.0, "y": 3.0}},
        }
    )
    assert result_key(tiny_scene, moved, domain.text, settings) != key
    assert result_key(tiny_scene, episode, domain.text + "\n", settings) != key
    assert result_key(tiny_scene, episode, domain.text, {**settings, "search": "lmcut"}) != key


def test_unreadable_entries_are_misses_and_timeouts_are_not_stored(
    tmp_path: Path, tiny_scene: Scene, catalogue: dict[str, Episode], domain: DomainModel
) -> None:
    cache = ResultCache(tmp_path)
    cache.path("broken").write_text("{not json", encoding="utf-8")
    assert cache.get("broken") is None and cache.get("absent") is None
    episode = catalogue["cat_move"]
    late = solve_episode(tiny_scene, episode, domain=domain, cache_dir=tmp_path, time_limit=1e-9)
    assert late.status == PlanStatus.TIMEOUT and late.plan == ()
    assert [p.name for p in tmp_path.glob("*.json")] == ["broken.json"]


def test_an_entry_of_another_shape_is_a_miss_and_is_replaced(
    tmp_path: Path, tiny_scene: Scene, catalogue: dict[str, Episode], domain: DomainModel
) -> None:
    episode = catalogue["cat_move"]
    first = solve_episode(tiny_scene, episode, domain=domain, cache_dir=tmp_path)
    (entry,) = tmp_path.glob("*.json")
    data = json.loads(entry.read_text(encoding="utf-8"))
    assert OracleResult.from_json(data).plan == first.plan
    entry.write_text(json.dumps({**data, "stages": "many"}), encoding="utf-8")
    again = solve_episode(tiny_scene, episode, domain=domain, cache_dir=tmp_path)
    assert not again.cached and again.plan == first.plan
    assert json.loads(entry.read_text(encoding="utf-8"))["stages"] == first.stages


def test_a_result_of_another_oracle_version_is_never_served(
    tmp_path: Path,
    tiny_scene: Scene,
    catalogue: dict[str, Episode],
    domain: DomainModel,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from cpartnr.planning import cache

    episode = catalogue["cat_move"]
    settings = {"planner": "fast-downward", "search": "lama-first", "time_limit": 60.0}
    key = result_key(tiny_scene, episode, domain.text, settings)
    assert solve_episode(tiny_scene, episode, domain=domain, cache_dir=tmp_path).cached is False
    monkeypatch.setattr(cache, "ORACLE_VERSION", "older")
    assert result_key(tiny_scene, episode, domain.text, settings) != key
    again = solve_episode(tiny_scene, episode, domain=domain, cache_dir=tmp_path)
    assert not again.cached and len(list(tmp_path.glob("*.json"))) == 2


def test_an_optimal_result_is_found_whatever_time_limit_stored_it(
    tmp_path: Path, tiny_scene: Scene, catalogue: dict[str, Episode], domain: DomainModel
) -> None:
    from cpartnr.planning.solve import cached_result

    episode = catalogue["cat_move"]
    assert cached_result(tiny_scene, episode, tmp_path, domain=domain) is None
    stored = solve_episode(
        tiny_scene, episode, search="lmcut", time_limit=7.0, domain=domain, cache_dir=tmp_path
    )
    found = cached_result(tiny_scene, episode, tmp_path, domain=domain)
    assert found is not None and found.cached and found.optimal
    assert found.plan == stored.plan
