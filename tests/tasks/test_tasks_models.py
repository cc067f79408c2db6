"""Episode files: validation with field paths, categories, round trips."""

from __future__ import annotations

import copy
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from cpartnr.errors import InputFileError
from cpartnr.io import load_json_model
from cpartnr.tasks.models import Episode, Evaluation, categories_of, load_episodes

DATA = Path(__file__).resolve().parents[1] / "data"
LINES = (DATA / "tiny_episodes.jsonl").read_text().splitlines()
TEMPORAL: dict[str, Any] = json.loads(LINES[4])
Mutation = Callable[[dict[str, Any]], None]


def test_the_tiny_episodes_load_and_round_trip() -> None:
    episodes = load_episodes(DATA / "tiny_episodes.jsonl")
    assert [e.episode_id for e in episodes][:2] == ["tiny_move", "tiny_inside"]
    assert len(episodes) == 6
    for episode in episodes:
        assert Episode.model_validate_json(episode.dump_line()) == episode
    cup = episodes[0].object_by_id["cup_0"]
    assert (cup.furniture, cup.relation) == ("counter_0", "on")
    plate = episodes[0].object_by_id["plate_1"]
    assert (plate.furniture, plate.relation) == ("cabinet_2", "within")


def evaluation(props: list[dict[str, Any]], cons: list[dict[str, Any]] | None = None) -> Evaluation:
    return Evaluation.model_validate({"propositions": props, "constraints": cons or []})


ON = {"function": "is_on_top", "args": {"object_handles": ["a"], "receptacle_handles": ["t"]}}
NEXT = {"function": "is_next_to", "args": {"entity_handles_a": ["a"], "entity_handles_b": ["b"]}}
CLEAN = {"function": "is_clean", "args": {"object_handles": ["a"]}}
EDGE = {"type": "TemporalConstraint", "args": {"dag_edges": [[0, 1]]}}
NO_EDGE = {"type": "TemporalConstraint", "args": {"dag_edges": []}}
TERMINAL = {"type": "TerminalSatisfactionConstraint", "args": {"proposition_indices": [0]}}


@pytest.mark.parametrize(
    ("props", "cons", "expected"),
    [
        ([ON], [TERMINAL], ("constraint_free",)),
        ([ON, ON], [NO_EDGE], ("constraint_free",)),
        ([ON, NEXT], [], ("spatial",)),
        ([ON, ON], [EDGE], ("temporal",)),
        ([ON, CLEAN], [], ("heterogeneous",)),
        ([NEXT, CLEAN], [EDGE], ("spatial", "temporal", "heterogeneous")),
    ],
)
def test_categories(props: list[Any], cons: list[Any], expected: tuple[str, ...]) -> None:
    assert categories_of(evaluation(props, cons)) == expected


def test_categories_of_the_tiny_episodes() -> None:
    episodes = {e.episode_id: e for e in load_episodes(DATA / "tiny_episodes.jsonl")}
    assert episodes["tiny_move"].categories == ("constraint_free",)
    assert episodes["tiny_clean"].categories == ("heterogeneous",)
    assert episodes["tiny_temporal"].categories == ("temporal", "heterogeneous")
    assert episodes["tiny_next_to"].categories == ("spatial",)


def both_on_and_within(d: dict[str, Any]) -> None:
    d["objects"][0]["within"] = "cabinet_2"


def neither_on_nor_within(d: dict[str, Any]) -> None:
    del d["objects"][1]["within"]


def bad_dependency_index(d: dict[str, Any]) -> None:
    dep = {"proposition_indices": [1], "depends_on": [2], "relation_type": "while_satisfied"}
    d["evaluation"]["dependencies"] = [dep]


def bad_edge_index(d: dict[str, Any]) -> None:
    d["evaluation"]["constraints"][0]["args"]["dag_edges"] = [[0, 7]]


def bad_terminal_index(d: dict[str, Any]) -> None:
    d["evaluation"]["constraints"][1]["args"]["proposition_indices"] = [0, -1]


def cycle(d: dict[str, Any]) -> None:
    d["evaluation"]["constraints"][0]["args"]["dag_edges"] = [[0, 1], [1, 0]]


def loop(d: dict[str, Any]) -> None:
    d["evaluation"]["constraints"][0]["args"]["dag_edges"] = [[1, 1]]


def misaligned_arg_names(d: dict[str, Any]) -> None:
    args = {"proposition_indices": [0, 1], "arg_names": ["object_handles"] * 3}
    d["evaluation"]["constraints"].append({"type": "SameArgConstraint", "args": args})


def duplicate_object(d: dict[str, Any]) -> None:
    d["objects"][3]["id"] = "cup_0"


def next_to_unknown(d: dict[str, Any]) -> None:
    d["next_to"] = [["cup_0", "ghost_9"]]


def one_agent(d: dict[str, Any]) -> None:
    del d["agents"]["agent_1"]


def unknown_function(d: dict[str, Any]) -> None:
    d["evaluation"]["propositions"][0]["function"] = "is_under"


def number_zero(d: dict[str, Any]) -> None:
    d["evaluation"]["propositions"][1]["args"]["number"] = 0


def missing_handles(d: dict[str, Any]) -> None:
    del d["evaluation"]["propositions"][0]["args"]["object_handles"]


def unknown_arg(d: dict[str, Any]) -> None:
    d["evaluation"]["propositions"][0]["args"]["colour"] = "red"


def unknown_state(d: dict[str, Any]) -> None:
    d["objects"][0]["states"]["is_hot"] = True


def missing_instruction(d: dict[str, Any]) -> None:
    del d["instruction"]


def no_propositions(d: dict[str, Any]) -> None:
    d["evaluation"]["propositions"] = []


CASES = [
    (both_on_and_within, "objects.0.on", "exactly one furniture"),
    (neither_on_nor_within, "objects.1.on", "exactly one furniture"),
    (bad_dependency_index, "evaluation.dependencies.0", "index 2 is out of range 0..1"),
    (bad_edge_index, "evaluation.constraints.0.args", "index 7 is out of range"),
    (bad_terminal_index, "evaluation.constraints.1.args", "index -1 is out of range"),
    (cycle, "evaluation.constraints.0.args", "cycle"),
    (loop, "evaluation.constraints.0.args", "loop"),
    (misaligned_arg_names, "evaluation.constraints.2.args.arg_names", "one per proposition"),
    (duplicate_object, "objects.3.id", "'cup_0' is used twice"),
    (next_to_unknown, "next_to.0", "unknown object 'ghost_9'"),
    (one_agent, "agents", "agent_1"),
    (unknown_function, "evaluation.propositions.0", "is_under"),
    (number_zero, "evaluation.propositions.1.args.number", "greater than or equal to 1"),
    (missing_handles, "evaluation.propositions.0.args.object_handles", "field required"),
    (unknown_arg, "evaluation.propositions.0.args.colour", "unknown field"),
    (unknown_state, "objects.0.states.is_hot", "is_clean"),
    (missing_instruction, "instruction", "field required"),
    (no_propositions, "evaluation.propositions", "at least 1"),
]


def mutated(mutate: Mutation) -> dict[str, Any]:
    data = copy.deepcopy(TEMPORAL)
    mutate(data)
    return data


@pytest.mark.parametrize(("mutate", "field", "reason"), CASES)
def test_bad_episode_file(tmp_path: Path, mutate: Mutation, field: str, reason: str) -> None:
    path = tmp_path / "episode.json"
    path.write_text(json.dumps(mutated(mutate)))
    with pytest.raises(InputFileError) as info:
        load_json_model(Episode, path)
    err = info.value
    assert (err.path, err.field) == (str(path), field)
    assert reason in err.reason
    assert str(err) == f"{path}: {field}: {err.reason}"


@pytest.mark.parametrize(("mutate", "field", "reason"), CASES[:3])
def test_bad_episode_line(tmp_path: Path, mutate: Mutation, field: str, reason: str) -> None:
    path = tmp_path / "episodes.jsonl"
    path.write_text(LINES[0] + "\n\n" + json.dumps(mutated(mutate)) + "\n")
    with pytest.raises(InputFileError) as info:
        load_episodes(path)
    assert info.value.field == f"line 3.{field}" and reason in info.value.reason


def test_episode_line_not_json(tmp_path: Path) -> None:
    path = tmp_path / "episodes.jsonl"
    path.write_text(LINES[0] + "\n{not json\n")
    with pytest.raises(InputFileError) as info:
        load_episodes(path)
    assert info.value.field == "line 2" and "not valid JSON" in info.value.reason
