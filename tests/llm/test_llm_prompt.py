"""Prompt rendering: golden files, roles, tools per agent and condition, overrides, the budget."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from cpartnr.agents.llm.prompt import Budget, Cut, PromptSet, Turn, plan_cut
from cpartnr.errors import InputFileError
from cpartnr.io import load_json_model
from cpartnr.protocol.agent import HUMAN, ROBOT, EpisodeView
from cpartnr.scene.geometry import Geometry
from cpartnr.scene.models import Scene
from cpartnr.scene.worldgraph import ObjectBelief, WorldGraph
from cpartnr.sim.config import CONDITIONS
from cpartnr.sim.tools import tool_specs
from cpartnr.tasks.models import load_episodes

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
    return [
        Turn(
            "Thought: The cup may be in the kitchen.\nExplore[kitchen_1]",
            "Successful execution!",
            world().to_text(),
        ),
        Turn(
            "Thought: Tell the partner.\nSendMessageTool[I found the cup [on the counter]]",
            'Message sent. Delivery status unknown.\nMessage from Agent_1: "ok, bring it"',
            world().to_text(),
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


def test_the_system_text_is_one_for_every_condition_and_agent() -> None:
    prompts = PromptSet.load()
    systems = {
        prompts.chat(prompts.opening(view(a, c), "react", "w", ""), [])[0]["content"]
        for a in (ROBOT, HUMAN)
        for c in CONDITIONS
    }
    assert systems == {prompts.texts["system"]}


def test_agents_differ_in_role_and_tools_only() -> None:
    prompts = PromptSet.load()
    robot = prompts.opening(view(ROBOT), "react", "W", "")
    human = prompts.opening(view(HUMAN), "react", "W", "")
    assert "You are the robot." in robot and "You are the human." in human
    assert "- Clean[" in human and "- Clean[" not in robot
    assert "- SendMessageTool[" in robot and "- SendMessageTool[" in human
    quiet = prompts.opening(view(ROBOT, "no_message"), "react", "W", "")
    assert "SendMessageTool" not in quiet


def test_tools_are_sorted_with_done_last() -> None:
    lines = PromptSet.load().tool_lines(view(HUMAN)).splitlines()
    names = [line[2:].split("[", 1)[0] for line in lines]
    assert names[-1] == "Done" and names[:-1] == sorted(names[:-1])
    assert all(line.startswith("- ") and ": " in line for line in lines)


def test_the_constrained_format_mentions_the_message_field_only_with_a_channel() -> None:
    prompts = PromptSet.load()
    assert '"message"' in prompts.format_text(view(ROBOT, "causal"), "constrained")
    assert '"message"' not in prompts.format_text(view(ROBOT, "no_message"), "constrained")


def test_a_first_observation_follows_the_task() -> None:
    prompts = PromptSet.load()
    text = prompts.opening(view(), "react", "W", 'Message from Agent_1: "hi"')
    assert text.endswith('\n\nMessage from Agent_1: "hi"')


def test_a_prompts_folder_overrides_file_by_file(tmp_path: Path) -> None:
    (tmp_path / "system.txt").write_text("Be brief. Cost: $$5\n", encoding="utf-8")
    (tmp_path / "llm.toml").write_text(
        '[tools]\nWait = "Wait[]: rest."\n[texts]\nconstrained_parse_error = "bad"\n'
        'history_omitted = "($count gone)"\nmessage_choice = "Say[<m>]"\nreact_cue = "T:"\n',
        encoding="utf-8",
    )
    prompts = PromptSet.load(tmp_path)
    messages = prompts.chat(prompts.opening(view(), "react", "W", ""), [])
    assert messages[0]["content"] == "Be brief. Cost: $$5"
    assert "- Wait[]: rest." in messages[1]["content"]
    assert prompts.texts["task"] == PromptSet.load().texts["task"]


def test_a_bad_placeholder_names_the_file(tmp_path: Path) -> None:
    (tmp_path / "task.txt").write_text("$role $nonsense\n", encoding="utf-8")
    prompts = PromptSet.load(tmp_path)
    with pytest.raises(InputFileError, match=r"task\.txt: bad placeholder 'nonsense'"):
        prompts.opening(view(), "react", "W", "")


def test_bad_prompt_folders_and_tables_are_one_line_errors(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match="does not exist"):
        PromptSet.load(tmp_path / "missing")
    (tmp_path / "llm.toml").write_text("[texts\n", encoding="utf-8")
    with pytest.raises(InputFileError, match="not valid TOML"):
        PromptSet.load(tmp_path)
    (tmp_path / "llm.toml").write_text("[texts]\nhistory_omitted = 3\n", encoding="utf-8")
    with pytest.raises(InputFileError, match="texts: must be a table of strings"):
        PromptSet.load(tmp_path)
    (tmp_path / "llm.toml").write_text('[texts]\nhistory_omitted = "x"\n', encoding="utf-8")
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

    budget = Budget(2_000 + len(opening) + 800)
    cut = plan_cut(prompts, opening, history, Cut(), budget, len)
    tight = prompts.chat(opening, history, cut)
    # The latest turn alone is above the low-water mark: everything older goes.
    assert sum(len(m["content"]) for m in tight) <= budget.limit
    kept = (len(tight) - 2) // 2
    assert 1 <= kept < 10 and cut.dropped == 10 - kept
    assert tight[1]["content"].endswith(
        f"(The {10 - kept} earliest steps are left out here to fit the context.)"
    )
    assert tight[-1]["content"].startswith("result 9") and big_world in tight[-1]["content"]
    assert [m["role"] for m in tight[2:]] == ["assistant", "user"] * ((len(tight) - 2) // 2)
    assert tight[0]["content"] == prompts.texts["system"] and tight[1]["content"].startswith(
        opening
    )

    raw = prompts.completion(opening, history, roomy_cut, mode="react")
    assert raw.count(big_world) == 1 and raw.endswith("Thought:")
    assert not prompts.completion(opening, history, mode="constrained").endswith("Thought:")
