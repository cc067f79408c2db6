"""A prompt pack built from a checkout of the original (``cpartnr prompts import-partnr``).

The original's prompt is not shipped here: its users have its checkout, and this module
reads the pieces from it at run time, as the original's own code assembles them
(docs/llm.md, "The original's prompt"):

- the baseline ``habitat_llm/conf/baselines/decentralized_zero_shot_react_summary_message.yaml``
  names each agent's planner, instruct file and agent (tool) configuration;
- the instruct file's ``prompt`` is the whole first prompt with its tag placeholders
  (``{system_tag}``, ``{eot_tag}``, ``{user_tag}``, ``{assistant_tag}``, ``{rag_examples}``)
  and the text placeholders ``{agent_role_description}``, ``{input}``,
  ``{world_description}`` and ``{tool_descriptions}`` (followed by the ``- Done:`` line);
- the planner's LLM file (``conf/llm/<llm>.yaml``) gives the tags and ``max_tokens``;
- each agent configuration lists its tools; each tool's file gives its ``name`` and
  ``description`` (``<key>.skill_config``);
- the role texts are string literals of ``habitat_llm/planner/llm_planner.py`` (the
  ``agent_role_description`` of the task giver, uid ``"1"``, and of the receiver); the
  observation and wake-up formats are literals of
  ``habitat_llm/planner/zero_shot_react_message.py`` (``_add_responses_to_prompt``,
  ``notify_agent_wakeup``). The Python files are parsed (:mod:`ast`), never run.

The pack's completion templates hold the tags, so on ``--endpoint completions`` the raw
prompt is the original's character for character; on ``chat`` the messages hold the same
texts without the tags. A piece that cannot be found is one sentence naming its file and
key (:class:`~cpartnr.errors.InputFileError`).
"""

from __future__ import annotations

import ast
import json
import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import yaml

from cpartnr.agents.llm.prompt import PromptSet
from cpartnr.errors import InputFileError
from cpartnr.protocol.actions import END_EXPRESSION, STOP_TOKEN
from cpartnr.protocol.agent import HUMAN, ROBOT
from cpartnr.rules import DONE_TOOL

BASELINE = "habitat_llm/conf/baselines/decentralized_zero_shot_react_summary_message.yaml"
CONF = "habitat_llm/conf"
PLANNER_PY = "habitat_llm/planner/llm_planner.py"
MESSAGE_PLANNER_PY = "habitat_llm/planner/zero_shot_react_message.py"
PACK_NAME = "partnr-original"
TAGS = ("system_tag", "user_tag", "assistant_tag", "eot_tag")
_TAG = re.compile(r"(\{system_tag\}|\{user_tag\}|\{assistant_tag\}|\{eot_tag\}|\{rag_examples\})")
_FIELD = re.compile(r"\{(\w*)\}")
_AGENTS = {ROBOT: "agent_0", HUMAN: "agent_1"}


@dataclass(frozen=True)
class ImportedPack:
    """The files of an imported pack: file name -> text (each ends with a newline)."""

    files: dict[str, str]

    def write(self, out: Path) -> None:
        """Write the pack's files into ``out`` (created if needed)."""
        out.mkdir(parents=True, exist_ok=True)
        for name, text in sorted(self.files.items()):
            (out / name).write_text(text, encoding="utf-8")


def import_partnr(checkout: Path, needed_tools: Iterable[str] = ()) -> ImportedPack:
    """Build the pack of the original's prompt from a checkout of it.

    Args:
        checkout: the root of a HoBeom/Communicative-PARTNR (or partnr-planner) checkout.
        needed_tools: the tool names cpartnr's agents have; each must have a description
            in the checkout (``Done`` comes from the prompt itself).

    Raises:
        InputFileError: a file or key is missing, or a text is not laid out as expected.
    """
    if not checkout.is_dir():
        raise InputFileError(checkout, "", "the checkout folder does not exist")
    baseline_path = checkout / BASELINE
    overrides = _overrides(baseline_path)
    planner_name = _override(overrides, baseline_path, "planner", _AGENTS[ROBOT])
    instruct_name = _override(overrides, baseline_path, "instruct", _AGENTS[ROBOT])
    for group, name in (("planner", planner_name), ("instruct", instruct_name)):
        if _override(overrides, baseline_path, group, _AGENTS[HUMAN]) != name:
            raise InputFileError(
                baseline_path, "defaults", f"the two agents have different {group}s (one pack)"
            )
    planner_path = checkout / CONF / "planner" / f"{planner_name}.yaml"
    tags, max_tokens, temperature = _generation(checkout, planner_path)
    instruct_path = checkout / CONF / "instruct" / f"{instruct_name}.yaml"
    instruct = _mapping(_load_yaml(instruct_path), instruct_path)
    prompt = _string(instruct, instruct_path, "prompt")
    for key, ours in (("stopword", STOP_TOKEN), ("end_expression", END_EXPRESSION)):
        if _string(instruct, instruct_path, key) != ours:
            raise InputFileError(
                instruct_path, key, f"is not {ours!r}, which cpartnr's parser uses"
            )
    system, task = _split_prompt(prompt, instruct_path)
    system_t = _template(system, instruct_path, "prompt", {"agent_role_description": "role"})
    task_t, fmt, done = _task(task, instruct_path)
    tools: dict[str, str] = {DONE_TOOL: done}
    for key in _AGENTS.values():
        agent_name = _override(overrides, baseline_path, "agent", key)
        tools.update(_tools(checkout, agent_name))
    missing = sorted(set(needed_tools) - set(tools))
    if missing:
        raise InputFileError(
            baseline_path, "defaults", f"no agent configuration has the tools {missing}"
        )
    robot_role, human_role = _roles(checkout / PLANNER_PY)
    observation, with_messages, wake_up = _observations(checkout / MESSAGE_PLANNER_PY)
    s, u, a, e = (tags[t] for t in TAGS)
    # {rag_examples} is empty: the message baseline has no RAG (O planner/llm_planner.py:240).
    completion = f"{s}$system{e}{u}$task{e}{a}$history"
    files = {
        "system.txt": system_t,
        "role_robot.txt": _escape(robot_role),
        "role_human.txt": _escape(human_role),
        "task.txt": task_t,
        "format_react.txt": fmt,
        "observation.txt": observation,
        "observation_messages.txt": with_messages,
        "observation_bare.txt": "Result: $result\n",
        "wake_up.txt": wake_up,
        "completion.txt": completion,
        "completion_turn.txt": f"$output{e}{u}$observation{e}{a}",
    }
    files = {name: text + "\n" for name, text in files.items()}
    files["pack.toml"] = _manifest(checkout, tools, max_tokens, temperature)
    return ImportedPack(files)


def _generation(checkout: Path, planner_path: Path) -> tuple[dict[str, str], int, float]:
    """The planner's LLM configuration: the chat-template tags, max_tokens, temperature.

    Raises:
        InputFileError: the LLM file, a tag or a generation setting is missing.
    """
    llm_name = _default_of(planner_path, "/llm@plan_config.llm")
    llm_path = checkout / CONF / "llm" / f"{llm_name}.yaml"
    llm = _mapping(_load_yaml(llm_path), llm_path)
    tags = {tag: _string(llm, llm_path, tag) for tag in TAGS}
    params = _mapping(llm.get("generation_params"), llm_path, "generation_params")
    max_tokens = params.get("max_tokens")
    if not isinstance(max_tokens, int):
        raise InputFileError(llm_path, "generation_params.max_tokens", "is missing")
    temperature = params.get("temperature")
    if not isinstance(temperature, int | float):
        raise InputFileError(llm_path, "generation_params.temperature", "is missing")
    return tags, max_tokens, float(temperature)


def _manifest(checkout: Path, tools: dict[str, str], max_tokens: int, temperature: float) -> str:
    lines = [
        "# Built by `cpartnr prompts import-partnr` from a checkout of the original; its",
        "# texts are the original's and are not part of cpartnr. Do not commit this folder.",
        f"name = {_toml(PACK_NAME)}",
        f"about = {_toml('the original prompt, read from a checkout of the original')}",
        f"source = {_toml(str(checkout.resolve()))}",
        "",
        "[generation]",
        f"max_tokens = {max_tokens}",
        f"temperature = {temperature!r}",
        "trim_end = false",
        "",
        "[texts]",
        f"tool_line = {_toml('- $name: $description')}",
        f"constrained_parse_error = {_toml(_builtin_text('constrained_parse_error'))}",
        f"history_omitted = {_toml(_builtin_text('history_omitted'))}",
        f"message_choice = {_toml(_builtin_text('message_choice'))}",
        'react_cue = ""',
        "",
        "[tools]",
        *(f"{_toml(name)} = {_toml(text)}" for name, text in sorted(tools.items())),
    ]
    return "\n".join(lines) + "\n"


def _builtin_text(name: str) -> str:
    return PromptSet.load().strings[name]


def _toml(text: str) -> str:
    """A TOML basic string (JSON's escapes are TOML's for these texts)."""
    return json.dumps(text, ensure_ascii=False)


def _escape(text: str) -> str:
    return text.replace("$", "$$")


def _load_yaml(path: Path) -> object:
    try:
        return yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError:
        raise InputFileError(path, "", "the file is missing from the checkout") from None
    except (UnicodeDecodeError, yaml.YAMLError) as exc:
        raise InputFileError(path, "", f"not valid YAML ({exc})") from None


def _mapping(value: object, path: Path, key: str = "") -> dict[str, object]:
    if not isinstance(value, dict):
        raise InputFileError(path, key, "is not a mapping" if key else "is not a YAML mapping")
    return value


def _string(table: dict[str, object], path: Path, key: str) -> str:
    value = table.get(key)
    if not isinstance(value, str):
        raise InputFileError(path, key, "is missing (a string was expected)")
    return value


def _defaults(path: Path) -> list[object]:
    data = _mapping(_load_yaml(path), path)
    defaults = data.get("defaults")
    if not isinstance(defaults, list):
        raise InputFileError(path, "defaults", "is missing (a list was expected)")
    return defaults


def _overrides(path: Path) -> dict[str, object]:
    out: dict[str, object] = {}
    for item in _defaults(path):
        if isinstance(item, dict):
            for key, value in item.items():
                out[str(key).removeprefix("override ").strip()] = value
    return out


def _override(overrides: dict[str, object], path: Path, group: str, agent: str) -> str:
    targets = {
        "planner": f"/planner@evaluation.agents.{agent}.planner",
        "instruct": f"/instruct@evaluation.agents.{agent}.planner.plan_config.instruct",
        "agent": f"/agent@evaluation.agents.{agent}.config",
    }
    key = targets[group]
    value = overrides.get(key)
    if not isinstance(value, str):
        raise InputFileError(path, f"defaults: override {key}", "is missing")
    return value


def _default_of(path: Path, key: str) -> str:
    for item in _defaults(path):
        if isinstance(item, dict) and isinstance(item.get(key), str):
            return str(item[key])
    raise InputFileError(path, f"defaults: {key}", "is missing")


def _tools(checkout: Path, agent_name: str) -> dict[str, str]:
    path = checkout / CONF / "agent" / f"{agent_name}.yaml"
    out: dict[str, str] = {}
    for item in _defaults(path):
        if not isinstance(item, dict):
            continue
        for group, names in item.items():
            folder = str(group).split("@", 1)[0].strip("/")
            if not folder.startswith("tools/") or not isinstance(names, list):
                continue
            for name in names:
                tool_path = checkout / CONF / folder / f"{name}.yaml"
                data = _mapping(_load_yaml(tool_path), tool_path)
                config = _mapping(data.get(name), tool_path, str(name))
                skill = _mapping(config.get("skill_config"), tool_path, f"{name}.skill_config")
                tool = _string(skill, tool_path, "name")
                out[tool] = _string(skill, tool_path, "description")
    return out


def _split_prompt(prompt: str, path: Path) -> tuple[str, str]:
    """The system and the user text of the first prompt."""
    parts = [p for p in _TAG.split(prompt) if p]
    tags = [p for p in parts if _TAG.fullmatch(p)]
    rag = "{rag_examples}" in tags
    expected = ["{system_tag}", "{eot_tag}", "{user_tag}", "{eot_tag}", "{assistant_tag}"]
    if rag:
        expected.insert(2, "{rag_examples}")
    layout = "{system_tag}<system>{eot_tag}{user_tag}<task>{eot_tag}{assistant_tag}"
    if tags != expected or len(parts) != len(expected) + 2:
        raise InputFileError(path, "prompt", f"is not laid out as {layout}")
    texts = [p for p in parts if not _TAG.fullmatch(p)]
    if parts[1] != texts[0] or parts[-3] != texts[1]:
        raise InputFileError(path, "prompt", f"is not laid out as {layout}")
    return texts[0], texts[1]


def _template(text: str, path: Path, key: str, names: dict[str, str]) -> str:
    """A str.format text as a string.Template: ``{name}`` -> ``$ours``, ``$`` -> ``$$``."""
    out: list[str] = []
    pos = 0
    text = text.replace("{{", "\x00").replace("}}", "\x01")
    for match in _FIELD.finditer(text):
        out.append(_escape(text[pos : match.start()]))
        field = match.group(1)
        if field not in names:
            raise InputFileError(path, key, f"has a placeholder {{{field}}} cpartnr does not fill")
        out.append(f"${names[field]}")
        pos = match.end()
    out.append(_escape(text[pos:]))
    return "".join(out).replace("\x00", "{").replace("\x01", "}")


def _task(task: str, path: Path) -> tuple[str, str, str]:
    """The task template, the answer format and the Done description of the user text."""
    found = re.search(r"\{tool_descriptions\}\n- Done: ([^\n]*)", task)
    if found is None:
        raise InputFileError(
            path, "prompt", "has no {tool_descriptions} followed by a line '- Done: ...'"
        )
    head, rest = task[: found.start()], task[found.end() :]
    names = {"input": "instruction", "world_description": "world"}
    start = _template(head, path, "prompt", names) + "$tools"
    if rest.startswith("\n\n"):
        return start + "\n\n$format", _template(rest[2:], path, "prompt", {}), found.group(1)
    return start + _template(rest, path, "prompt", {}), "", found.group(1)


def _roles(path: Path) -> tuple[str, str]:
    """The robot's and the human's ``agent_role_description`` literals."""
    tree = _parse(path)
    for node in ast.walk(tree):
        if not isinstance(node, ast.If):
            continue
        giver, receiver = _assigned(node.body), _assigned(node.orelse)
        if giver is None or receiver is None:
            continue
        constants = {c.value for c in ast.walk(node.test) if isinstance(c, ast.Constant)}
        if "1" not in constants:
            continue
        return receiver, giver
    raise InputFileError(
        path, "agent_role_description", "has no if/else of the two roles (uid '1' gives)"
    )


def _assigned(body: list[ast.stmt]) -> str | None:
    for stmt in body:
        if (
            isinstance(stmt, ast.Assign)
            and any(
                isinstance(t, ast.Name) and t.id == "agent_role_description" for t in stmt.targets
            )
            and isinstance(stmt.value, ast.Constant)
            and isinstance(stmt.value.value, str)
        ):
            return stmt.value.value
    return None


def _observations(path: Path) -> tuple[str, str, str]:
    """The observation templates (without, with messages) and the wake-up template."""
    tree = _parse(path)
    formats: list[str] = []
    wake: str | None = None
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef) and node.name == "_add_responses_to_prompt":
            for inner in ast.walk(node):
                if (
                    isinstance(inner, ast.Assign)
                    and any(
                        isinstance(t, ast.Name) and t.id == "response_format" for t in inner.targets
                    )
                    and isinstance(inner.value, ast.Constant)
                    and isinstance(inner.value.value, str)
                ):
                    formats.append(inner.value.value)
        if isinstance(node, ast.FunctionDef) and node.name == "notify_agent_wakeup":
            for inner in ast.walk(node):
                if (
                    isinstance(inner, ast.Assign)
                    and any(isinstance(t, ast.Name) and t.id == "prompt" for t in inner.targets)
                    and isinstance(inner.value, ast.JoinedStr)
                ):
                    wake = _fstring(inner.value, path)
    key = "_add_responses_to_prompt.response_format"
    with_messages = [f for f in formats if "{messages}" in f]
    without = [f for f in formats if "{messages}" not in f]
    if not with_messages or not without:
        raise InputFileError(path, key, "lacks the formats with and without {messages}")
    names = {"result": "result", "objects": "objects", "messages": "messages"}
    turns = [_turn(f, path, key, names) for f in (without[0], with_messages[0])]
    if wake is None:
        raise InputFileError(path, "notify_agent_wakeup.prompt", "is missing (an f-string)")
    return turns[0], turns[1], _turn(wake, path, "notify_agent_wakeup.prompt", names)


def _turn(text: str, path: Path, key: str, names: dict[str, str]) -> str:
    """A user turn's text between ``{user_tag}`` and ``{eot_tag}``, as a template."""
    if not (text.startswith("{user_tag}") and text.endswith("{eot_tag}")):
        raise InputFileError(path, key, "does not start with {user_tag} and end with {eot_tag}")
    inner = text.removeprefix("{user_tag}").removesuffix("{eot_tag}")
    return _template(inner, path, key, names)


def _fstring(node: ast.JoinedStr, path: Path) -> str:
    """An f-string as a str.format text: the names it formats become ``{name}``."""
    renames = {"messages_text": "messages"}
    out: list[str] = []
    for value in node.values:
        if isinstance(value, ast.Constant) and isinstance(value.value, str):
            out.append(value.value.replace("{", "{{").replace("}", "}}"))
        elif isinstance(value, ast.FormattedValue) and isinstance(value.value, ast.Name):
            out.append("{" + renames.get(value.value.id, value.value.id) + "}")
        else:
            raise InputFileError(path, "notify_agent_wakeup.prompt", "formats an expression")
    return "".join(out)


def _parse(path: Path) -> ast.Module:
    try:
        return ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    except OSError:
        raise InputFileError(path, "", "the file is missing from the checkout") from None
    except (UnicodeDecodeError, SyntaxError) as exc:
        raise InputFileError(path, "", f"not valid Python ({exc})") from None
