"""``cpartnr tasks generate|verify|show|stats``: the datasets (schemas.md, issue 2).

Only typer is imported at module level; the generator, the dataset tools and the
evaluation are imported inside the commands so ``cpartnr --help`` stays fast.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import typer

if TYPE_CHECKING:
    from collections.abc import Callable

    from cpartnr.scene.models import Scene
    from cpartnr.tasks.models import Episode

STATE_WORDS = {
    "is_clean": ("clean", "dirty"),
    "is_filled": ("filled", "empty"),
    "is_powered_on": ("powered on", "powered off"),
}


def register(app: typer.Typer) -> None:
    """Add the ``tasks`` sub-app to the app."""
    tasks = typer.Typer(
        name="tasks",
        help="The datasets: generate, verify, show, stats.",
        no_args_is_help=True,
        add_completion=False,
    )
    tasks.command()(generate)
    tasks.command()(verify)
    tasks.command()(show)
    tasks.command()(stats)
    app.add_typer(tasks, name="tasks")


def generate(
    split: str = typer.Option(
        "val", help="Split name; the seeds of houses and episodes depend on it."
    ),
    seed: int = typer.Option(0, help="Seed of the whole split."),
    count: int = typer.Option(1000, help="Episodes to draw."),
    houses: int = typer.Option(12, help="Houses to build."),
    out: Path | None = typer.Option(None, help="Output folder (default: tasks/<split>)."),
    solvable: bool = typer.Option(False, help="Drop episodes the PDDL oracle cannot solve."),
) -> None:
    """Generate houses and episodes, deterministically, with a CHECKSUM file."""
    from rich.progress import Progress

    from cpartnr.errors import CpartnrError
    from cpartnr.paths import split_dir
    from cpartnr.tasks.generator.split import generate_split, write_split

    if count < 1 or houses < 1:
        raise CpartnrError("--count and --houses must be at least 1")
    keep = None
    if solvable:
        check = _oracle_check()

        def keep(scene: Scene, episode: Episode) -> bool:
            return check(scene, episode) is None

    target = out if out is not None else split_dir(split)
    with Progress(transient=True, disable=not sys.stderr.isatty()) as bar:
        job = bar.add_task(f"generating {split}", total=count)
        generated = generate_split(
            split, seed, count, houses, keep=keep, progress=lambda n: bar.update(job, completed=n)
        )
    write_split(generated, target)
    dropped = count - len(generated.episodes)
    note = f" ({dropped} unsolvable dropped)" if solvable else ""
    n_scenes, n_episodes = len(generated.scenes), len(generated.episodes)
    typer.echo(f"wrote {n_scenes} scenes and {n_episodes} episodes to {target}{note}")


def verify(
    path: str = typer.Argument("val", help="A dataset folder or a split name."),
    solvable: bool = typer.Option(False, help="Also solve every episode with the PDDL oracle."),
) -> None:
    """Check schemas, handles, relations, start states, affordances and checksums."""
    from cpartnr.tasks.dataset import resolve, verify_dataset

    problems = verify_dataset(path, _oracle_check() if solvable else None)
    for line in problems:
        typer.echo(line)
    if problems:
        typer.echo(f"{len(problems)} problem(s) in {resolve(path)}", err=True)
        raise typer.Exit(2)
    typer.echo(f"ok: {resolve(path)}")


def _oracle_check() -> Callable[[Scene, Episode], str | None]:
    """The oracle's solvability check (:func:`cpartnr.runner.oracle.solvability_check`).

    Raises:
        CpartnrError: the oracle is not available in this installation.
    """
    from cpartnr.errors import CpartnrError

    try:
        from cpartnr.runner.oracle import solvability_check

        return solvability_check()
    except ImportError:
        raise CpartnrError(
            "--solvable needs the PDDL oracle (cpartnr.planning.solve_episode),"
            " which is not available"
        ) from None


def show(
    episode_id: str = typer.Argument(..., help="An episode id, e.g. val_0042."),
    split: str = typer.Option("val", "--split", "--path", help="A split name or a dataset folder."),
) -> None:
    """One episode: instruction, evaluation in words, the house in brief."""
    from cpartnr.tasks.dataset import load_dataset

    dataset = load_dataset(split)
    episode = dataset.episode(episode_id)
    scene = dataset.scene_of(episode)
    typer.echo(f"{episode.episode_id} in {scene.scene_id} ({', '.join(episode.categories)})")
    typer.echo(f"Instruction: {episode.instruction}")
    typer.echo("Evaluation:")
    for line in _evaluation_lines(episode):
        typer.echo(f"  {line}")
    for line in _house_lines(scene, episode):
        typer.echo(line)


def _evaluation_lines(episode: Episode) -> list[str]:
    try:
        from cpartnr.tasks.describe import describe_evaluation
    except ImportError:  # the describe module may be absent from a partial checkout
        return [json.dumps(p.model_dump(mode="json")) for p in episode.evaluation.propositions]
    return describe_evaluation(episode.evaluation)


def _house_lines(scene: Scene, episode: Episode) -> list[str]:
    from cpartnr.scene.geometry import Geometry

    lines = [f"House {scene.scene_id}: {len(scene.rooms)} rooms, {len(scene.doors)} doors"]
    for room in scene.rooms:
        parts = []
        for fid in scene.furniture_of_room[room.id]:
            f = scene.furniture_by_id[fid]
            tags = ["faucet"] * f.has_faucet
            if f.articulated:
                tags.append("open" if episode.open.get(fid, False) else "closed")
            parts.append(fid + (f" [{', '.join(tags)}]" if tags else ""))
        lines.append(f"  {room.id} ({room.width:g} x {room.depth:g} m): {', '.join(parts)}")
    lines.append("Objects:")
    for obj in episode.objects:
        states = [STATE_WORDS[k][0 if v else 1] for k, v in sorted(obj.states.items())]
        rel = "on" if obj.relation == "on" else "in"
        where = f"{rel} {obj.furniture} ({scene.furniture_by_id[obj.furniture].room})"
        lines.append(f"  {obj.id}: {where}" + (f"; {', '.join(states)}" if states else ""))
    geometry = Geometry(scene)
    roles = {"agent_0": "robot", "agent_1": "human"}
    for agent, p in sorted(episode.agents.items()):
        role = roles[agent]
        lines.append(
            f"Agent {agent} ({role}) starts in {geometry.room_of((p.x, p.y))} at ({p.x}, {p.y})"
        )
    return lines


def stats(
    path: str = typer.Argument("val", help="A dataset folder or a split name."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Counts per category, rooms and objects."""
    from cpartnr.tasks.dataset import dataset_stats, load_dataset

    data = dataset_stats(load_dataset(path))
    if as_json:
        typer.echo(json.dumps(data, indent=2))
        return
    typer.echo(f"{data['path']}: {data['scenes']} scenes, {data['episodes']} episodes")
    counts = data["categories"]
    shares = data["shares"]
    assert isinstance(counts, dict) and isinstance(shares, dict)
    for name, n in counts.items():
        typer.echo(f"  {name:<16} {n:>6}  {100 * shares[name]:5.1f}%")
    for key in ("rooms", "furniture", "objects", "propositions"):
        block = data[key]
        assert isinstance(block, dict)
        spread = next(iter(block.values()))
        typer.echo(
            f"  {key} per {'scene' if key in ('rooms', 'furniture') else 'episode'}: "
            f"{spread['min']}-{spread['max']}, mean {spread['mean']}"
        )
