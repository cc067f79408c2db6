"""The conformance checks run over every registered agent kind, and catch broken agents."""

from __future__ import annotations

import itertools
import random

import pytest

from cpartnr.agents.registry import kinds, make
from cpartnr.protocol.actions import Action
from cpartnr.protocol.agent import AgentUsage, EpisodeView, Observation
from cpartnr.scene.models import Scene
from cpartnr.tasks.models import Episode
from cpartnr.testing import ConformanceError, check_agent, check_task


@pytest.fixture
def cases(tiny_scene: Scene, tiny_episodes: dict[str, Episode]) -> list[tuple[Scene, Episode]]:
    return [(tiny_scene, tiny_episodes["tiny_move"]), (tiny_scene, tiny_episodes["tiny_clean"])]


def _script(agent_id: str, scene: Scene, episode: Episode):  # type: ignore[no-untyped-def]
    lines = [
        "Navigate[counter_0]",
        "Pick[cup_0]",
        "SendMessageTool[I have the cup]",
        "Navigate[table_5]",
        "Place[cup_0, on, table_5, None, None]",
    ]
    return make("script", agent_id, actions=lines if agent_id == "agent_0" else ["Wait[]"])


def _scripted(agent_id: str, scene: Scene, episode: Episode):  # type: ignore[no-untyped-def]
    return make("scripted", agent_id)


def _oracle(agent_id: str, scene: Scene, episode: Episode):  # type: ignore[no-untyped-def]
    from cpartnr.planning import build_schedule, compile_task, solve_episode

    result = solve_episode(scene, episode)
    schedule = build_schedule(compile_task(scene, episode), result.plan)
    return make("oracle", agent_id, schedule=schedule)


def _browser(agent_id: str, scene: Scene, episode: Episode):  # type: ignore[no-untyped-def]
    # A person's page, answered by a thread over its websocket (tests/web/helpers.py), as
    # the human against the scripted robot: two pages answer one instant in either order.
    pytest.importorskip("uvicorn")
    from tests.web.helpers import bot

    if agent_id == "agent_0":
        return make("scripted", agent_id)
    return bot(make("browser", agent_id, port=0, session=f"conformance-{next(_SESSIONS)}"))


_SESSIONS = itertools.count()
MAKERS = {"script": (_script, True), "scripted": (_scripted, True), "oracle": (_oracle, False)}
MAKERS["browser"] = (_browser, True)


def test_every_registered_kind_has_a_conformance_case() -> None:
    # "llm" is checked against a real server in tests/llm; every other kind is checked here.
    assert set(kinds()) - {"llm"} == set(MAKERS)


@pytest.mark.parametrize("kind", sorted(MAKERS))
def test_registered_kind_conforms(kind: str, cases: list[tuple[Scene, Episode]]) -> None:
    maker, reusable = MAKERS[kind]
    check_agent(maker, cases, reusable=reusable)


class _ReturnsText:
    kind = "broken"

    def reset(self, view: EpisodeView) -> None:
        pass

    async def act(self, observation: Observation) -> Action:
        return "Done[]"  # type: ignore[return-value]

    def usage(self) -> AgentUsage:
        return AgentUsage()


class _Unseeded(_ReturnsText):
    """Draws from a generator it never reseeds: two runs differ."""

    rng = random.Random()

    async def act(self, observation: Observation) -> Action:
        if observation.step > 2000:
            return Action.call("Done")
        return Action.call("Navigate", self.rng.choice(["counter_0", "table_5", "bed_7"]))


class _Remembers(_ReturnsText):
    """Keeps a counter across episodes: reset forgets nothing."""

    def __init__(self) -> None:
        self.episodes = 0

    def reset(self, view: EpisodeView) -> None:
        self.episodes += 1

    async def act(self, observation: Observation) -> Action:
        if observation.step > 0 or self.episodes < 2:
            return Action.call("Done")
        return Action.call("Wait")


def test_an_agent_returning_text_is_caught(cases: list[tuple[Scene, Episode]]) -> None:
    with pytest.raises(ConformanceError, match="not an Action"):
        check_agent(lambda aid, s, e: _ReturnsText(), cases[:1], conditions=["opaque"])


def test_a_nondeterministic_agent_is_caught(cases: list[tuple[Scene, Episode]]) -> None:
    with pytest.raises(ConformanceError, match="differ"):
        check_agent(lambda aid, s, e: _Unseeded(), cases[:1], conditions=["opaque"])


def test_an_agent_whose_reset_forgets_nothing_is_caught(
    cases: list[tuple[Scene, Episode]],
) -> None:
    with pytest.raises(ConformanceError, match="reset does not forget"):
        check_agent(lambda aid, s, e: _Remembers(), cases, conditions=["opaque"])


def test_check_task_accepts_the_handmade_tasks(cases: list[tuple[Scene, Episode]]) -> None:
    for scene, episode in cases:
        check_task(scene, episode)


def test_check_task_rejects_a_task_that_holds_at_the_start(
    cases: list[tuple[Scene, Episode]],
) -> None:
    scene, episode = cases[0]
    data = episode.model_dump(mode="json")
    data["evaluation"]["propositions"][0]["args"]["receptacle_handles"] = ["counter_0"]
    with pytest.raises(ConformanceError, match=r"counter_0|start"):
        check_task(scene, Episode.model_validate(data))


def test_check_task_rejects_a_foreign_scene(cases: list[tuple[Scene, Episode]]) -> None:
    scene, episode = cases[0]
    other = scene.model_copy(update={"scene_id": "elsewhere"})
    with pytest.raises(ConformanceError, match="scene_id"):
        check_task(other, episode)
