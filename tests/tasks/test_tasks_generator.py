"""The generator: houses, the category schedule, episodes, their words, the committed val split."""

from __future__ import annotations

import random
import re
from collections import Counter
from functools import cache
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cpartnr.paths import split_dir
from cpartnr.scene.geometry import Geometry
from cpartnr.scene.models import Furniture, Scene, floor_id
from cpartnr.tasks.dataset import episode_problems, load_dataset
from cpartnr.tasks.evaluation import evaluate_states
from cpartnr.tasks.generator.catalogue import FURNITURE, OBJECTS, ROOMS, noun, plural
from cpartnr.tasks.generator.goals import Obj, SceneIndex
from cpartnr.tasks.generator.houses import MAX_ROOMS, MIN_ROOMS, generate_house
from cpartnr.tasks.generator.language import ORDER_WORDS, Ref, reference_options
from cpartnr.tasks.generator.split import (
    COMBO_WEIGHTS,
    GeneratedSplit,
    combo_schedule,
    generate_split,
    write_split,
)
from cpartnr.tasks.models import (
    STATE_FUNCTIONS,
    Episode,
    InRoom,
    Inside,
    NextTo,
    OnFloor,
    OnTop,
    StateProp,
    TemporalConstraint,
)
from cpartnr.tasks.state import WorldState

VAL = split_dir("val")
TARGET_SHARES = {"constraint_free": 0.25, "spatial": 0.35, "temporal": 0.26, "heterogeneous": 0.22}


@cache
def small_split() -> GeneratedSplit:
    """A quick train split over three houses, shared by the episode tests."""
    return generate_split("train", seed=7, count=150, houses=3)


def _ids(scene: Scene) -> dict[str, Scene]:
    return {scene.scene_id: scene}


# --- houses -------------------------------------------------------------------------------


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10**6), n_rooms=st.integers(MIN_ROOMS, MAX_ROOMS))
def test_houses_are_connected_furnished_and_walkable(seed: int, n_rooms: int) -> None:
    scene = generate_house(
        random.Random(seed), "h", n_rooms
    )  # Scene validates overlap, doors, connectivity
    assert len(scene.rooms) == n_rooms
    types = Counter(r.type for r in scene.rooms)
    for needed in ("kitchen", "living_room", "bedroom", "bathroom", "hallway"):
        assert types[needed] >= 1
    assert any(f.has_faucet for f in scene.furniture), "every house needs a sink"
    for f in scene.furniture:
        kind = FURNITURE[f.type]
        assert (f.supports, f.articulated, f.has_faucet) == (
            kind.supports,
            kind.articulated,
            kind.has_faucet,
        )
        assert f.type in {t for t, _, _ in ROOMS[scene.room_by_id[f.room].type].furniture}
    for value in [v for r in scene.rooms for v in (r.x, r.y, r.width, r.depth)] + [
        v for f in scene.furniture for v in (f.x, f.y)
    ]:
        assert value == round(value, 2) and value >= 0
    geometry = Geometry(scene)
    points = [(f.x, f.y, f.room) for f in scene.all_furniture]
    longest = max(geometry.path_length(a[:2], b[:2], a[2], b[2]) for a in points for b in points)
    assert 10 + 12 * longest < 600, "every Navigate must stay under the original's 600-step timeout"


def test_house_is_a_function_of_its_seed() -> None:
    a = generate_house(random.Random("x"), "h", 9)
    b = generate_house(random.Random("x"), "h", 9)
    c = generate_house(random.Random("y"), "h", 9)
    assert a == b and a != c


# --- the category schedule -------------------------------------------------------------------


@pytest.mark.parametrize("count", [1, 7, 333, 1000, 1234])
def test_schedule_keeps_the_weights(count: int) -> None:
    schedule = combo_schedule(random.Random(0), count)
    assert len(schedule) == count
    counts = Counter(schedule)
    total = sum(w for _, w in COMBO_WEIGHTS)
    for combo, weight in COMBO_WEIGHTS:
        assert abs(counts[combo] - count * weight / total) < 1


def test_the_weights_give_the_papers_mix() -> None:
    schedule = combo_schedule(random.Random(0), 1000)
    for name, share in TARGET_SHARES.items():
        n = sum(
            1 for combo in schedule if name in combo or (name == "constraint_free" and not combo)
        )
        assert n / 1000 == pytest.approx(share, abs=0.01)


# --- episodes --------------------------------------------------------------------------------


def _witness(scene: Scene, episode: Episode) -> list[tuple[int, WorldState, str | None]]:
    """Make the propositions true one at a time, in temporal order: the goal states of a plan."""
    props = episode.evaluation.propositions
    edges = [
        e
        for c in episode.evaluation.constraints
        if isinstance(c, TemporalConstraint)
        for e in c.args.dag_edges
    ]
    order: list[int] = []
    while len(order) < len(props):
        ready = [
            i
            for i in range(len(props))
            if i not in order and all(a in order for a, b in edges if b == i)
        ]
        order.append(ready[0])
    # A DifferentArg pair: the later member goes to another receptacle of the set.
    apart = {
        j
        for c in episode.evaluation.constraints
        if c.type == "DifferentArgConstraint"
        for j in c.args.proposition_indices[1:]
    }
    state = WorldState.initial(scene, episode)
    states: list[tuple[int, WorldState, str | None]] = [(0, state.copy(), None)]
    for step, i in enumerate(order, start=1):
        _make_true(props[i], state, scene, 1 if i in apart else 0)
        states.append((step, state.copy(), "agent_1"))
    return states


def _move(state: WorldState, obj: str, furniture: str, relation: str) -> None:
    state.pick(obj, "agent_1")
    state.place(obj, furniture, relation)  # type: ignore[arg-type]


def _make_true(prop: object, state: WorldState, scene: Scene, k: int = 0) -> None:
    if isinstance(prop, OnTop | Inside):
        for obj in prop.args.object_handles[: prop.args.number]:
            _move(
                state,
                obj,
                prop.args.receptacle_handles[k],
                "on" if isinstance(prop, OnTop) else "within",
            )
    elif isinstance(prop, InRoom):
        for obj in prop.args.object_handles[: prop.args.number]:
            _move(state, obj, floor_id(prop.args.room_ids[0]), "on")
    elif isinstance(prop, OnFloor):
        for obj in prop.args.object_handles[: prop.args.number]:
            _move(state, obj, floor_id(state.furniture_room[str(state.furniture[obj])]), "on")
    elif isinstance(prop, NextTo):
        b = prop.args.entity_handles_b[0]
        for a in prop.args.entity_handles_a[: prop.args.number]:
            _move(state, a, str(state.furniture[b]), "on")
            state.next_to.add(frozenset((a, b)))
    else:
        assert isinstance(prop, StateProp)
        key, value = STATE_FUNCTIONS[prop.function]
        for obj in prop.args.object_handles[: prop.args.number]:
            state.states[obj][key] = value


def test_every_episode_is_sound_and_reaches_success_in_its_order() -> None:
    generated = small_split()
    scenes = {s.scene_id: s for s in generated.scenes}
    assert len(generated.episodes) == 150
    for episode in generated.episodes:
        scene = scenes[episode.scene_id]
        assert episode_problems(scene, episode) == [], episode.episode_id
        result = evaluate_states(episode, _witness(scene, episode))
        assert result.success, (episode.episode_id, episode.instruction)


def test_episodes_have_objects_distractors_and_agents_apart() -> None:
    generated = small_split()
    scenes = {s.scene_id: s for s in generated.scenes}
    for episode in generated.episodes:
        scene = scenes[episode.scene_id]
        assert 3 <= len(episode.objects) <= 15
        named = {h for p in episode.evaluation.propositions for h in _object_handles(p)}
        assert set(episode.object_by_id) - named, "at least one distractor"
        geometry = Geometry(scene)
        rooms = {geometry.room_of((p.x, p.y)) for p in episode.agents.values()}
        assert len(rooms) == 2
        for p in episode.agents.values():
            assert (p.x, p.y) == (round(p.x, 2), round(p.y, 2))
        for obj in episode.objects:
            assert set(obj.states) == set(OBJECTS[obj.type].states)


def _object_handles(prop: object) -> list[str]:
    if isinstance(prop, NextTo):
        return prop.args.entity_handles_a + prop.args.entity_handles_b
    return list(prop.args.object_handles)  # type: ignore[attr-defined]


def test_heterogeneous_tasks_need_a_human_skill_and_others_do_not() -> None:
    for episode in small_split().episodes:
        states = [p for p in episode.evaluation.propositions if isinstance(p, StateProp)]
        assert ("heterogeneous" in episode.categories) == bool(states)
        assert all(p.function not in ("is_dirty", "is_empty") for p in states)


# --- words -----------------------------------------------------------------------------------


def _words(text: str) -> str:
    return " " + re.sub(r"[^a-z ]", " ", text.lower()) + " "


def test_order_words_appear_exactly_in_temporal_tasks() -> None:
    for episode in small_split().episodes:
        words = _words(episode.instruction)
        ordered = any(f" {w} " in words for w in ORDER_WORDS)
        assert ordered == ("temporal" in episode.categories), episode.instruction


def test_instructions_name_every_object_target_and_room() -> None:
    for episode in small_split().episodes:
        scene = {s.scene_id: s for s in small_split().scenes}[episode.scene_id]
        words = _words(episode.instruction)
        for prop in episode.evaluation.propositions:
            for h in _object_handles(prop):
                t = episode.object_by_id[h].type
                assert f" {noun(t)} " in words or f" {plural(t)} " in words, (
                    h,
                    episode.instruction,
                )
            if isinstance(prop, OnTop | Inside):
                f = scene.furniture_by_id[prop.args.receptacle_handles[0]]
                assert f" {noun(f.type).lower()}" in words or f" {plural(f.type).lower()}" in words
            if isinstance(prop, InRoom):
                room = noun(scene.room_by_id[prop.args.room_ids[0]].type)
                assert f" {room}" in words, episode.instruction
        assert episode.instruction[0].isupper() and episode.instruction[-1] in ".?"


def test_language_varies() -> None:
    starts = Counter(e.instruction.split()[0] for e in small_split().episodes)
    assert len(starts) >= 10
    temporal = [e.instruction for e in small_split().episodes if "temporal" in e.categories]
    shapes = {w for w in ORDER_WORDS for text in temporal if w in text.lower()}
    assert len(shapes) >= 4


def _obj(scene: Scene, otype: str, furniture: str) -> Obj:
    f: Furniture = scene.furniture_by_id[furniture]
    return Obj(otype, f, "on")


def _matching(ref: Ref, obj: Obj, objects: list[Obj], index: SceneIndex) -> list[Obj]:
    """What a listener would pick for the words of ``ref``: every object that fits them."""
    out = []
    for o in objects:
        if o.type != obj.type:
            continue
        if ref.kind == "room" and index.room_type_of(o.furniture) != ref.room_type:
            continue
        if ref.kind == "furniture":
            named = index.furniture_set(obj.furniture.type, ref.room_type)
            if o.furniture not in named or o.relation != obj.relation:
                continue
        out.append(o)
    return out


@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_every_offered_reference_fits_exactly_one_object(data: st.DataObject) -> None:
    scene = small_split().scenes[data.draw(st.integers(0, 2))]
    index = SceneIndex(scene)
    types = data.draw(st.lists(st.sampled_from(["cup", "book", "lamp"]), min_size=1, max_size=8))
    objects = []
    for t in types:
        f, rel = data.draw(st.sampled_from(index.homes(t)))
        objects.append(Obj(t, f, rel))
    for obj in objects:
        for ref in reference_options(obj, objects, index):
            assert _matching(ref, obj, objects, index) == [obj]


def test_a_reference_names_one_object_only() -> None:
    scene = small_split().scenes[0]
    index = SceneIndex(scene)
    kitchen = scene.furniture_of_room["kitchen_1"][0]
    living = scene.furniture_of_room["living_room_1"][0]
    a, b, c = _obj(scene, "cup", kitchen), _obj(scene, "cup", kitchen), _obj(scene, "cup", living)
    assert (
        reference_options(a, [a, b, c], index) == []
    )  # two cups on one counter: no name for either
    kinds = {r.kind for r in reference_options(c, [a, b, c], index)}
    assert "type" not in kinds and "room" in kinds
    assert {r.kind for r in reference_options(c, [c], index)} >= {"type", "room"}


# --- determinism and the committed split ------------------------------------------------------


def test_generation_is_deterministic_and_seeded(tmp_path: Path) -> None:
    a = generate_split("train", seed=3, count=40, houses=2)
    b = generate_split("train", seed=3, count=40, houses=2)
    c = generate_split("train", seed=4, count=40, houses=2)
    assert [e.dump_line() for e in a.episodes] == [e.dump_line() for e in b.episodes]
    assert [e.dump_line() for e in a.episodes] != [e.dump_line() for e in c.episodes]
    assert all(e.episode_id.startswith("train_") for e in a.episodes)
    assert all(s.scene_id.startswith("train_house_") for s in a.scenes)


def test_keep_drops_episodes_without_changing_the_others() -> None:
    full = generate_split("train", seed=3, count=30, houses=2)
    odd = generate_split(
        "train", seed=3, count=30, houses=2, keep=lambda s, e: int(e.episode_id[-1]) % 2 == 1
    )
    assert [e.dump_line() for e in odd.episodes] == [
        e.dump_line() for e in full.episodes if int(e.episode_id[-1]) % 2
    ]


def test_the_generator_reproduces_the_committed_val_split(tmp_path: Path) -> None:
    write_split(generate_split("val", seed=0), tmp_path)
    committed = sorted(p.relative_to(VAL).as_posix() for p in VAL.rglob("*") if p.is_file())
    made = sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*") if p.is_file())
    assert made == committed
    for rel in committed:
        assert (tmp_path / rel).read_bytes() == (VAL / rel).read_bytes(), rel


def test_the_committed_val_split_has_the_papers_shape() -> None:
    dataset = load_dataset(VAL)
    assert len(dataset.scenes) == 12 and len(dataset.episodes) == 1000
    assert {len(s.rooms) for s in dataset.scenes.values()} == set(range(MIN_ROOMS, MAX_ROOMS + 1))
    counts = Counter(c for e in dataset.episodes for c in e.categories)
    for name, share in TARGET_SHARES.items():
        assert abs(counts[name] / 1000 - share) <= 0.05
    per_scene = Counter(e.scene_id for e in dataset.episodes)
    assert set(per_scene) == set(dataset.scenes) and min(per_scene.values()) >= 80
    for episode in dataset.episodes:
        assert evaluate_states(episode, _witness(dataset.scene_of(episode), episode)).success
    numbered = [p for e in dataset.episodes for p in e.evaluation.propositions if p.args.number > 1]
    assert numbered and any(isinstance(p, NextTo) for p in numbered)
    kinds = Counter(c.type for e in dataset.episodes for c in e.evaluation.constraints)
    assert kinds["SameArgConstraint"] and kinds["DifferentArgConstraint"]
    assert any(e.evaluation.dependencies for e in dataset.episodes)
    assert any(" pour " in _words(e.instruction) for e in dataset.episodes)
