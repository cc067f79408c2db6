"""``cpartnr prompts import-partnr``: a synthetic checkout's prompt, rendered exactly.

The expected texts are assembled here by the original's rules (O planner/llm_planner.py:
240-290 formats the instruct prompt; agent/agent.py:109-117 lists the tools sorted by
name; planner/zero_shot_react_message.py:62-74, 98-150 add wake-ups and observations;
llm_planner.py:650-655 stores the answer), from the invented texts of the checkout.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from cpartnr.agents.llm.prompt import PromptSet, Turn
from cpartnr.protocol.agent import HUMAN, ROBOT
from cpartnr.scene.worldgraph import WorldGraph
from cpartnr.tasks.dataset import load_dataset
from tests.llm import partnr_checkout as co
from tests.llm.misbehaving import Misbehaving
from tests.llm.test_llm_prompt import view
from tests.runner.helpers import invoke

EPISODE = "val_0003"


@pytest.fixture
def pack(tmp_path: Path) -> Path:
    checkout = co.write_checkout(tmp_path / "checkout")
    code, text = invoke("prompts", "import-partnr", str(checkout), "--out", str(tmp_path / "p"))
    assert code == 0, text
    assert "pack partnr-original" in text
    return tmp_path / "p"


def tool_lines(agent_id: str, condition: str) -> str:
    tools = {co.MOTOR[k] for k in (co.ROBOT_TOOLS if agent_id == ROBOT else co.HUMAN_TOOLS)}
    if condition != "no_message":
        tools.add(co.MESSAGE)
    return "\n".join(f"- {name}: {text}" for name, text in sorted(tools))


def first_prompt(agent_id: str, condition: str) -> str:
    dataset = load_dataset("val")
    episode = dataset.episode(EPISODE)
    world = WorldGraph.from_scene(dataset.scene_of(episode), agent_id).to_text()
    role = co.ROLE_RECEIVER if agent_id == ROBOT else co.ROLE_GIVER
    return co.PROMPT.format(
        system_tag=co.SYSTEM_TAG,
        user_tag=co.USER_TAG,
        assistant_tag=co.ASSISTANT_TAG,
        eot_tag=co.EOT_TAG,
        rag_examples="",
        agent_role_description=role,
        input=episode.instruction,
        world_description=world,
        tool_descriptions=tool_lines(agent_id, condition),
    )


@pytest.mark.parametrize(("agent", "condition"), [("robot", "traceable"), ("human", "no_message")])
def test_prompts_show_prints_the_originals_raw_prompt_exactly(
    pack: Path, agent: str, condition: str
) -> None:
    code, text = invoke(
        "prompts", "show", "--episode", EPISODE, "--agent", agent, "--condition", condition,
        "--prompts", str(pack), "--endpoint", "completions",
    )  # fmt: skip
    assert code == 0, text
    assert text == first_prompt(ROBOT if agent == "robot" else HUMAN, condition)
    assert text.endswith("<|eot_id|><|start_header_id|>assistant<|end_header_id|>\n\n")
    assert "It costs $3 to ask." in text  # a dollar in the original stays one


def test_the_chat_messages_hold_the_same_texts_without_the_tags(pack: Path) -> None:
    code, text = invoke(
        "prompts", "show", "--episode", EPISODE, "--condition", "causal",
        "--prompts", str(pack), "--json",
    )  # fmt: skip
    assert code == 0, text
    messages = json.loads(text)["messages"]
    raw = first_prompt(ROBOT, "causal")
    system = raw.removeprefix(co.SYSTEM_TAG).split(co.EOT_TAG)[0]
    user = raw.split(co.USER_TAG)[1].split(co.EOT_TAG)[0]
    assert messages == [{"role": "system", "content": system}, {"role": "user", "content": user}]


def test_later_turns_are_the_originals_answer_observation_and_wake_up(pack: Path) -> None:
    prompts = PromptSet.load(pack)
    assert prompts.name == "partnr-original" and prompts.generation.max_tokens == 250
    assert prompts.generation.temperature == 0.0 and not prompts.generation.trim_end
    opening = prompts.opening(view(), "react", "W", "")
    answer = prompts.answer_text("Thought: go\nExplore[kitchen_1]\nAssigned!", "react", False)
    done = prompts.answer_text("Thought: over\nDone[]", "react", False)
    turns = [
        Turn(answer, "Successful execution!", "cup_0: counter_0 in kitchen_1"),
        Turn(answer, "ok", "none", ("Message from Agent 1: hi", "Message from Agent 1: yo")),
        Turn(done, "Received a message. Waking up from Done state.", "",
             ("Message from Agent 1: up",), woken=True),
    ]  # fmt: skip
    text = prompts.completion(opening, turns)
    u, a, e = co.USER_TAG, co.ASSISTANT_TAG, co.EOT_TAG
    head = prompts.completion(opening, [])
    expected = head + (
        f"Thought: go\nExplore[kitchen_1]\nAssigned!{e}"
        f"{u}Outcome: Successful execution!\nSeen: cup_0: counter_0 in kitchen_1\n{e}{a}"
        f"Thought: go\nExplore[kitchen_1]\nAssigned!{e}"
        f"{u}Outcome: ok\nSeen: none\nMessage from Agent 1: hi\nMessage from Agent 1: yo{e}{a}"
        f"Thought: over\nDone[]\nAssigned!{e}"
        f"{u}{co.WAKE}\nMessage from Agent 1: up\n{e}{a}"
    )
    assert text == expected


def test_a_run_with_the_pack_records_it_in_run_json(pack: Path, tmp_path: Path) -> None:
    config_file = tmp_path / "c.toml"
    config_file.write_text(f"[llm]\nprompts = {json.dumps(str(pack))}\n", encoding="utf-8")
    with Misbehaving(models=["m"]) as server:
        args = [
            "run", "--agents", "llm", "--llm", server.url, "--model", "m", "--episodes",
            EPISODE, "--condition", "causal", "--max-planning-cycles", "2",
            "--out", str(tmp_path / "run"), "--no-llm-cache", "--workers", "1",
        ]  # fmt: skip
        code, text = invoke(*args, "--save-events", "--config", str(config_file))
        assert code == 0, text
        bodies = list(server.bodies)
        # Another pack is another configuration: the resume is refused, naming it.
        code, text = invoke(*args, "--resume")
        assert code == 2 and "llm.prompt_pack" in text, text
    config = json.loads((tmp_path / "run" / "run.json").read_text())["config"]["llm"]
    loaded = PromptSet.load(pack)
    assert config["prompt_pack"] == {"name": "partnr-original", "sha256": loaded.sha256}
    assert config["max_tokens"] == 250
    sent = [b for b in bodies if "messages" in b]
    assert sent and sent[0]["messages"][0]["content"].startswith(co.SYSTEM_HEAD)
    show = ["prompts", "show", "--episode", EPISODE, "--condition", "causal"]
    _, live = invoke(*show, "--prompts", str(pack))
    _, first = invoke(*show, "--run", str(tmp_path / "run"))
    _, second = invoke(*show, "--run", str(tmp_path / "run"), "--cycle", "2")
    assert first == live and second.startswith(live) and len(second) > len(live)
    code, text = invoke(*show, "--run", str(tmp_path / "run"), "--cycle", "9")
    assert code == 2 and "made 3 LLM calls, not 9" in text


def test_a_missing_piece_is_one_sentence_naming_the_file_and_the_key(tmp_path: Path) -> None:
    checkout = co.write_checkout(tmp_path / "c")
    tool = checkout / "habitat_llm/conf/tools/motor_skills/oracle_pick.yaml"
    tool.write_text(tool.read_text().replace("description", "blurb"), encoding="utf-8")
    code, text = invoke("prompts", "import-partnr", str(checkout), "--out", str(tmp_path / "p"))
    assert code == 2 and text == f"error: {tool}: description: is missing (a string was expected)"
    llm = checkout / "habitat_llm/conf/llm/zorp_llm.yaml"
    llm.write_text(llm.read_text().replace("eot_tag", "end_tag"), encoding="utf-8")
    shutil.rmtree(checkout / "habitat_llm/conf/tools")
    code, text = invoke("prompts", "import-partnr", str(checkout))
    assert code == 2 and text == f"error: {llm}: eot_tag: is missing (a string was expected)"
    llm.write_text(llm.read_text().replace("end_tag", "eot_tag"), encoding="utf-8")
    instruct = checkout / "habitat_llm/conf/instruct/zorp_prompt.yaml"
    instruct.write_text(instruct.read_text().replace('"Assigned!"', '"Over!"'), encoding="utf-8")
    code, text = invoke("prompts", "import-partnr", str(checkout))
    assert code == 2 and text == (
        f"error: {instruct}: stopword: is not 'Assigned!', which cpartnr's parser uses"
    )
    code, text = invoke("prompts", "import-partnr", str(tmp_path / "nowhere"))
    assert code == 2 and "the checkout folder does not exist" in text
