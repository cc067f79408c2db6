"""A small synthetic checkout in the original's layout, with invented texts.

The files sit where HoBeom/Communicative-PARTNR keeps them and have its keys and
placeholders, but every sentence is made up here: the tests check that the importer
assembles the prompt by the original's rules, not what the original says.
"""

from __future__ import annotations

from pathlib import Path

SYSTEM_TAG = "<|start_header_id|>system<|end_header_id|>\n\n"
USER_TAG = "<|start_header_id|>user<|end_header_id|>\n\n"
ASSISTANT_TAG = "<|start_header_id|>assistant<|end_header_id|>\n\n"
EOT_TAG = "<|eot_id|>"
SYSTEM_HEAD = "Zorp is a helper bot. It costs $3 to ask.\n\n"
SYSTEM_TAIL = "\n\nZorp never repeats itself."
ROLE_GIVER = "\nZorp gives the orders here.\n"
ROLE_RECEIVER = "\nZorp takes the orders here.\n"
DONE = "Zorp stops. Example (Done[])"
FORMAT = "Reply like so:\nThought: <why>\n<call>\nAssigned!\n"
WAKE = "Zorp was poked awake."
MOTOR = {
    "oracle_nav": ("Navigate", "Zorp walks somewhere."),
    "oracle_pick": ("Pick", "Zorp grabs a thing."),
    "oracle_place": ("Place", "Zorp sets a thing down."),
    "oracle_open": ("Open", "Zorp opens a lid."),
    "oracle_close": ("Close", "Zorp shuts a lid."),
    "oracle_rearrange": ("Rearrange", "Zorp moves a thing far."),
    "oracle_explore": ("Explore", "Zorp looks around a room."),
    "wait": ("Wait", "Zorp idles."),
    "oracle_clean_in_place": ("Clean", "Zorp scrubs."),
    "oracle_fill_in_place": ("Fill", "Zorp pours water in."),
    "oracle_pour_in_place": ("Pour", "Zorp tips a jug."),
    "oracle_power_on_in_place": ("PowerOn", "Zorp flicks on."),
    "oracle_power_off_in_place": ("PowerOff", "Zorp flicks off."),
}
MESSAGE = ("SendMessageTool", "Zorp shouts a note. Example: SendMessageTool[hi].")
ROBOT_TOOLS = [
    "oracle_nav", "oracle_pick", "oracle_place", "oracle_open", "oracle_close",
    "oracle_rearrange", "oracle_explore", "wait",
]  # fmt: skip
HUMAN_TOOLS = [*ROBOT_TOOLS[:6], *list(MOTOR)[8:], "oracle_explore", "wait"]
PROMPT = (
    "{system_tag}"
    + SYSTEM_HEAD.replace("\n", "\n")
    + "{agent_role_description}"
    + SYSTEM_TAIL
    + "{eot_tag}{rag_examples}{user_tag}Task: {input}\n\n{world_description}\n\n"
    "Zorp may do:\n{tool_descriptions}\n- Done: "
    + DONE
    + "\n\n"
    + FORMAT
    + "{eot_tag}{assistant_tag}"
)


def _quoted(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def write_checkout(root: Path) -> Path:
    """Write the checkout under ``root`` and return it."""
    conf = root / "habitat_llm" / "conf"
    files: dict[str, str] = {
        "baselines/decentralized_zero_shot_react_summary_message.yaml": (
            "# @package _global_\n\ndefaults:\n  - /examples/demo\n"
            "  - override /planner@evaluation.agents.agent_0.planner: msg_planner\n"
            "  - override /instruct@evaluation.agents.agent_0.planner.plan_config.instruct:"
            " zorp_prompt\n"
            "  - override /agent@evaluation.agents.agent_0.config: zorp_robot\n"
            "  - override /planner@evaluation.agents.agent_1.planner: msg_planner\n"
            "  - override /instruct@evaluation.agents.agent_1.planner.plan_config.instruct:"
            " zorp_prompt\n"
            "  - override /agent@evaluation.agents.agent_1.config: zorp_human\n"
        ),
        "planner/msg_planner.yaml": (
            "defaults:\n  - /llm@plan_config.llm: zorp_llm\n"
            "  - /instruct@plan_config.instruct: zorp_prompt\n\nplan_config:\n  wake_up: False\n"
        ),
        "llm/zorp_llm.yaml": (
            f"system_tag : {_quoted(SYSTEM_TAG)}\nuser_tag : {_quoted(USER_TAG)}\n"
            f"assistant_tag : {_quoted(ASSISTANT_TAG)}\neot_tag : {_quoted(EOT_TAG)}\n"
            "generation_params:\n  max_tokens    : 250\n  temperature   : 0.0\n"
        ),
        "instruct/zorp_prompt.yaml": (
            f'prompt: {_quoted(PROMPT)}\nstopword       : "Assigned!"\nend_expression : "Done[]"\n'
        ),
    }
    for name, tools in (("zorp_robot", ROBOT_TOOLS), ("zorp_human", HUMAN_TOOLS)):
        listed = "".join(f"    - {t}\n" for t in tools)
        files[f"agent/{name}.yaml"] = (
            f"defaults:\n\n  - /tools/motor_skills@tools.motor_skills:\n{listed}"
            "  - /tools/perception@tools.perception:\n    - send_message_tool\n\nenv: habitat\n"
        )
    for key, (tool, text) in MOTOR.items():
        files[f"tools/motor_skills/{key}.yaml"] = (
            f"{key}:\n  _target_ : 'x'\n  skill_config :\n    name : '{tool}'\n"
            f"    description : {_quoted(text)}\n    max_skill_steps : 5\n"
        )
    files["tools/perception/send_message_tool.yaml"] = (
        "send_message_tool:\n  skill_config:\n"
        f"    description: {_quoted(MESSAGE[1])}\n    name: {MESSAGE[0]}\n"
    )
    for name, text in files.items():
        path = conf / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    planner = root / "habitat_llm" / "planner"
    planner.mkdir(parents=True, exist_ok=True)
    (planner / "llm_planner.py").write_text(
        "class LLMPlanner:\n    def prompt(self, params):\n"
        '        if str(self.agents[0].uid) == "1":\n'
        f"            agent_role_description = {ROLE_GIVER!r}\n"
        "        else:\n"
        f"            agent_role_description = {ROLE_RECEIVER!r}\n"
        "        params['agent_role_description'] = agent_role_description\n",
        encoding="utf-8",
    )
    (planner / "zero_shot_react_message.py").write_text(
        "class Planner:\n    def notify_agent_wakeup(self):\n"
        "        user_tag, eot_tag, messages_text = 1, 2, 3\n"
        f'        prompt = f"{{user_tag}}{WAKE}\\n{{messages_text}}\\n{{eot_tag}}"\n'
        "        return prompt\n\n"
        "    def _add_responses_to_prompt(self, responses):\n"
        "        if responses:\n"
        '            response_format = "{user_tag}Outcome: {result}\\nSeen: {objects}\\n'
        '{messages}{eot_tag}"\n'
        "        else:\n"
        '            response_format = "{user_tag}Outcome: {result}\\nSeen: {objects}\\n'
        '{eot_tag}"\n'
        "        return response_format\n",
        encoding="utf-8",
    )
    return root
