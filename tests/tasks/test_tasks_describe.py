"""Each proposition, dependency and constraint says itself in words."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from pydantic import TypeAdapter

from cpartnr.tasks.describe import (
    describe_constraint,
    describe_dependency,
    describe_evaluation,
    describe_proposition,
)
from cpartnr.tasks.models import Constraint, Dependency, Proposition, load_episodes

DATA = Path(__file__).resolve().parents[1] / "data"
PROP = TypeAdapter(Proposition)
CONSTRAINT = TypeAdapter(Constraint)


def prop(function: str, **args: Any) -> str:
    return describe_proposition(PROP.validate_python({"function": function, "args": args}))


ON = {"receptacle_handles": ["table_5"]}


@pytest.mark.parametrize(
    ("function", "args", "text"),
    [
        ("is_on_top", {"object_handles": ["cup_0"], **ON}, "cup_0 is on table_5"),
        (
            "is_on_top",
            {"object_handles": ["cup_0", "cup_1"], "receptacle_handles": ["table_5", "shelf_4"]},
            "one of cup_0, cup_1 is on table_5 or shelf_4",
        ),
        (
            "is_on_top",
            {"object_handles": ["cup_0", "plate_1"], "number": 2, **ON},
            "cup_0 and plate_1 are on table_5",
        ),
        (
            "is_on_top",
            {
                "object_handles": ["cup_0", "cup_1", "plate_2"],
                "receptacle_handles": ["table_5", "shelf_4"],
                "number": 2,
                "is_same_receptacle": True,
            },
            "at least 2 of cup_0, cup_1, plate_2 are on the same one of table_5, shelf_4",
        ),
        (
            "is_inside",
            {"object_handles": ["apple_4"], "receptacle_handles": ["fridge_3"]},
            "apple_4 is inside fridge_3",
        ),
        (
            "is_in_room",
            {"object_handles": ["cup_0", "vase_5"], "room_ids": ["kitchen_1"], "number": 2},
            "cup_0 and vase_5 are in kitchen_1",
        ),
        (
            "is_in_room",
            {
                "object_handles": ["cup_0", "vase_5"],
                "room_ids": ["kitchen_1", "bedroom_1"],
                "number": 2,
                "is_same_room": True,
            },
            "cup_0 and vase_5 are in the same one of kitchen_1, bedroom_1",
        ),
        ("is_on_floor", {"object_handles": ["book_2"]}, "book_2 is on the floor"),
        (
            "is_next_to",
            {"entity_handles_a": ["vase_5"], "entity_handles_b": ["book_2", "cup_0"]},
            "vase_5 is next to book_2 or cup_0",
        ),
        ("is_clean", {"object_handles": ["cup_0"]}, "cup_0 is clean"),
        ("is_dirty", {"object_handles": ["cup_0"]}, "cup_0 is dirty"),
        ("is_filled", {"object_handles": ["cup_0"]}, "cup_0 is filled"),
        ("is_empty", {"object_handles": ["cup_0"]}, "cup_0 is empty"),
        ("is_powered_on", {"object_handles": ["lamp_3"]}, "lamp_3 is powered on"),
        (
            "is_powered_off",
            {"object_handles": ["lamp_3", "tv_9"]},
            "one of lamp_3, tv_9 is powered off",
        ),
    ],
)
def test_describe_proposition(function: str, args: dict[str, Any], text: str) -> None:
    assert prop(function, **args) == text


@pytest.mark.parametrize(
    ("relation", "mode", "depends_on", "text"),
    [
        ("while_satisfied", "all", [0], "proposition 2 is checked only while proposition 0 holds"),
        (
            "after_satisfied",
            "all",
            [0, 1],
            "proposition 2 is checked only once each of propositions 0, 1 has held",
        ),
        (
            "after_unsatisfied",
            "any",
            [0, 1],
            "proposition 2 is checked only once one of propositions 0, 1 has held and then "
            "stopped holding",
        ),
        (
            "before_satisfied",
            "all",
            [1],
            "proposition 2 is checked only until proposition 1 first holds",
        ),
    ],
)
def test_describe_dependency(relation: str, mode: str, depends_on: list[int], text: str) -> None:
    dep = Dependency(
        proposition_indices=[2],
        depends_on=depends_on,
        relation_type=relation,
        dependency_mode=mode,
    )
    assert describe_dependency(dep) == text


def constraint(kind: str, **args: Any) -> str:
    return describe_constraint(CONSTRAINT.validate_python({"type": kind, "args": args}))


def test_describe_constraints() -> None:
    assert constraint("TemporalConstraint", dag_edges=[[0, 1], [0, 2]]) == (
        "proposition 0 must be satisfied before proposition 1; "
        "proposition 0 must be satisfied before proposition 2"
    )
    assert constraint("TemporalConstraint", dag_edges=[]) == "no order is required"
    assert (
        constraint("TerminalSatisfactionConstraint", proposition_indices=[1])
        == "proposition 1 must still hold at the end"
    )
    same = {"proposition_indices": [0, 1, 2], "arg_names": ["receptacle_handles"]}
    assert constraint("SameArgConstraint", **same) == (
        "propositions 0, 1 and 2 must be satisfied with the same receptacle"
    )
    diff = {"proposition_indices": [0, 1], "arg_names": ["room_ids"]}
    assert constraint("DifferentArgConstraint", **diff) == (
        "propositions 0 and 1 must each be satisfied with a different room"
    )


def test_describe_evaluation_of_the_tiny_episodes() -> None:
    episodes = {e.episode_id: e for e in load_episodes(DATA / "tiny_episodes.jsonl")}
    assert describe_evaluation(episodes["tiny_move"].evaluation) == ["0. cup_0 is on table_5"]
    assert describe_evaluation(episodes["tiny_temporal"].evaluation) == [
        "0. book_2 is on shelf_4",
        "1. lamp_3 is powered on",
        "proposition 0 must be satisfied before proposition 1",
        "propositions 0 and 1 must still hold at the end",
    ]
    for episode in episodes.values():
        lines = describe_evaluation(episode.evaluation)
        assert all(line and "[" not in line and "_handles" not in line for line in lines)
