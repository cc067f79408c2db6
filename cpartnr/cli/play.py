"""``cpartnr play``: one episode from action scripts (schemas.md).

Each agent plays a script file (``--robot``, ``--human``); an agent without one is Done
from the start. The simulator options are generated from
:class:`~cpartnr.sim.config.SimConfig` (:mod:`cpartnr.runner.config`). ``--json`` prints
the documented object, otherwise rich tables.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import typer

from cpartnr.cli import output
from cpartnr.cli.options import Given, add_lazy, with_sections

if TYPE_CHECKING:
    from cpartnr.protocol.agent import Agent
    from cpartnr.scene.models import Scene
    from cpartnr.sim.config import SimConfig
    from cpartnr.sim.outcome import EpisodeOutcome
    from cpartnr.tasks.models import Episode


def _pick_episode(episodes: list[Episode], episode_id: str | None, path: Path) -> Episode:
    from cpartnr.errors import InputFileError, UnknownNameError

    if episode_id is None:
        if len(episodes) == 1:
            return episodes[0]
        raise InputFileError(
            path, "", f"holds {len(episodes)} episodes; choose one with --episode-id"
        )
    for episode in episodes:
        if episode.episode_id == episode_id:
            return episode
    raise UnknownNameError(f"episode {episode_id!r} is not in {path}")


def _print_tables(outcome: EpisodeOutcome) -> None:
    from rich.markup import escape
    from rich.table import Table

    console = output.console()
    actions = Table(title=f"{outcome.episode_id} ({outcome.condition})")
    for column in ("agent", "action", "start", "end", "observation"):
        actions.add_column(column)
    for a in outcome.actions:
        actions.add_row(
            a.agent, escape(a.action), str(a.start_step), str(a.end_step), escape(a.observation)
        )
    console.print(actions)
    if outcome.messages:
        messages = Table(title="messages")
        for column in ("sender", "step", "text", "delivered to", "feedback"):
            messages.add_column(column)
        for msg in outcome.messages:
            messages.add_row(
                msg.sender,
                str(msg.step),
                escape(msg.text),
                ", ".join(msg.delivered_to),
                escape(msg.feedback),
            )
        console.print(messages)
    m = outcome.metrics
    cycles = ", ".join(f"{k} {v}" for k, v in m.planning_cycles.items())
    console.print(
        f"success {m.success}, percent_complete {m.percent_complete:.2f}, "
        f"sim_steps {m.sim_steps}{' (truncated)' if m.truncated else ''}, planning cycles: {cycles}"
    )


def play(
    scene: Path = typer.Option(..., "--scene", help="The scene JSON file."),
    episodes: Path = typer.Option(..., "--episodes", help="The episodes JSONL file."),
    episode_id: str | None = typer.Option(
        None, "--episode-id", help="Which episode (default: the only one)."
    ),
    robot: Path | None = typer.Option(
        None, "--robot", help="Action script of agent_0 (the robot), or 'browser' (a person)."
    ),
    human: Path | None = typer.Option(
        None, "--human", help="Action script of agent_1 (the human), or 'browser' (a person)."
    ),
    host: str = typer.Option("127.0.0.1", "--host", help="Address of the browser's page."),
    port: int = typer.Option(8765, "--port", help="Port of the browser agent's page."),
    as_json: bool = typer.Option(False, "--json", help="Print the outcome as one JSON object."),
    save_events: Path | None = typer.Option(
        None,
        "--save-events",
        help="Write the event log here (a .jsonl file), or a run directory for cpartnr view.",
    ),
    given: Given | None = None,
) -> None:
    """Play one episode from action scripts and print what happened."""
    from cpartnr.errors import InputFileError
    from cpartnr.scene.models import load_scene
    from cpartnr.sim.engine import play_episode
    from cpartnr.tasks.dataset import check_episode, load_episode_lines

    assert given is not None
    from cpartnr.sim.config import SimConfig

    config = given.model("sim", SimConfig)
    the_scene = load_scene(scene)
    lines = load_episode_lines(episodes)
    episode = _pick_episode([e for _, e in lines], episode_id, episodes)
    if episode.scene_id != the_scene.scene_id:
        raise InputFileError(
            episodes,
            "scene_id",
            f"episode {episode.episode_id!r} is for scene {episode.scene_id!r}, "
            f"not {the_scene.scene_id!r}",
        )
    check_episode(the_scene, episode, episodes, next(n for n, e in lines if e is episode))
    agents: dict[str, Agent] = {
        agent_id: _agent(agent_id, path, host, port)
        for agent_id, path in (("agent_0", robot), ("agent_1", human))
        if path is not None
    }
    outcome = play_episode(
        the_scene, episode, agents, config, record_events=save_events is not None
    )
    if save_events is not None:
        _save_events(save_events, the_scene, episode, config, outcome)
    if as_json:
        typer.echo(json.dumps(outcome.to_dict(), indent=2, ensure_ascii=False))
    else:
        _print_tables(outcome)


def _save_events(
    path: Path, scene: Scene, episode: Episode, config: SimConfig, outcome: EpisodeOutcome
) -> None:
    """The event log as a .jsonl file, or as a run directory for ``cpartnr view``."""
    from cpartnr.errors import InputFileError

    if path.suffix != ".jsonl":
        from cpartnr.view.playdir import write_play_dir

        write_play_dir(path, scene, episode, config, outcome)
        return
    try:
        outcome.events.write_jsonl(path)
    except OSError as exc:
        raise InputFileError(path, "", f"cannot be written ({exc.strerror})") from None


BROWSER = "browser"


def _agent(agent_id: str, path: Path, host: str, port: int) -> Agent:
    """An action script's agent, or a person's (``browser``: cpartnr[web])."""
    from cpartnr.agents.script import ScriptAgent

    if str(path) == BROWSER:
        from cpartnr.agents import registry

        return registry.make(BROWSER, agent_id, host=host, port=port)
    return ScriptAgent(agent_id, path)


def _play() -> Callable[..., None]:
    """Play one episode from action scripts and print what happened."""
    from cpartnr.runner.config import PLAY_SIM

    return with_sections(play, [PLAY_SIM])


def register(app: typer.Typer) -> None:
    """Add ``play`` to the app."""
    add_lazy(app, "play", _play)
