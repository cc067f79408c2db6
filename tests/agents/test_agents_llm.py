"""The LLM agent against a mock OpenAI-compatible server: prompts, parsing, accounting, episodes."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx
import pytest

from cpartnr.agents import registry
from cpartnr.agents.llm.agent import LLMAgent, make_llm_agent
from cpartnr.errors import LLMError
from cpartnr.io import load_json_model
from cpartnr.llm.client import LLMClient
from cpartnr.llm.options import LLMOptions
from cpartnr.protocol.actions import SYNTAX_ERROR
from cpartnr.protocol.agent import HUMAN, ROBOT, Agent, EpisodeView, Observation
from cpartnr.scene.geometry import Geometry
from cpartnr.scene.models import Scene
from cpartnr.scene.worldgraph import WorldGraph
from cpartnr.sim.config import SimConfig
from cpartnr.sim.engine import run_episode
from cpartnr.sim.tools import tool_specs
from cpartnr.tasks.models import Episode, load_episodes

DATA = Path(__file__).resolve().parents[1] / "data"
Reply = Callable[[dict[str, Any]], str]


def scene() -> Scene:
    return load_json_model(Scene, DATA / "tiny_scene.json")


def episode(episode_id: str = "tiny_move") -> Episode:
    return next(
        e for e in load_episodes(DATA / "tiny_episodes.jsonl") if e.episode_id == episode_id
    )


def view(agent_id: str = ROBOT, condition: str = "opaque") -> EpisodeView:
    s, e = scene(), episode()
    return EpisodeView(
        e.episode_id,
        agent_id,
        e.instruction,
        e.evaluation,
        tool_specs(agent_id, condition),
        condition,
        s,
        Geometry(s),
    )


def obs(text: str = "", step: int = 0, agent_id: str = ROBOT) -> Observation:
    world = WorldGraph.from_scene(scene(), agent_id)
    return Observation(agent_id, step, text, (), text, world, position_room="kitchen_1")


class Server:
    """A mock server that answers with ``reply(body)`` and keeps every body."""

    def __init__(self, reply: Reply) -> None:
        self.reply = reply
        self.bodies: list[dict[str, Any]] = []

    def __call__(self, request: httpx.Request) -> httpx.Response:
        body = json.loads(request.content)
        self.bodies.append(body)
        text = self.reply(body)
        usage = {"prompt_tokens": 100, "completion_tokens": 10}
        if "prompt" in body:
            return httpx.Response(200, json={"choices": [{"text": text}], "usage": usage})
        return httpx.Response(
            200, json={"choices": [{"message": {"content": text}}], "usage": usage}
        )


def agent_for(reply: Reply, agent_id: str = ROBOT, **opts: Any) -> tuple[LLMAgent, Server]:
    server = Server(reply)
    options = LLMOptions(model="m", **opts)
    client = LLMClient(options, transport=httpx.MockTransport(server))
    return make_llm_agent(agent_id, client=client, options=options), server


async def test_a_react_answer_becomes_the_action_and_the_history_grows() -> None:
    agent, server = agent_for(lambda body: "Thought: look around\nExplore[kitchen_1]\nAssigned!")
    agent.reset(view())
    first = await agent.act(obs())
    assert (first.tool, first.args, first.thought) == ("Explore", ("kitchen_1",), "look around")
    await agent.act(obs("Successful execution!", 40))
    roles = [m["role"] for m in server.bodies[1]["messages"]]
    assert roles == ["system", "user", "assistant", "user"]
    assert server.bodies[1]["messages"][2]["content"] == (
        "Thought: look around\nExplore[kitchen_1]\nAssigned!"
    )
    assert server.bodies[1]["messages"][3]["content"].startswith("Result: Successful execution!\n")
    assert server.bodies[0]["stop"] == ["Assigned!"] and "response_format" not in server.bodies[0]
    assert isinstance(agent, Agent) and agent.kind == "llm:m"


async def test_usage_counts_calls_tokens_and_parse_errors() -> None:
    answers = iter(["no brackets here", "Thought: ok\nWait[]", ""])
    agent, _ = agent_for(lambda body: next(answers))
    agent.reset(view())
    actions = [await agent.act(obs(step=i)) for i in range(3)]
    assert [a.error for a in actions] == [SYNTAX_ERROR, None, SYNTAX_ERROR]
    usage = agent.usage()
    assert (usage.calls, usage.prompt_tokens, usage.completion_tokens) == (3, 300, 30)
    assert (usage.parse_errors, usage.cache_hits) == (2, 0)
    agent.reset(view())
    assert agent.usage().calls == 0


async def test_drain_calls_gives_each_call_once() -> None:
    agent, _ = agent_for(lambda body: "Thought: t\nWait[]")
    agent.reset(view())
    await agent.act(obs(step=7))
    calls = agent.drain_calls()
    assert len(calls) == 1 and agent.drain_calls() == []
    call = calls[0]
    assert (call.agent_id, call.step, call.model, call.action) == (ROBOT, 7, "m", "Wait[]")
    assert isinstance(call.prompt, list) and call.prompt[0]["role"] == "system"
    assert call.output == "Thought: t\nWait[]" and call.parse_error is None
    assert (call.prompt_tokens, call.completion_tokens, call.cached) == (100, 10, False)


async def test_constrained_requests_carry_the_enum_and_messages_map_to_the_tool() -> None:
    def reply(body: dict[str, Any]) -> str:
        enum = body["response_format"]["json_schema"]["schema"]["properties"]["action"]["enum"]
        assert "Explore[kitchen_1]" in enum and "SendMessageTool[<message>]" in enum
        return json.dumps(
            {"thought": "tell", "action": "SendMessageTool[<message>]", "message": "cup [here]"}
        )

    agent, server = agent_for(reply, action_mode="constrained")
    agent.reset(view())
    action = await agent.act(obs())
    assert (action.tool, action.args, action.thought) == (
        "SendMessageTool",
        ("cup [here]",),
        "tell",
    )
    assert "stop" not in server.bodies[0]
    # A server not known to want llama.cpp's dialect gets OpenAI's (vLLM honours it).
    assert server.bodies[0]["response_format"]["type"] == "json_schema"
    assert agent.options.resolved_schema_format == "json_schema"
    assert LLMOptions(local=True).resolved_schema_format == "json_object"
    assert LLMOptions(local=True, schema_format="json_schema").resolved_schema_format == (
        "json_schema"
    )


async def test_a_constrained_answer_that_is_not_json_is_a_parse_error() -> None:
    agent, _ = agent_for(lambda body: '{"thought": "cut sho', action_mode="constrained")
    agent.reset(view())
    action = await agent.act(obs())
    assert action.error is not None and "JSON" in action.error
    assert agent.usage().parse_errors == 1


async def test_the_completions_endpoint_sends_one_growing_prompt() -> None:
    answer = "Thought: go\nNavigate[hallway_1]"
    agent, server = agent_for(lambda body: answer, endpoint="completions")
    agent.reset(view())
    action = await agent.act(obs())
    await agent.act(obs("Successful execution!", 30))
    assert action.tool == "Navigate" and action.thought == "go"
    first, second = server.bodies[0]["prompt"], server.bodies[1]["prompt"]
    assert second.startswith(first)  # no cue by default (docs/semantics.md)
    assert f"\n{answer}\nAssigned!\n\nResult: Successful execution!" in second


async def test_a_server_that_never_answers_raises_llm_error_from_act() -> None:
    def refuse(request: httpx.Request) -> httpx.Response:
        raise httpx.ConnectError("refused", request=request)

    options = LLMOptions(model="m", max_retries=1, backoff_s=0.0)
    client = LLMClient(options, transport=httpx.MockTransport(refuse))
    agent = make_llm_agent(ROBOT, client=client, options=options)
    agent.reset(view())
    with pytest.raises(LLMError, match="no answer after 2 attempts"):
        await agent.act(obs())


def test_the_registry_makes_llm_agents() -> None:
    options = LLMOptions(model="big-model")
    agent = registry.make("llm", HUMAN, client=LLMClient(options), options=options)
    assert isinstance(agent, LLMAgent) and agent.kind == "llm:big-model" and agent.agent_id == HUMAN


ROBOT_PLAN = [
    "Navigate[counter_0]",
    "Pick[cup_0]",
    "SendMessageTool[I have the cup [on my way]]",
    "Navigate[table_5]",
    "Place[cup_0, on, table_5, None, None]",
    "Done[]",
]


def planned(body: dict[str, Any]) -> str:
    """Robot: the plan, one call per turn; human: Done at once."""
    messages = body["messages"]
    if "You are the human." in messages[1]["content"]:
        return "Thought: the robot does it\nDone[]"
    turn = sum(m["role"] == "assistant" for m in messages)
    return f"Thought: step {turn}\n{ROBOT_PLAN[min(turn, len(ROBOT_PLAN) - 1)]}"


async def test_two_llm_agents_play_an_episode_to_success_in_the_engine() -> None:
    server = Server(planned)
    options = LLMOptions(model="m")
    async with LLMClient(options, transport=httpx.MockTransport(server)) as client:
        agents = {a: make_llm_agent(a, client=client, options=options) for a in (ROBOT, HUMAN)}
        outcome = await run_episode(scene(), episode(), agents, SimConfig(condition="causal"))
    assert outcome.error is None and outcome.metrics.success
    assert [r.action for r in outcome.actions if r.agent == ROBOT] == ROBOT_PLAN
    assert outcome.messages[0].text == "I have the cup [on my way]"
    assert agents[ROBOT].usage().calls == outcome.metrics.planning_cycles[ROBOT] == len(ROBOT_PLAN)


async def test_an_episode_whose_server_fails_ends_with_an_error() -> None:
    def broken(request: httpx.Request) -> httpx.Response:
        return httpx.Response(503)

    options = LLMOptions(model="m", max_retries=2, backoff_s=0.0)
    async with LLMClient(options, transport=httpx.MockTransport(broken)) as client:
        agents = {ROBOT: make_llm_agent(ROBOT, client=client, options=options)}
        outcome = await run_episode(scene(), episode(), agents, SimConfig())
    assert outcome.error is not None and "HTTP 503" in outcome.error
    assert not outcome.metrics.success


async def test_the_replanning_threshold_stops_an_llm_agent() -> None:
    server = Server(lambda body: "Thought: hmm\nWait[]")
    options = LLMOptions(model="m")
    async with LLMClient(options, transport=httpx.MockTransport(server)) as client:
        agents = {ROBOT: make_llm_agent(ROBOT, client=client, options=options)}
        outcome = await run_episode(scene(), episode(), agents, SimConfig(max_planning_cycles=4))
    # As the original counts: threshold + 1 calls, the last output discarded.
    assert outcome.metrics.planning_cycles[ROBOT] == 5 == agents[ROBOT].usage().calls


async def test_every_call_is_in_the_event_log_with_prompt_output_and_tokens() -> None:
    server = Server(planned)
    options = LLMOptions(model="m")
    async with LLMClient(options, transport=httpx.MockTransport(server)) as client:
        agents = {a: make_llm_agent(a, client=client, options=options) for a in (ROBOT, HUMAN)}
        outcome = await run_episode(scene(), episode(), agents, SimConfig(condition="causal"))
    calls = [e for e in outcome.events if e.kind == "llm_call"]
    cycles = outcome.metrics.planning_cycles
    assert len(calls) == cycles[ROBOT] + cycles[HUMAN]
    robot = [e for e in calls if e.agent == ROBOT]
    assert [e.output.splitlines()[-1] for e in robot] == ROBOT_PLAN
    assert all(e.prompt_tokens > 0 and isinstance(e.prompt, list) for e in calls)
    started = [e.step for e in outcome.events if e.kind == "action_started" and e.agent == ROBOT]
    assert [e.step for e in robot] == started  # each call is logged at its decision's step
    assert '"cached"' not in outcome.events.to_jsonl()
