"""The oracle's lower bound: worked out by hand in a line house, and never beaten.

The line house is one hall, 30 m by 2 m: a shelf at x = 1, a counter at x = 5, a sofa at
x = 25, a table at x = 29 (all at y = 1; the floor's point is the hall's centre, x = 15).
The robot starts at x = 9, the human at x = 21. The cup goes from the shelf to the
counter, the book from the table to the sofa.

The optimum, by hand (no messages, so a walk ends only at a named point: Pick and Place
need the agent within 2 m of a furniture point, and no other named point is that close
to the shelf, the counter, the table or the sofa): the robot walks 8 m to the shelf
(10 + 12 * 8 = 106 steps), picks (2), walks 4 m to the counter (58), places (2): 168; the
human does the mirror image, at the same time: 168. Any other split makes one agent walk
the 20 m between the two ends at least once more. So the optimal makespan is 168.

The bound, by hand: the earliest Pick of the cup is the robot's after getting 8 - 2 = 6 m
closer (10 + 72 = 82); shelf and counter are 4 m apart, no more than the two reaches,
so the carry needs no walk (2 for the Pick), then the Place (2): 86, and the book alike.
The work: each object 4 busy steps (Pick, Place), 8 in all, neither agent busy before
step 82: (8 + 82 + 82) / 2 = 86. The bound is 86.
"""

from __future__ import annotations

import asyncio
import random
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given
from hypothesis import settings as hsettings
from hypothesis import strategies as st

from cpartnr.agents.script import ScriptAgent
from cpartnr.planning.bound import Carries, lower_bound, move_steps
from cpartnr.protocol.agent import AGENT_IDS, Agent
from cpartnr.runner.oracle import OracleOptions, oracle_row
from cpartnr.runner.oracle_bound import check_bounds
from cpartnr.runner.records import ResultRecord
from cpartnr.scene.models import Scene
from cpartnr.sim.config import SimConfig
from cpartnr.sim.engine import play_episode
from cpartnr.tasks.models import Episode

LINE: dict[str, Any] = {
    "scene_id": "line_house",
    "rooms": [{"id": "hall_0", "type": "hallway", "x": 0.0, "y": 0.0, "width": 30.0, "depth": 2.0}],
    "doors": [],
    "furniture": [
        {"id": "shelf_a", "type": "shelves", "room": "hall_0", "x": 1.0, "y": 1.0},
        {"id": "counter_c", "type": "counter", "room": "hall_0", "x": 5.0, "y": 1.0},
        {"id": "sofa_d", "type": "sofa", "room": "hall_0", "x": 25.0, "y": 1.0},
        {"id": "table_b", "type": "table", "room": "hall_0", "x": 29.0, "y": 1.0},
    ],
}
OPTIMUM, BOUND = 168, 86


def _on(obj: str, furniture: str) -> dict[str, Any]:
    args = {"object_handles": [obj], "receptacle_handles": [furniture]}
    return {"function": "is_on_top", "args": args}


@pytest.fixture(scope="module")
def line() -> tuple[Scene, Episode]:
    scene = Scene.model_validate(LINE)
    episode = Episode.model_validate(
        {
            "episode_id": "line_swap",
            "scene_id": "line_house",
            "instruction": "Put the cup on the counter and the book on the sofa.",
            "objects": [
                {"id": "cup_0", "type": "cup", "on": "shelf_a"},
                {"id": "book_1", "type": "book", "on": "table_b"},
            ],
            "agents": {"agent_0": {"x": 9.0, "y": 1.0}, "agent_1": {"x": 21.0, "y": 1.0}},
            "evaluation": {"propositions": [_on("cup_0", "counter_c"), _on("book_1", "sofa_d")]},
        }
    )
    return scene, episode


def _play(scene: Scene, episode: Episode, agents: dict[str, Agent]) -> Any:
    return play_episode(scene, episode, agents, SimConfig(look_at_start=True)).metrics


def test_the_line_house_optimum_plan_replay_and_bound_agree(
    line: tuple[Scene, Episode], tmp_path: Path
) -> None:
    scene, episode = line
    bound = lower_bound(scene, episode)
    assert (bound.steps, bound.chain, bound.work, bound.proof) == (BOUND, 86, 86, "relaxation")
    assert move_steps(8 - 2) == 82 and move_steps(4 - 4) == 0
    opts = OracleOptions(search="lmcut", time_limit=60.0, cache=tmp_path)
    row = asyncio.run(oracle_row(scene, episode, opts))
    # The optimal plan, its schedule and its replay: the hand-worked optimum.
    assert row["plan_status"] == "optimal" and row["objective"] == "total_cost"
    assert row["makespan_steps"] == row["sim_steps"] == row["best_plan_steps"] == OPTIMUM
    assert row["optimal_cost_steps"] == 2 * OPTIMUM and row["lower_bound_steps"] == BOUND
    assert {a["agent"] for a in row["plan"]} == set(AGENT_IDS)
    # The hand-worked optimum played by two scripts, and the scripted pair: never below.
    robot = ["Navigate[shelf_a]", "Pick[cup_0]", "Navigate[counter_c]",
             "Place[cup_0, on, counter_c, None, None]"]  # fmt: skip
    human = ["Navigate[table_b]", "Pick[book_1]", "Navigate[sofa_d]",
             "Place[book_1, on, sofa_d, None, None]"]  # fmt: skip
    played = _play(scene, episode, {"agent_0": ScriptAgent("agent_0", robot),
                                    "agent_1": ScriptAgent("agent_1", human)})  # fmt: skip
    assert played.success and played.sim_steps == OPTIMUM
    # The satisficing search's plan (the default) is a best found plan, above the optimum;
    # with the optimal plan in the cache, the default run takes it as its best plan.
    satisficing = asyncio.run(oracle_row(scene, episode, OracleOptions(cache=None)))
    assert satisficing["plan_status"] == "best found"
    assert satisficing["best_plan_steps"] == satisficing["sim_steps"] >= OPTIMUM
    best = asyncio.run(oracle_row(scene, episode, OracleOptions(cache=tmp_path)))
    assert best["best_plan_steps"] == OPTIMUM and best["optimal_cost_steps"] == 2 * OPTIMUM


def test_an_episode_below_its_bound_is_reported_with_both_numbers(
    line: tuple[Scene, Episode],
) -> None:
    scene, _ = line

    def record(steps: int, success: bool = True) -> ResultRecord:
        return ResultRecord(
            run_id="r", episode_id="line_swap", scene_id="line_house", condition="binary",
            agents="scripted", categories=["constraint_free"], success=success,
            sim_steps=steps,
        )  # fmt: skip

    verdict = check_bounds([record(OPTIMUM), record(BOUND - 1), record(3, False)], [line])
    assert verdict.checked == 2 and len(verdict.below) == 1
    sentence = verdict.below[0].sentence()
    assert "line_swap" in sentence and f"{BOUND - 1} sim steps" in sentence
    assert f"lower bound of {BOUND}" in sentence and "binary" in sentence
    assert "2 successful episode lines checked, 1 below" in verdict.summary()
    assert scene.scene_id == "line_house"


# --- the property: whatever two agents do, a success takes at least the bound ---------

FURNITURE = ("shelf_a", "counter_c", "sofa_d", "table_b")


@st.composite
def line_episodes(draw: st.DrawFn) -> Episode:
    """Two objects of the line house, each on a furniture, each to go on another."""
    xs = st.floats(min_value=0.5, max_value=29.5)
    places = draw(st.lists(st.sampled_from(FURNITURE), min_size=2, max_size=2))
    goals = [draw(st.sampled_from([f for f in FURNITURE if f != p])) for p in places]
    objects = [{"id": f"cup_{i}", "type": "cup", "on": p} for i, p in enumerate(places)]
    props = [_on(f"cup_{i}", g) for i, g in enumerate(goals)]
    return Episode.model_validate(
        {
            "episode_id": "line_random",
            "scene_id": "line_house",
            "instruction": "Move the cups.",
            "objects": objects,
            "agents": {a: {"x": draw(xs), "y": 1.0} for a in AGENT_IDS},
            "evaluation": {"propositions": props[: draw(st.integers(1, 2))]},
        }
    )


def _random_scripts(episode: Episode, seed: int) -> dict[str, Agent]:
    """Each object's move given to a random agent, with random detours and Waits."""
    rng = random.Random(seed)
    lines: dict[str, list[str]] = {a: [] for a in AGENT_IDS}
    places = ["hall_0", "floor_hall_0", *FURNITURE]
    for prop in episode.evaluation.propositions:
        obj = prop.args.object_handles[0]
        goal = prop.args.receptacle_handles[0]  # type: ignore[union-attr]
        mine = lines[rng.choice(AGENT_IDS)]
        for _ in range(rng.randint(0, 2)):
            mine.append(rng.choice([f"Navigate[{rng.choice(places)}]", "Wait[]"]))
        if rng.random() < 0.5:
            mine.append(f"Rearrange[{obj}, on, {goal}, None, None]")
        else:
            place = f"Place[{obj}, on, {goal}, None, None]"
            mine += [f"Navigate[{obj}]", f"Pick[{obj}]", f"Navigate[{goal}]", place]
    return {a: ScriptAgent(a, lines[a]) for a in AGENT_IDS}


@given(line_episodes(), st.integers(0, 2**16))
@hsettings(max_examples=40, suppress_health_check=[HealthCheck.function_scoped_fixture])
def test_no_pair_of_agents_beats_the_bound(episode: Episode, seed: int) -> None:
    from cpartnr.agents.registry import make

    scene = Scene.model_validate(LINE)
    bound = lower_bound(scene, episode, Carries(scene))
    pairs: list[dict[str, Agent]] = [
        _random_scripts(episode, seed),
        {a: make("scripted", a) for a in AGENT_IDS},
    ]
    outcomes = []
    for agents in pairs:
        metrics = _play(scene, episode, agents)
        outcomes.append(metrics.success)
        if metrics.success:
            assert metrics.sim_steps >= bound.steps, (episode.dump_line(), bound)
    SUCCESSES.extend(outcomes)


SUCCESSES: list[bool] = []


def test_the_property_saw_successes_of_both_kinds() -> None:
    """The property above is not vacuous: random scripts and scripted pairs succeed often."""
    if not SUCCESSES:
        pytest.skip("the property test did not run in this session")
    assert any(SUCCESSES[0::2]), "no random script succeeded"
    assert sum(SUCCESSES[1::2]) >= len(SUCCESSES) // 4, "scripted pairs mostly fail"
