"""What the runner hands an agent's factory: declared once, by AgentResources."""

from __future__ import annotations

import pytest

from cpartnr.agents.policy.goals import GoalCache
from cpartnr.errors import CpartnrError
from cpartnr.llm.options import LLMOptions
from cpartnr.protocol.agent import HUMAN, ROBOT
from cpartnr.runner.config import RunConfig, check_agents
from cpartnr.runner.episode import AgentResources, supplied_options


def test_the_supplied_names_are_read_from_the_resources() -> None:
    assert supplied_options("llm") == ("client", "options", "list_states")
    assert supplied_options("scripted") == ("goal_cache",)
    assert supplied_options("script") == ()
    for kind in ("llm", "scripted", "browser"):
        assert set(AgentResources().supplied(kind)) == set(supplied_options(kind))


def test_list_states_reaches_the_llm_factory_from_the_llm_options() -> None:
    client = object()  # only handed on, never called here
    listed = AgentResources(client=client, llm=LLMOptions(list_states=True))  # type: ignore[arg-type]
    assert listed.options_for("llm", ROBOT)["list_states"] is True
    plain = AgentResources(client=client, llm=LLMOptions())  # type: ignore[arg-type]
    assert plain.options_for("llm", ROBOT)["list_states"] is False
    # Without a client nothing is supplied (the factory's own defaults apply).
    assert AgentResources(llm=LLMOptions(list_states=True)).options_for("llm", ROBOT) == {}


def test_options_for_gives_the_shared_then_the_agents_own() -> None:
    cache = GoalCache()
    resources = AgentResources(goal_cache=cache, per_agent={HUMAN: {"goal_cache": None}})
    assert resources.options_for("scripted", ROBOT) == {"goal_cache": cache}
    assert resources.options_for("scripted", HUMAN) == {"goal_cache": None}
    assert resources.options_for("script", ROBOT) == {}


def test_a_user_cannot_set_what_the_runner_supplies() -> None:
    with pytest.raises(CpartnrError, match=r"^--robot-option: agent kind 'llm' has no option"):
        check_agents(RunConfig(agents="llm", robot_option=["client=1"]))
