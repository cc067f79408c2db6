"""``cpartnr study``: people play the human in the browser, episode after episode.

Each participant gets a URL (with their token); the command serves them all at once and
ends when every one of them has reached the thank-you page. Run it again with the same
options and ``--out`` to resume after a stop: each participant continues where they were
(:mod:`cpartnr.web.study`; docs/people.md).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import typer

from cpartnr.cli import output
from cpartnr.cli.options import Given, add_lazy, with_sections


def study_command(
    participant: str = typer.Option(
        ..., "--participant", help="Participant ids, comma-separated (P07 or P07,P08)."
    ),
    conditions: str = typer.Option(
        "opaque,traceable", "--conditions", help="Comma-separated conditions to counterbalance."
    ),
    practice: str | None = typer.Option(
        None,
        "--practice",
        help="The practice episode (default: the split's first one not in --episodes; '' none).",
    ),
    questionnaire: Path | None = typer.Option(
        None,
        "--questionnaire",
        help="TOML file of the instructions, questionnaire and thank-you texts.",
    ),
    host: str = typer.Option(
        "127.0.0.1", "--host", help="Address to listen on (0.0.0.0: other machines too)."
    ),
    port: int = typer.Option(8765, "--port", help="Port to listen on."),
    given: Given | None = None,
) -> None:
    """Serve a user study: instructions, practice, counterbalanced episodes, questionnaires."""
    import asyncio

    from cpartnr.errors import CpartnrError
    from cpartnr.runner.config import split_list
    from cpartnr.runner.episode import AgentSpec
    from cpartnr.web.plan import StudyTexts
    from cpartnr.web.study import StudyOptions, run_study

    assert given is not None
    cfg = given.sweep()
    run = cfg.run
    if run.out is None:
        raise CpartnrError("--out is required: the study's folder (one subfolder per participant)")
    options = StudyOptions(
        participants=split_list(participant),
        split=run.split,
        conditions=split_list(conditions),
        episodes=run.episode_ids,
        out=run.out,
        robot=AgentSpec(run.robot_kind, run.robot_options),
        sim=cfg.sim,
        llm=cfg.llm,
        practice=practice,
        texts=StudyTexts.load(questionnaire),
        host=host,
        port=port,
        command=tuple(sys.argv),
    )
    console = output.console()
    people = asyncio.run(run_study(options, _announce, _note))
    console.print(f"study done: {len(people)} participants in {run.out}")


def _announce(pid: str, url: str) -> None:
    """A participant's address (with their token)."""
    output.console().print(f"{pid}: {url}", soft_wrap=True)


def _note(pid: str, text: str) -> None:
    """How far a participant is, with the time."""
    import time

    output.console().print(f"[dim]{time.strftime('%H:%M:%S')}[/dim] {pid} {text}", soft_wrap=True)


def _study() -> Callable[..., None]:
    """Serve a user study: instructions, practice, counterbalanced episodes, questionnaires."""
    from cpartnr.runner.config import LLM, RUN, SIM

    run = RUN.with_(
        exclude=frozenset(
            {
                "agents",
                "human",
                "human_option",
                "limit",
                "categories",
                "workers",
                "resume",
                "executor",
                "ray_address",
                "shard",
                "save_events",
                "samples",
                "max_error_rate",
                "progress_every",
            }
        )
    )
    sim = SIM.with_(exclude=SIM.exclude | {"condition"})
    return with_sections(study_command, [run, sim, LLM])


def register(app: typer.Typer) -> None:
    """Add ``study`` to the app."""
    add_lazy(app, "study", _study)
