"""Known answers from PARTNR's own evaluation code, on handmade cases in the tiny house.

The numbers below came from running partnr-planner's ``habitat_llm/agent/env/measures.py``
(``AutoEvalPropositionTracker``), ``evaluation/evaluation_functions.py`` and
``evaluation/predicate_wrappers.py`` at commit ddfff19f4b6c098a31edea4d19e7b75db72433c2,
with habitat's simulator stubbed by a symbolic world (the same states as here, one PARTNR
update per sim step). They were run twice: as shipped, and with its three evident slips
mended (string values compared whole, not as character sets, evaluation_functions.py:
98-109; the copies' own indices added to the dependencies, :554; ``set_predicate``
returning a failure when the count is not reached, predicate_wrappers.py:123 and :136).
The default rules give the mended answers; each quirk option gives the shipped answer
where its slip is the one involved, and all three together give PARTNR as shipped on
every case.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from cpartnr.scene.models import load_scene
from cpartnr.tasks.evaluation import EvalResult, EvaluationRules, Evaluator, evaluate_states
from cpartnr.tasks.models import Episode, load_episodes
from cpartnr.tasks.state import WorldState

DATA = Path(__file__).resolve().parents[1] / "data"
SCENE = load_scene(DATA / "tiny_scene.json")
BASE: dict[str, Any] = json.loads(
    next(
        e for e in load_episodes(DATA / "tiny_episodes.jsonl") if e.episode_id == "tiny_move"
    ).dump_line()
)
R, H = "agent_0", "agent_1"
RECS = ["sofa_6", "table_5"]


def on(objs: list[str], recs: list[str], **kw: Any) -> dict[str, Any]:
    return {
        "function": "is_on_top",
        "args": {"object_handles": objs, "receptacle_handles": recs, **kw},
    }


def lamp_on() -> dict[str, Any]:
    return {"function": "is_powered_on", "args": {"object_handles": ["lamp_3"]}}


def terminal(*indices: int) -> dict[str, Any]:
    return {
        "type": "TerminalSatisfactionConstraint",
        "args": {"proposition_indices": list(indices)},
    }


def temporal(*edges: tuple[int, int]) -> dict[str, Any]:
    return {"type": "TemporalConstraint", "args": {"dag_edges": [list(e) for e in edges]}}


def arg(kind: str, indices: list[int]) -> dict[str, Any]:
    names = ["receptacle_handles"] * len(indices)
    return {"type": kind, "args": {"proposition_indices": indices, "arg_names": names}}


class Case:
    """A hand-driven episode: each change is one update, as the simulator makes them."""

    def __init__(self, props: list[dict[str, Any]], deps: Any = (), cons: Any = ()) -> None:
        data = dict(BASE)
        evaluation = {"propositions": props, "dependencies": list(deps), "constraints": list(cons)}
        self.episode = Episode.model_validate({**data, "evaluation": evaluation})
        self.state = WorldState.initial(SCENE, self.episode, {R: "kitchen_1", H: "living_room_1"})
        self.snapshots: list[tuple[int, WorldState, str | None]] = [(0, self.state.copy(), None)]

    def _up(self, step: int, actor: str) -> Case:
        self.snapshots.append((step, self.state.copy(), actor))
        return self

    def pick(self, obj: str, step: int) -> Case:
        self.state.pick(obj, R)
        return self._up(step, R)

    def place(self, obj: str, furniture: str, step: int) -> Case:
        self.state.place(obj, furniture, "on")
        return self._up(step, R)

    def move(self, obj: str, furniture: str, step: int) -> Case:
        return self.pick(obj, step).place(obj, furniture, step)

    def lamp(self, step: int) -> Case:
        self.state.states["lamp_3"]["is_powered_on"] = True
        return self._up(step, H)

    def enter(self, room: str, step: int) -> Case:
        self.state.agent_room[R] = room
        return self._up(step, R)

    def result(self, rules: EvaluationRules | None = None) -> EvalResult:
        ev = Evaluator(self.episode, self.snapshots[0][1].copy(), rules=rules)
        for step, state, actor in self.snapshots[1:]:
            ev.update(state.copy(), step, actor)
        res = ev.result()
        assert res == evaluate_states(self.episode, self.snapshots, rules)
        return res


def case(name: str) -> Case:
    props3 = [on(["cup_0"], ["table_5"]), on(["plate_1"], ["table_5"]), lamp_on()]
    if name == "temporal_units":  # vase on the table at 79, book on the sofa at 123, cup at 179
        c = Case(
            [on(["book_2"], ["sofa_6"]), on(["vase_5", "cup_0"], ["table_5"], number=2)],
            cons=[temporal((0, 1))],
        )
        c.pick("vase_5", 70).place("vase_5", "table_5", 79).pick("book_2", 110)
        return c.place("book_2", "sofa_6", 123).pick("cup_0", 170).place("cup_0", "table_5", 179)
    if name.startswith("terminal_units"):  # 2 placed, 1 taken back (the last or the first)
        c = Case([on(["vase_5", "cup_0"], ["table_5"], number=2)], cons=[terminal(0)])
        c.pick("vase_5", 10).place("vase_5", "table_5", 19).pick("cup_0", 30)
        back = "vase_5" if name.endswith("first_back") else "cup_0"
        return c.place("cup_0", "table_5", 39).pick(back, 50)
    if name == "samearg_pivot":  # the vase on sofa_6 at step 0; cup and lamp later on table_5
        c = Case(
            [on(["vase_5"], RECS), on(["cup_0"], RECS), on(["lamp_3"], RECS)],
            cons=[arg("SameArgConstraint", [0, 1, 2])],
        )
        c.pick("cup_0", 10).place("cup_0", "table_5", 19).pick("lamp_3", 30)
        return c.place("lamp_3", "table_5", 39)
    if name == "differentarg_units":
        c = Case(
            [on(["cup_0"], RECS), on(["plate_1", "apple_4"], RECS, number=2)],
            cons=[arg("DifferentArgConstraint", [0, 1])],
        )
        c.pick("cup_0", 5).place("cup_0", "table_5", 9).pick("plate_1", 20)
        return c.place("plate_1", "sofa_6", 29).pick("apple_4", 40).place("apple_4", "table_5", 49)
    if name == "inroom_held":  # the cup carried into living_room_1
        room = {
            "function": "is_in_room",
            "args": {"object_handles": ["cup_0"], "room_ids": ["living_room_1"]},
        }
        return Case([room]).pick("cup_0", 5).enter("hallway_1", 20).enter("living_room_1", 40)
    if name == "dep_chain_reads_evaluated":  # 2 reads 1 while 1 is itself gated
        deps = [
            {"proposition_indices": [1], "depends_on": [0], "relation_type": "after_satisfied"},
            {"proposition_indices": [2], "depends_on": [1], "relation_type": "while_satisfied"},
        ]
        c = Case(
            [on(["cup_0"], ["table_5"]), lamp_on(), on(["book_2"], ["shelf_4"])],
            deps=deps,
            cons=[terminal(2)],
        )
        return c.lamp(2).move("book_2", "shelf_4", 4).move("cup_0", "table_5", 10)
    if name == "dep_unroll_index":  # a dependency over a number=2 proposition
        deps = [{"proposition_indices": [0], "depends_on": [2], "relation_type": "after_satisfied"}]
        props = [
            on(["cup_0", "plate_1"], ["table_5"], number=2),
            lamp_on(),
            on(["book_2"], ["shelf_4"]),
        ]
        c = Case(props, deps=deps, cons=[temporal((2, 1))])
        return (
            c.move("cup_0", "table_5", 5)
            .lamp(6)
            .move("book_2", "shelf_4", 10)
            .move("plate_1", "table_5", 15)
        )
    relation, mode = name.removeprefix("dep_").rsplit("_", 1)
    dep = {
        "proposition_indices": [2],
        "depends_on": [0, 1],
        "relation_type": relation,
        "dependency_mode": mode,
    }
    c = Case(props3, deps=[dep])
    return c.move("cup_0", "table_5", 1).lamp(2).move("plate_1", "table_5", 3).pick("cup_0", 4)


# name: (percent_complete shipped, mended; first satisfaction of the originals, mended)
ANSWERS: dict[str, tuple[float, float, list[int | None]]] = {
    "temporal_units": (2 / 3, 2 / 3, [123, 179]),
    "terminal_units": (0.5, 0.5, [39]),
    "terminal_units_first_back": (1.0, 0.5, [39]),
    "samearg_pivot": (1.0, 1 / 3, [0, 19, 39]),
    "differentarg_units": (1 / 3, 2 / 3, [9, 49]),
    "inroom_held": (1.0, 1.0, [40]),
    "dep_while_satisfied_all": (1.0, 1.0, [1, 3, 4]),
    "dep_while_satisfied_any": (1.0, 1.0, [1, 3, 2]),
    "dep_after_satisfied_all": (1.0, 1.0, [1, 3, 4]),
    "dep_after_satisfied_any": (1.0, 1.0, [1, 3, 2]),
    "dep_after_unsatisfied_all": (2 / 3, 2 / 3, [1, 3, None]),
    "dep_after_unsatisfied_any": (1.0, 1.0, [1, 3, 5]),
    "dep_before_satisfied_all": (2 / 3, 2 / 3, [1, 3, None]),
    "dep_before_satisfied_any": (1.0, 1.0, [1, 3, 2]),
    "dep_chain_reads_evaluated": (1.0, 1.0, [10, 11, 12]),
    "dep_unroll_index": (1.0, 0.75, [15, 6, 10]),
}
# The quirk that reproduces PARTNR as shipped, where one slip is the only difference.
SHIPPED_BY = {
    "samearg_pivot": EvaluationRules(samearg_char_sets=True),
    "differentarg_units": EvaluationRules(samearg_char_sets=True),
    "dep_unroll_index": EvaluationRules(unroll_index=True),
    "terminal_units_first_back": EvaluationRules(last_pair_result=True),
}


@pytest.mark.parametrize("name", sorted(ANSWERS))
def test_default_rules_give_partnrs_mended_answers(name: str) -> None:
    _, corrected, first = ANSWERS[name]
    res = case(name).result()
    assert res.percent_complete == pytest.approx(corrected)
    assert res.success == (corrected == 1.0)
    assert res.first_satisfied == first


@pytest.mark.parametrize("name", sorted(SHIPPED_BY))
def test_each_quirk_gives_partnrs_shipped_answer(name: str) -> None:
    shipped, corrected, _ = ANSWERS[name]
    assert shipped != corrected
    assert case(name).result(SHIPPED_BY[name]).percent_complete == pytest.approx(shipped)


def test_all_quirks_on_give_partnr_as_shipped() -> None:
    shipped = EvaluationRules(samearg_char_sets=True, unroll_index=True, last_pair_result=True)
    for name, (expected, _, _) in ANSWERS.items():
        assert case(name).result(shipped).percent_complete == pytest.approx(expected), name


def test_unroll_index_quirk_gates_the_wrong_proposition() -> None:
    res = case("dep_unroll_index").result(EvaluationRules(unroll_index=True))
    # The lamp (index 1, the loop counter) waits for the book; the copy of 0 does not.
    assert res.first_satisfied == [15, 11, 10]
