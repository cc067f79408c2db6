"""Prompt rendering: golden files, the original's layout, roles, tools, overrides, the budget."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import httpx
import pytest

from cpartnr.agents.llm.agent import LLMAgent
from cpartnr.agents.llm.prompt import Budget, Cut, PromptSet, Turn, objects_text, plan_cut
from cpartnr.errors import InputFileError
from cpartnr.io import load_json_model
from cpartnr.llm.client import LLMClient
from cpartnr.llm.options import LLMOptions
from cpartnr.paths import prompts_dir
from cpartnr.protocol.agent import HUMAN, ROBOT, EpisodeView, Observation
from cpartnr.scene.geometry import Geometry
from cpartnr.scene.models import Scene
from cpartnr.scene.worldgraph import ObjectBelief, WorldGraph
from cpartnr.sim.config import CONDITIONS
from cpartnr.sim.tools import tool_specs
from cpartnr.tasks.models import load_episodes
from tests.agents.test_agents_llm import Server, obs

DATA = Path(__file__).resolve().parents[1] / "data"
GOLDEN = Path(__file__).resolve().parent / "golden"
# Set CPARTNR_UPDATE_GOLDEN=1 to rewrite the golden files after a deliberate prompt change.
UPDATE = os.environ.get("CPARTNR_UPDATE_GOLDEN") == "1"


def view(agent_id: str = ROBOT, condition: str = "opaque") -> EpisodeView:
    scene = load_json_model(Scene, DATA / "tiny_scene.json")
    episode = load_episodes(DATA / "tiny_episodes.jsonl")[0]
    return EpisodeView(
        episode_id=episode.episode_id,
        agent_id=agent_id,
        instruction=episode.instruction,
        evaluation=episode.evaluation,
        tools=tool_specs(agent_id, condition),
        condition=condition,
        scene=scene,
        geometry=Geometry(scene),
    )


def world(agent_id: str = ROBOT, *, cup: bool = True) -> WorldGraph:
    graph = WorldGraph.from_scene(view().scene, agent_id)
    if cup:
        graph.objects["cup_0"] = ObjectBelief("cup", furniture="counter_0", relation="on")
    return graph


def turns() -> list[Turn]:
    objects = objects_text(world().to_text())
    return [
        Turn(
            "Thought: The cup may be in the kitchen.\nExplore[kitchen_1]\nAssigned!",
            "Successful execution!",
            objects,
        ),
        Turn(
            "Thought: Tell the partner.\nSendMessageTool[I found the cup]\nAssigned!",
            "Message sent. Delivery status unknown.",
            objects,
            ("Message from Agent 1: ok, bring it",),
        ),
    ]


def as_text(messages: list[dict[str, str]]) -> str:
    return "".join(f"=== {m['role']} ===\n{m['content']}\n" for m in messages)


def check_golden(name: str, text: str) -> None:
    path = GOLDEN / name
    if UPDATE:
        path.write_text(text, encoding="utf-8")
    assert text == path.read_text(encoding="utf-8"), f"prompt differs from {path}"


def test_the_robots_chat_prompt_matches_its_golden_file() -> None:
    prompts = PromptSet.load()
    v = view(ROBOT, "opaque")
    opening = prompts.opening(v, "react", WorldGraph.from_scene(v.scene, ROBOT).to_text(), "")
    check_golden("robot_opaque_react.txt", as_text(prompts.chat(opening, turns())))


def test_the_humans_raw_prompt_matches_its_golden_file() -> None:
    prompts = PromptSet.load()
    v = view(HUMAN, "no_message")
    opening = prompts.opening(v, "constrained", world(HUMAN).to_text(), "")
    check_golden(
        "human_no_message_constrained.txt",
        prompts.completion(opening, turns()[:1], mode="constrained"),
    )


def test_the_system_text_is_one_per_agent_in_every_condition() -> None:
    prompts = PromptSet.load()
    for agent, role in ((ROBOT, "role_robot"), (HUMAN, "role_human")):
        systems = {
            prompts.chat(prompts.opening(view(agent, c), "react", "w", ""), [])[0]["content"]
            for c in CONDITIONS
        }
        assert systems == {prompts.fill("system", role=prompts.texts[role])}


def test_agents_differ_in_the_role_of_the_system_text_and_in_tools_only() -> None:
    """The role sits in the system part (O planner/llm_planner.py:266-273)."""
    prompts = PromptSet.load()
    robot = prompts.opening(view(ROBOT), "react", "W", "")
    human = prompts.opening(view(HUMAN), "react", "W", "")
    assert "You are the task receiver." in robot.system and "receiver" not in robot.task
    assert "You are the task giver." in human.system and "giver" not in human.task
    assert robot.system.replace(prompts.texts["role_robot"], "") == human.system.replace(
        prompts.texts["role_human"], ""
    )
    assert "- Clean: " in human.task and "- Clean: " not in robot.task
    assert "- SendMessageTool: " in robot.task and "- SendMessageTool: " in human.task
    quiet = prompts.opening(view(ROBOT, "no_message"), "react", "W", "")
    assert "SendMessageTool" not in quiet.task


def test_tools_are_name_colon_description_sorted_with_done_last() -> None:
    """O agent/agent.py:109-117 and conf/instruct/zero_shot_prompt.yaml:15-17."""
    lines = PromptSet.load().tool_lines(view(HUMAN)).splitlines()
    names = [line[2:].split(":", 1)[0] for line in lines]
    assert names[-1] == "Done" and names[:-1] == sorted(names[:-1])
    by_name = {spec.name: spec for spec in view(HUMAN).tools}
    pack = PromptSet.load()
    for name, line in zip(names, lines, strict=True):
        spec = by_name[name]
        assert line == f"- {name}: {pack.tools[name]} Usage: {spec.usage}"


def test_the_constrained_format_mentions_the_message_field_only_with_a_channel() -> None:
    prompts = PromptSet.load()
    assert '"message"' in prompts.format_text(view(ROBOT, "causal"), "constrained")
    assert '"message"' not in prompts.format_text(view(ROBOT, "no_message"), "constrained")


def test_a_first_observation_follows_the_task() -> None:
    prompts = PromptSet.load()
    text = prompts.opening(view(), "react", "W", "Message from Agent 1: hi").task
    assert text.endswith("\n\nMessage from Agent 1: hi")


def test_a_prompts_folder_overrides_file_by_file(tmp_path: Path) -> None:
    (tmp_path / "system.txt").write_text("Be brief. Cost: $$5\n", encoding="utf-8")
    (tmp_path / "pack.toml").write_text(
        'name = "mine"\n[tools]\nWait = "rest."\n[texts]\nconstrained_parse_error = "bad"\n'
        'history_omitted = "($count gone)"\nmessage_choice = "Say[<m>]"\nreact_cue = "T:"\n'
        'tool_line = "* $usage: $description"\n',
        encoding="utf-8",
    )
    prompts = PromptSet.load(tmp_path)
    messages = prompts.chat(prompts.opening(view(), "react", "W", ""), [])
    assert messages[0]["content"] == "Be brief. Cost: $5"
    assert "* Wait[]: rest.\n" in messages[1]["content"]
    assert prompts.texts["task"] == PromptSet.load().texts["task"]
    assert prompts.name == "mine" and prompts.sha256 != PromptSet.load().sha256
    (tmp_path / "pack.toml").unlink()
    assert PromptSet.load(tmp_path).name == f"cpartnr~{tmp_path.name}"


def test_a_bad_placeholder_names_the_file(tmp_path: Path) -> None:
    (tmp_path / "task.txt").write_text("$instruction $nonsense\n", encoding="utf-8")
    prompts = PromptSet.load(tmp_path)
    with pytest.raises(InputFileError, match=r"task\.txt: bad placeholder 'nonsense'"):
        prompts.opening(view(), "react", "W", "")


def test_bad_prompt_folders_and_tables_are_one_line_errors(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match="does not exist"):
        PromptSet.load(tmp_path / "missing")
    (tmp_path / "pack.toml").write_text("[texts\n", encoding="utf-8")
    with pytest.raises(InputFileError, match="not valid TOML"):
        PromptSet.load(tmp_path)
    (tmp_path / "pack.toml").write_text(
        'name = "x"\n[texts]\nhistory_omitted = 3\n', encoding="utf-8"
    )
    with pytest.raises(InputFileError, match=r"texts\.history_omitted: Input should be"):
        PromptSet.load(tmp_path)
    (tmp_path / "pack.toml").write_text(
        'name = "x"\n[texts]\nhistory_omitted = "x"\n', encoding="utf-8"
    )
    with pytest.raises(InputFileError, match=r"texts\.constrained_parse_error: is missing"):
        PromptSet.load(tmp_path)


def test_a_cut_drops_old_worlds_first_then_the_oldest_turns() -> None:
    prompts = PromptSet.load()
    big_world = "Furniture:\n" + "x" * 2_000
    history = [Turn(f"Thought: {i}\nWait[]", f"result {i}", big_world) for i in range(10)]
    opening = prompts.opening(view(), "react", "W", "")
    full = prompts.chat(opening, history)
    assert sum(big_world in m["content"] for m in full) == 10
    assert plan_cut(prompts, opening, history, Cut(), Budget(10**6), len) == Cut()

    roomy_cut = plan_cut(prompts, opening, history, Cut(), Budget(9_000), len)
    assert roomy_cut == Cut(0, 9)
    roomy = prompts.chat(opening, history, roomy_cut)
    assert sum(big_world in m["content"] for m in roomy) == 1
    assert big_world in roomy[-1]["content"] and len(roomy) == len(full)

    budget = Budget(2_000 + len(opening.system + opening.task) + 800)
    cut = plan_cut(prompts, opening, history, Cut(), budget, len)
    tight = prompts.chat(opening, history, cut)
    # The latest turn alone is above the low-water mark: everything older goes.
    assert sum(len(m["content"]) for m in tight) <= budget.limit
    kept = (len(tight) - 2) // 2
    assert 1 <= kept < 10 and cut.dropped == 10 - kept
    assert tight[1]["content"].endswith(
        f"(The {10 - kept} earliest steps are left out here to fit the context.)"
    )
    assert tight[-1]["content"].startswith("Result: result 9")
    assert big_world in tight[-1]["content"]
    assert [m["role"] for m in tight[2:]] == ["assistant", "user"] * ((len(tight) - 2) // 2)
    assert tight[0]["content"] == opening.system
    assert tight[1]["content"].startswith(opening.task)

    raw = prompts.completion(opening, history, roomy_cut, mode="react")
    assert raw.count(big_world) == 1 and raw.endswith(big_world)


def seen(text: str = "Successful execution!", messages: tuple[str, ...] = ()) -> Observation:
    """An observation of the robot, who has seen the cup."""
    return Observation(ROBOT, 5, text, messages, "\n".join((text, *messages)), world())


def test_the_observation_turn_is_result_objects_then_messages() -> None:
    """O planner/zero_shot_react_message.py:121-144 (messages after the objects)."""
    prompts = PromptSet.load()
    quiet = prompts.turn("a", seen())
    assert prompts.observation(quiet) == (
        "Result: Successful execution!\nObjects: cup_0: counter_0 in kitchen_1"
    )
    lines = ("Message from Agent 1: hi", "Message from Agent 1: go")
    told = prompts.turn("a", seen(messages=lines))
    assert prompts.observation(told) == (
        "Result: Successful execution!\nObjects: cup_0: counter_0 in kitchen_1\n"
        "Message from Agent 1: hi\nMessage from Agent 1: go"
    )
    assert prompts.observation(told, with_objects=False) == (
        "Result: Successful execution!\nMessage from Agent 1: hi\nMessage from Agent 1: go"
    )
    nothing = Observation(ROBOT, 0, "x", (), "x", WorldGraph.from_scene(view().scene, ROBOT))
    assert prompts.observation(prompts.turn("a", nothing)).endswith("Objects: No objects found yet")


def test_a_woken_agent_reads_the_wake_up_text_and_the_messages() -> None:
    """O planner/zero_shot_react_message.py:62-74: no Result or Objects."""
    prompts = PromptSet.load()
    text = "Received a message. Waking up from Done state."
    woken = Observation(ROBOT, 9, text, ("Message from Agent 1: hi",), "", world(), woken=True)
    assert prompts.observation(prompts.turn("Done[]\nAssigned!", woken)) == (
        f"{text}\nMessage from Agent 1: hi"
    )


def test_answers_keep_the_stop_marker_and_end_at_done() -> None:
    """O llm_planner.py:651-653 (``<answer>\\nAssigned!``) and :399-424 (cut after Done[])."""
    prompts = PromptSet.load()
    assert prompts.answer_text("Thought: go\nWait[]  \n", "react", False) == (
        "Thought: go\nWait[]\nAssigned!"
    )
    assert prompts.answer_text("Thought: x\nWait[]\nAssigned! more", "react", False) == (
        "Thought: x\nWait[]\nAssigned!"
    )
    done = "Thought: all Done[] here\nWait[]"
    assert prompts.answer_text(done, "react", False) == "Thought: all Done[]\nAssigned!"
    assert prompts.answer_text(done, "react", False, lenient=True) == f"{done}\nAssigned!"
    assert prompts.answer_text(' {"action": "Wait[]"} ', "constrained", False) == (
        '{"action": "Wait[]"}'
    )


def agent_with(reply: str, tmp: Path | None = None, **opts: Any) -> tuple[LLMAgent, Server]:
    server = Server(lambda body: reply)
    options = LLMOptions(model="m", prompts_dir=tmp, **opts)
    agent = LLMAgent(ROBOT, client=LLMClient(options, transport=httpx.MockTransport(server)))
    agent.reset(view())
    return agent, server


async def test_the_chat_holds_the_world_once_then_objects_and_answers_with_assigned() -> None:
    agent, server = agent_with("Thought: look\nExplore[kitchen_1]")
    await agent.act(obs())
    await agent.act(seen())
    first, second = server.bodies[0]["messages"], server.bodies[1]["messages"]
    full_world = WorldGraph.from_scene(view().scene, ROBOT).to_text()
    assert first[1]["content"].startswith("Task: ") and full_world in first[1]["content"]
    assert "Furniture:" in full_world and second[:2] == first
    assert second[2] == {
        "role": "assistant",
        "content": "Thought: look\nExplore[kitchen_1]\nAssigned!",
    }
    assert second[3]["content"] == (
        "Result: Successful execution!\nObjects: cup_0: counter_0 in kitchen_1"
    )
    assert not any(m["content"].endswith("Thought:") for m in second)  # no cue by default


async def test_the_react_cue_is_an_option_and_prompts_stay_append_only(tmp_path: Path) -> None:
    """``react_cue = "Thought:"``: the base planner's cot cue (O llm_planner.py:535-543)."""
    table = (prompts_dir() / "pack.toml").read_text(encoding="utf-8")
    (tmp_path / "pack.toml").write_text(
        table.replace('react_cue = ""', 'react_cue = "Thought:"'), encoding="utf-8"
    )
    agent, server = agent_with(" go\nWait[]", tmp_path, endpoint="completions")
    for step in range(3):
        await agent.act(seen(f"done {step}") if step else obs())
    prompts = [body["prompt"] for body in server.bodies]
    assert not prompts[0].endswith("Thought:")  # the first call has no observation
    assert prompts[1].endswith("Result: done 1\nObjects: cup_0: counter_0 in kitchen_1\nThought:")
    assert prompts[2].startswith(prompts[1]) and prompts[1].startswith(prompts[0])
    assert "\nThought: go\nWait[]\nAssigned!\n" in prompts[2]
    chat, chat_server = agent_with("Thought: go\nWait[]", tmp_path)
    await chat.act(obs())
    await chat.act(seen())
    messages = chat_server.bodies[1]["messages"]
    assert messages[-1]["content"].endswith("kitchen_1\nThought:")
    assert messages[-2]["content"] == "Thought: go\nWait[]\nAssigned!"


async def test_done_anywhere_ends_the_agent_unless_the_parser_is_lenient() -> None:
    answer = "Thought: I am not Done[] yet\nExplore[kitchen_1]"
    strict, _ = agent_with(answer)
    assert (await strict.act(obs())).tool == "Done"
    lenient, _ = agent_with(answer, lenient_parser=True)
    assert (await lenient.act(obs())).text == "Explore[kitchen_1]"
    spaced, _ = agent_with("Thought: go\nNavigate [counter_0]")
    assert (await spaced.act(obs())).tool == "Navigate "
