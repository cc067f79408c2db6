"""The ``count_pairs`` quirk: PARTNR's set_predicate counts satisfied (handle, target) pairs.

predicate_wrappers.py:126-135 (partnr-planner): without ``is_same_b`` the loop over
``itertools.product(entity_handles_a, entity_handles_b)`` counts every satisfied pair, so
with ``number = 2`` one cup next to both a book and a lamp satisfies ``is_next_to``.
"""

from __future__ import annotations

from cpartnr.sim.config import SimConfig
from cpartnr.tasks.evaluation import EvaluationRules, Evaluator, evaluate_states
from cpartnr.tasks.state import WorldState
from tests.tasks.tiny import SCENE, R, make_episode

PAIRS = EvaluationRules(count_pairs=True)


def one_cup_next_to_two(same: bool = False) -> tuple[list[float], list[float]]:
    args = {
        "entity_handles_a": ["cup_0", "plate_1"],
        "entity_handles_b": ["book_2", "vase_5"],
        "number": 2,
        "is_same_b": same,
    }
    episode = make_episode([{"function": "is_next_to", "args": args}])
    out = []
    for rules in (EvaluationRules(), PAIRS):
        state = WorldState.initial(SCENE, episode)
        ev = Evaluator(episode, state, rules=rules)
        snaps = [(0, state.copy(), None)]
        for step, (obj, other) in enumerate(
            [("vase_5", None), ("cup_0", None), ("cup_0", "book_2"), ("cup_0", "vase_5")], 1
        ):
            if other is None:
                state.pick(obj, R)
                state.place(obj, "table_5", "on")
            else:
                state.next_to.add(frozenset((obj, other)))
            ev.update(state, step, R, [obj] + ([other] if other else []))
            snaps.append((step, state.copy(), R))
        fast = ev.result().percent_complete
        full = evaluate_states(episode, snaps, rules).percent_complete
        out.append([fast, full])
    return out[0], out[1]


def test_one_cup_next_to_a_book_and_a_vase_counts_twice_only_with_the_quirk() -> None:
    plain, pairs = one_cup_next_to_two()
    assert plain == [0.5, 0.5]  # one distinct handle of the two asked
    assert pairs == [1.0, 1.0]  # two satisfied pairs: PARTNR as shipped


def test_is_same_b_counts_handles_per_target_either_way() -> None:
    plain, pairs = one_cup_next_to_two(same=True)
    assert plain == pairs == [0.5, 0.5]


def test_count_pairs_is_off_by_default_and_part_of_all() -> None:
    assert not SimConfig().evaluation_rules.count_pairs
    assert SimConfig(quirks="all").evaluation_rules.count_pairs
    assert SimConfig(quirks="count_pairs").evaluation_rules == PAIRS
