"""The oracle on a catalogue of handmade episodes with known optimal plans.

The tiny house (tests/data/tiny_scene.json): kitchen 0..6 x 0..5 with counter_0 (1, 1),
sink_1 (3, 0.5, faucet), cabinet_2 (5, 1, articulated); hallway 6..9 with shelf_4
(7.5, 4.5); living room 9..15 with table_5 (12, 2.5) and sofa_6 (14, 4); bedroom above
the kitchen with bed_7 (3, 8). Doors at (6, 2.5), (9, 2.5) and (3, 5). The robot starts
at (2, 2.5), the human at (12, 3). A walk of d metres takes ceil(10 + 12 d) steps.

Known optimal costs (sum of both agents' steps), worked out by hand:

- cat_move: robot to counter_0 (1.80 m: 32), Pick 2, to table_5 through both doors
  (5.22 + 3 + 3 m: 145), Place 2 = 181 (the human would need 146 just to reach the cup).
- cat_closed_cabinet: robot to cabinet_2 (3.35 m: 51), Open 3, Pick 2, to shelf_4
  (1.80 + 2.5 m: 62), Place 2 = 120.
- cat_clean_at_sink (a cup needs a faucet; only the human cleans): human to counter_0
  (3.04 + 3 + 5.22 m: 146), Pick 2, to sink_1 (2.06 m: 35), Clean 2 = 185.
- cat_fill_then_pour (the plant must stay on the table): human to sink_1 (3.04 + 3 +
  3.61 m: 126), Pick jug 2, Fill 2, back to table_5 (126), Pour 2 = 258; carrying the
  plant to the sink and back would cost 16 + 2 + 126 + 2 + 126 + 2 = 274.
- cat_temporal (stage 0, then stage 1): human to table_5 (0.5 m: 16), Pick 2, to shelf_4
  (3 + 2.5 m: 76), Place 2; then to bed_7 (2.5 + 3.91 + 3 m: 123), PowerOn 3 = 222.
- cat_next_to: human to sofa_6 (2.24 m: 37), Pick 2, to table_5 (2.5 m: 40),
  Place next to the book 2 = 81.
"""

from __future__ import annotations

import asyncio
from typing import Any

import pytest

from cpartnr.planning import (
    DomainModel,
    OracleResult,
    PlanStatus,
    build_schedule,
    compile_task,
    solve_episode,
)
from cpartnr.planning.compile import build_problem
from cpartnr.planning.solve import stage_problems
from cpartnr.runner.oracle import replay_schedule
from cpartnr.scene.models import Scene
from cpartnr.tasks.models import Episode

KNOWN_OPTIMAL = {
    "cat_move": 181,
    "cat_closed_cabinet": 120,
    "cat_clean_at_sink": 185,
    "cat_fill_then_pour": 258,
    "cat_temporal": 222,
    "cat_next_to": 81,
}
SOLVABLE = [*KNOWN_OPTIMAL, "cat_two_of_three", "cat_same_arg"]
UNSOLVABLE = ["cat_unsolvable_within_table", "cat_unsolvable_already_on"]


def _validate(domain: DomainModel, scene: Scene, episode: Episode, result: OracleResult) -> int:
    """unified-planning's validator on every stage; returns the summed metric value."""
    import unified_planning.shortcuts as up
    from unified_planning.engines import ValidationResultStatus
    from unified_planning.plans import ActionInstance, SequentialPlan

    task = compile_task(scene, episode)
    total = 0
    for sp in stage_problems(scene, episode, result):
        problem = build_problem(domain, task, list(sp.facts), list(sp.goals))
        plan = SequentialPlan(
            [
                ActionInstance(problem.action(s.name), tuple(problem.object(a) for a in s.args))
                for s in sp.steps
            ]
        )
        with up.PlanValidator(problem_kind=problem.kind, plan_kind=plan.kind) as validator:
            verdict = validator.validate(problem, plan)
        assert verdict.status == ValidationResultStatus.VALID, (episode.episode_id, sp.stage)
        total += int(next(iter(verdict.metric_evaluations.values())))
    return total


def _replay(scene: Scene, episode: Episode, result: OracleResult) -> Any:
    schedule = build_schedule(compile_task(scene, episode), result.plan)
    outcome, failures = asyncio.run(replay_schedule(scene, episode, schedule))
    assert failures == [], failures
    return outcome, schedule


@pytest.mark.parametrize("episode_id", list(KNOWN_OPTIMAL))
def test_optimal_search_finds_the_known_cost(
    episode_id: str, tiny_scene: Scene, catalogue: dict[str, Episode], domain: DomainModel
) -> None:
    episode = catalogue[episode_id]
    result = solve_episode(tiny_scene, episode, search="lmcut", domain=domain)
    assert result.status == PlanStatus.SOLVED, result.reason
    assert result.cost_steps == KNOWN_OPTIMAL[episode_id]
    assert _validate(domain, tiny_scene, episode, result) == result.cost_steps
    outcome, schedule = _replay(tiny_scene, episode, result)
    assert outcome.metrics.success
    assert schedule.makespan <= result.cost_steps


@pytest.mark.parametrize("search", ["lama-first", "wastar"])
@pytest.mark.parametrize("episode_id", SOLVABLE)
def test_satisficing_plans_are_valid_and_succeed_in_the_simulator(
    episode_id: str,
    search: str,
    tiny_scene: Scene,
    catalogue: dict[str, Episode],
    domain: DomainModel,
) -> None:
    episode = catalogue[episode_id]
    result = solve_episode(tiny_scene, episode, search=search, domain=domain)
    assert result.status == PlanStatus.SOLVED, result.reason
    assert result.planner == f"fast-downward/{search}"
    assert _validate(domain, tiny_scene, episode, result) == result.cost_steps
    outcome, schedule = _replay(tiny_scene, episode, result)
    assert outcome.metrics.success and outcome.metrics.percent_complete == 1.0
    # Waits come in 600-step blocks, so the replay may take longer, never shorter.
    assert outcome.metrics.sim_steps >= schedule.makespan


def test_the_human_only_skills_are_done_by_the_human(
    tiny_scene: Scene, catalogue: dict[str, Episode], domain: DomainModel
) -> None:
    for episode_id in ("cat_clean_at_sink", "cat_fill_then_pour", "cat_temporal"):
        result = solve_episode(tiny_scene, catalogue[episode_id], domain=domain)
        state_steps = [s for s in result.plan if s.kind.effect == "state"]
        assert state_steps and all(s.agent == "agent_1" for s in state_steps)
    pour = solve_episode(tiny_scene, catalogue["cat_fill_then_pour"], search="lmcut", domain=domain)
    assert [s.name for s in pour.plan][-1] == "pour"


@pytest.mark.parametrize("episode_id", UNSOLVABLE)
def test_unsolvable_episodes_are_reported_unsolvable_not_errors(
    episode_id: str, tiny_scene: Scene, catalogue: dict[str, Episode], domain: DomainModel
) -> None:
    result = solve_episode(tiny_scene, catalogue[episode_id], domain=domain)
    assert result.status == PlanStatus.UNSOLVABLE, result.reason
    assert result.plan == () and result.cost_steps is None and result.reason


def test_pyperplan_fallback_solves_and_its_plans_succeed(
    tiny_scene: Scene, catalogue: dict[str, Episode], domain: DomainModel
) -> None:
    for episode_id in ("cat_move", "cat_closed_cabinet", "cat_temporal"):
        episode = catalogue[episode_id]
        result = solve_episode(tiny_scene, episode, planner="pyperplan", domain=domain)
        assert result.status == PlanStatus.SOLVED, result.reason
        assert result.cost_steps is not None
        # pyperplan ignores action costs: never cheaper than the optimum.
        assert result.cost_steps >= KNOWN_OPTIMAL[episode_id]
        outcome, _ = _replay(tiny_scene, episode, result)
        assert outcome.metrics.success


def test_the_cost_aware_search_beats_lama_first_and_hands_over_when_capped(
    tiny_scene: Scene,
    catalogue: dict[str, Episode],
    domain: DomainModel,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from cpartnr.planning import planners

    episode = catalogue["cat_move"]
    lama = solve_episode(tiny_scene, episode, domain=domain)
    wastar = solve_episode(tiny_scene, episode, search="wastar", domain=domain)
    # lama-first is blind to costs: it sends the human, 114 steps more.
    assert (lama.cost_steps, wastar.cost_steps) == (295, KNOWN_OPTIMAL["cat_move"])
    monkeypatch.setitem(planners.CHAINS, "wastar", (("wastar", 1e-9), ("lama-first", None)))
    handed_over = solve_episode(tiny_scene, episode, search="wastar", domain=domain)
    assert handed_over.status == PlanStatus.SOLVED and handed_over.plan == lama.plan
