"""The PettingZoo and Gymnasium environments: their APIs' own checks, and their promises."""

from __future__ import annotations

import asyncio
import threading
import warnings

import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import api_test

from cpartnr.env import env, single_agent_env
from cpartnr.errors import CpartnrError
from cpartnr.protocol.actions import SYNTAX_ERROR, Action
from cpartnr.protocol.agent import AgentUsage


def test_pettingzoo_api_test() -> None:
    aec = env(episode_id="val_0003")
    try:
        api_test(aec, num_cycles=200)
    finally:
        aec.close()


def test_gymnasium_check_env() -> None:
    single = single_agent_env(role="robot", partner="scripted", episode_id="val_0003")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # Text spaces and the missing spec only warn
            check_env(single)
    finally:
        single.close()


def test_a_bad_action_is_a_parse_error_observation() -> None:
    aec = env(episode_id="val_0003")
    aec.reset()
    first = aec.agent_selection
    aec.step("no brackets at all")
    assert aec.agent_selection != first  # agent_1 decides at step 0 too
    aec.step("Wait[]")
    assert aec.agent_selection == first
    obs, _, terminated, _, info = aec.last()
    assert info["result"] == SYNTAX_ERROR and obs.startswith(f"Result: {SYNTAX_ERROR}")
    assert info["failure"] == "syntax_error"
    assert info["last_success"] is False and not terminated
    aec.close()


def test_reset_with_a_seed_replays_the_episode() -> None:
    def trace(seed: int) -> list[tuple[str, str, float]]:
        aec = env(episode_id="val_0007", condition="binary", loss_probability=0.5)
        aec.reset(seed=seed)
        seen = []
        for agent in aec.agent_iter(60):
            obs, reward, terminated, truncated, info = aec.last()
            seen.append((agent, obs, reward))
            choices = info["valid_actions"]
            aec.step(None if terminated or truncated else choices[min(5, len(choices) - 1)])
        aec.close()
        return seen

    assert trace(3) == trace(3)


def test_the_structured_view_and_the_valid_actions() -> None:
    aec = env(episode_id="val_0003", condition="no_message")
    aec.reset()
    _, _, _, _, info = aec.last()
    assert info["step"] == 0 and info["last_action"] is None and info["failure"] is None
    assert "SendMessageTool[<message>]" not in info["valid_actions"]
    assert "Done[]" in info["valid_actions"]
    assert info["world"] is info["observation"].world
    assert aec.episode_view(aec.agent_selection).condition == "no_message"
    aec.close()


def test_render_shows_the_steps_events() -> None:
    aec = env(episode_id="val_0003", render_mode="ansi")
    aec.reset()
    aec.step("Wait[]")
    text = aec.render()
    assert text is not None and "agent_0: Wait[]" in text and "agent_1 observes" in text
    aec.close()


def test_a_bad_option_is_one_sentence() -> None:
    with pytest.raises(CpartnrError, match="--view-radius"):
        env(episode_id="val_0003", view_radius=-1)
    with pytest.raises(CpartnrError, match="no episode"):
        env(episode_id="val_9999")


def test_no_thread_and_no_loop_of_its_own() -> None:
    before = threading.active_count()
    aec = env(episode_id="val_0003")
    aec.reset()
    for _ in range(5):
        aec.step("Wait[]")
    assert threading.active_count() == before
    assert aec.session.sim is not None and aec.session._loop is None  # scripted: no loop
    aec.close()
    aec.close()
    assert aec.session.sim is None


async def test_the_env_works_inside_a_running_loop() -> None:
    single = single_agent_env(role="human", partner="scripted", episode_id="val_0003")
    obs, _ = single.reset()
    assert "You are the task giver." in obs
    total = 0.0
    for _ in range(400):
        obs, reward, terminated, truncated, _ = single.step("Done[]")
        total += float(reward)
        await asyncio.sleep(0)
        if terminated or truncated:
            break
    assert terminated
    assert single.outcome is not None
    assert total == pytest.approx(single.outcome.metrics.percent_complete)
    single.close()


async def test_an_awaiting_partner_inside_a_running_loop_is_one_sentence() -> None:
    class Slow:
        kind = "slow"

        def reset(self, view: object) -> None:
            pass

        async def act(self, observation: object) -> Action:
            await asyncio.sleep(0)
            return Action.call("Wait")

        def usage(self) -> AgentUsage:
            return AgentUsage()

    single = single_agent_env(role="robot", partner=Slow(), episode_id="val_0003")
    with pytest.raises(CpartnrError, match="cannot answer inside a running event loop"):
        single.reset()
        for _ in range(5):
            single.step("Wait[]")
    single.close()


def test_an_awaiting_partner_runs_on_a_private_loop_without_a_running_one() -> None:
    class Slow:
        kind = "slow"

        def reset(self, view: object) -> None:
            pass

        async def act(self, observation: object) -> Action:
            await asyncio.sleep(0)
            return Action.call("Done")

        def usage(self) -> AgentUsage:
            return AgentUsage()

    single = single_agent_env(role="robot", partner=Slow(), episode_id="val_0003")
    single.reset()
    _, _, terminated, _, info = single.step("Done[]")
    assert terminated and info["planning_cycles"]["agent_1"] == 1
    single.close()


def test_the_partner_can_be_nobody() -> None:
    single = single_agent_env(role="robot", partner=None, episode_id="val_0003")
    single.reset()
    _, reward, terminated, _, info = single.step("Done[]")
    assert terminated and info["success"] is False and reward == 0.0
    single.close()
