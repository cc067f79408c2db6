"""What users of PettingZoo and Gymnasium expect: ParallelEnv, registered ids, vector envs,
an action space whose samples are well-formed calls, and the valid-action mask."""

from __future__ import annotations

import warnings

import gymnasium
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test

import cpartnr.env
from cpartnr.env import ENV_IDS, ToolCalls, parallel_env, single_agent_env, vector_env
from cpartnr.protocol.actions import parse_call
from cpartnr.protocol.agent import AGENT_IDS, HUMAN, ROBOT
from cpartnr.sim.tools import tool_specs


def test_pettingzoo_parallel_api_test() -> None:
    par = parallel_env(episode_id="val_0003")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a live agent without an observation would warn
            parallel_api_test(par, num_cycles=300)
    finally:
        par.close()


def test_the_parallel_env_answers_only_the_deciding_agents() -> None:
    par = parallel_env(episode_id="val_0003", condition="causal")
    obs, infos = par.reset(seed=1)
    assert set(obs) == set(AGENT_IDS) and all(infos[a]["deciding"] for a in AGENT_IDS)
    with pytest.raises(cpartnr.errors.CpartnrError, match="no action for agent_1"):
        par.step({ROBOT: "Wait[]"})
    steps = 0
    total = 0.0
    while par.agents:
        deciding = [a for a in par.agents if infos[a]["deciding"]]
        assert deciding, "a step always ends at somebody's decision"
        actions = {a: "Done[]" if steps > 4 else "Wait[]" for a in par.agents}
        obs, rewards, terms, truncs, infos = par.step(actions)
        total += rewards[ROBOT]
        steps += 1
    assert par.outcome is not None and all(terms.values()) and not any(truncs.values())
    assert total == pytest.approx(par.outcome.metrics.percent_complete)
    par.close()


def test_gymnasium_ids_are_registered_on_import() -> None:
    assert set(ENV_IDS.values()) <= set(gymnasium.registry)
    made = gymnasium.make("cpartnr/Robot-v0", episode_id="val_0003")
    try:
        assert made.spec is not None and made.spec.id == "cpartnr/Robot-v0"
        assert made.unwrapped.agent_id == ROBOT
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # no "not having a spec", nor any other warning
            check_env(made.unwrapped)
    finally:
        made.close()
    human = gymnasium.make("cpartnr/Human-v0", episode_id="val_0003", partner=None)
    assert human.unwrapped.agent_id == HUMAN
    human.close()


def test_a_vector_env_plays_several_episodes() -> None:
    ids = ["val_0003", "val_0007", "val_0011"]
    vec = vector_env(ids, role="robot", partner="scripted")
    try:
        obs, infos = vec.reset(seed=0)
        assert len(obs) == 3 and all(isinstance(o, str) and o for o in obs)
        ended = [False] * 3
        for _ in range(400):
            masks = infos["action_mask"]
            actions = tuple(
                vec.single_action_space.sample(mask=m) if m else "Done[]" for m in masks
            )
            obs, _, terms, truncs, infos = vec.step(actions)
            ended = [e or bool(t) or bool(u) for e, t, u in zip(ended, terms, truncs, strict=True)]
            if all(ended):
                break
        assert all(ended)
        episodes = {e.unwrapped.episode.episode_id for e in vec.envs}
        assert episodes == set(ids)
    finally:
        vec.close()


def test_a_sample_is_a_well_formed_call_of_the_agents_tools() -> None:
    single = single_agent_env(role="human", partner="scripted", episode_id="val_0003")
    _, info = single.reset(seed=0)
    space = single.action_space
    assert isinstance(space, ToolCalls)
    names = {spec.name for spec in tool_specs(HUMAN, "opaque")}
    space.seed(3)
    for _ in range(200):
        call = parse_call(space.sample())
        assert call.error is None and call.tool in names
        assert space.contains(call.text)
    masked = {space.sample(mask=info["action_mask"]) for _ in range(200)}
    assert masked and all(parse_call(m).error is None for m in masked)
    valid = set(info["valid_actions"])
    assert {m for m in masked if not m.startswith("SendMessageTool[")} <= valid
    assert any(m.startswith("SendMessageTool[") and "<message>" not in m for m in masked)
    space.seed(5)
    first = [space.sample() for _ in range(5)]
    space.seed(5)
    assert first == [space.sample() for _ in range(5)]
    single.close()
