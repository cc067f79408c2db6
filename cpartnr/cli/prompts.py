"""``cpartnr prompts show|import-partnr|schema``: what the LLM reads, and prompt packs."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import typer

if TYPE_CHECKING:
    from cpartnr.agents.llm.show import Prompt
    from cpartnr.llm.options import LLMOptions
    from cpartnr.sim.config import SimConfig


def register(app: typer.Typer) -> None:
    """Add the ``prompts`` sub-app to the app."""
    prompts = typer.Typer(help="What an LLM agent reads, and prompt packs (docs/llm.md).")
    app.add_typer(prompts, name="prompts")
    prompts.command("show")(show)
    prompts.command("import-partnr")(import_partnr)
    prompts.command("schema")(schema)


def show(
    episode: str = typer.Option(..., "--episode", help="the episode id, e.g. val_0003"),
    agent: str = typer.Option("robot", "--agent", help="robot or human"),
    condition: str = typer.Option("causal", "--condition", help="the feedback condition"),
    prompts_dir: Path | None = typer.Option(
        None, "--prompts", help="a prompt pack (folder; default: the built-in pack)"
    ),
    hints: str | None = typer.Option(
        None, "--prompt-hints", help="the pack's hints to give, comma-separated"
    ),
    endpoint: str = typer.Option("chat", "--endpoint", help="chat (messages) or completions"),
    action_mode: str = typer.Option("react", "--action-mode", help="react or constrained"),
    split: str = typer.Option("val", "--split", help="the dataset split or folder"),
    run_dir: Path | None = typer.Option(
        None, "--run", help="a run directory: print the prompt its event log recorded"
    ),
    cycle: int = typer.Option(1, "--cycle", min=1, help="with --run: the agent's N-th call"),
    other: Path | None = typer.Option(
        None, "--diff", help="another pack: print the diff of its prompt against this one"
    ),
    as_json: bool = typer.Option(False, "--json", help="print the request's JSON instead"),
) -> None:
    """Print the exact text (or chat messages) an LLM agent reads at a decision."""
    import asyncio

    from cpartnr.agents.llm import show as rendering
    from cpartnr.errors import CpartnrError
    from cpartnr.tasks.dataset import load_dataset

    if agent not in rendering.AGENT_IDS:
        raise CpartnrError(f"--agent: {agent!r} is not robot or human")
    agent_id = rendering.AGENT_IDS[agent]
    if run_dir is None and cycle != 1:
        raise CpartnrError("--cycle: a later decision needs --run RUN_DIR (its event log)")
    if other is not None and cycle != 1:
        raise CpartnrError("--diff: packs are compared at the first decision (--cycle 1)")
    config, base, other_options = _options(
        condition, prompts_dir, other, endpoint, action_mode, hints
    )
    dataset = load_dataset(split)
    item = dataset.episode(episode)
    scene = dataset.scene_of(item)

    def render(opts: LLMOptions) -> rendering.Prompt:
        return asyncio.run(rendering.first_prompt(scene, item, agent_id, config, opts))

    if run_dir is not None:
        prompt = _recorded(run_dir, episode, condition, agent_id, cycle)
    else:
        prompt = render(base)
    if other_options is not None:
        text = rendering.diff(
            rendering.as_text(prompt),
            rendering.as_text(render(other_options)),
            str(run_dir or prompts_dir or "built-in"),
            str(other),
        )
        typer.echo(text, nl=False)
        return
    typer.echo(rendering.as_json(prompt) if as_json else rendering.as_text(prompt), nl=False)


def _options(
    condition: str,
    prompts_dir: Path | None,
    other: Path | None,
    endpoint: str,
    action_mode: str,
    hints: str | None,
) -> tuple[SimConfig, LLMOptions, LLMOptions | None]:
    """The condition and both packs' LLM options, validated through their models.

    Raises:
        CpartnrError: a bad value, naming its flag.
    """
    from pydantic import ValidationError

    from cpartnr.errors import CpartnrError
    from cpartnr.llm.options import LLMOptions
    from cpartnr.sim.config import SimConfig

    try:
        config = SimConfig.model_validate({"condition": condition})
        options = {"endpoint": endpoint, "action_mode": action_mode, "prompt_hints": hints}
        base = LLMOptions.model_validate({"prompts_dir": prompts_dir, **options})
        second = LLMOptions.model_validate({"prompts_dir": other, **options}) if other else None
    except ValidationError as exc:
        err = exc.errors(include_url=False)[0]
        name = str(err["loc"][0]).replace("_", "-") if err["loc"] else "option"
        msg = str(err["msg"]).removeprefix("Value error, ")
        raise CpartnrError(f"--{name}: {msg}") from None
    return config, base, second


def import_partnr(
    checkout: Path = typer.Argument(..., help="a checkout of HoBeom/Communicative-PARTNR"),
    out: Path = typer.Option(
        Path("prompts-partnr"), "--out", help="the pack's folder (created; files replaced)"
    ),
) -> None:
    """Build the pack of the original's prompt from a checkout of it (read, never shipped)."""
    from cpartnr.agents.llm.partnr_import import import_partnr as build
    from cpartnr.agents.llm.prompt import PromptSet
    from cpartnr.protocol.agent import HUMAN, ROBOT
    from cpartnr.sim.tools import tool_names

    needed = {n for a in (ROBOT, HUMAN) for n in tool_names(a, "causal")}
    pack = build(checkout, needed)
    pack.write(out)
    loaded = PromptSet.load(out)
    typer.echo(f"wrote {out}: pack {loaded.name} {loaded.sha256} ({len(pack.files)} files)")


def schema() -> None:
    """Print the JSON Schema of a pack's pack.toml."""
    from cpartnr.agents.llm.pack import schema_text

    typer.echo(schema_text(), nl=False)


def _recorded(run_dir: Path, episode_id: str, condition: str, agent_id: str, cycle: int) -> Prompt:
    """The prompt of ``agent_id``'s ``cycle``-th LLM call (1 is the first), from the event log.

    Raises:
        InputFileError: no such log, or fewer calls than ``cycle``.
    """
    from cpartnr.errors import InputFileError
    from cpartnr.jsontypes import as_list
    from cpartnr.report.load import read_events
    from cpartnr.runner.rundir import EVENTS_DIR

    path = run_dir / EVENTS_DIR / condition / f"{episode_id}.jsonl"
    calls = [
        e for e in read_events(path) if e.get("kind") == "llm_call" and e.get("agent") == agent_id
    ]
    if not 1 <= cycle <= len(calls):
        raise InputFileError(path, "", f"{agent_id} made {len(calls)} LLM calls, not {cycle}")
    prompt = calls[cycle - 1].get("prompt")
    if isinstance(prompt, str):
        return prompt
    messages = [m for m in as_list(prompt) if isinstance(m, dict)]
    return [{k: str(v) for k, v in m.items()} for m in messages]
