"""The Python API: what the command line runs, callable from a script or a notebook.

``import cpartnr`` gives these functions lazily (importing the package stays fast):

- :func:`load_split`: a split's scenes and episodes.
- :func:`run_episode` (async) and :func:`play_episode`: one episode, agents by kind or
  agent objects; the result is the engine's :class:`~cpartnr.sim.outcome.EpisodeOutcome`.
- :func:`asweep` (async) and :func:`sweep`: ``cpartnr run`` into a run directory.
- :func:`load_results`, :func:`load_events`: a run directory as pandas frames.
- :func:`register_agent`: a new agent kind, by factory or ``"module:attr"``.

Keyword options are named like the command line's flags (``--view-radius`` is
``view_radius``; a field's own name works too) and are validated by the same models
(:mod:`cpartnr.runner.config`), so a bad value raises the same one-sentence
:class:`~cpartnr.errors.CpartnrError`. The blocking calls also work where this thread
already runs an event loop (Jupyter): the work then runs on a worker thread. A sweep that
fails before writing a result line leaves no run directory behind, unless the directory
existed before the call.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import dataclasses
import re
import time
from collections.abc import Awaitable, Callable, Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

from cpartnr.errors import CpartnrError, InputFileError

if TYPE_CHECKING:
    import pandas as pd

    from cpartnr.protocol.agent import Agent
    from cpartnr.protocol.conditions import Condition
    from cpartnr.runner.config import Section, SweepConfig
    from cpartnr.runner.episode import AgentResources
    from cpartnr.runner.sweep import SweepOutcome
    from cpartnr.sim.config import SimConfig
    from cpartnr.sim.outcome import EpisodeOutcome
    from cpartnr.tasks.dataset import Dataset

T = TypeVar("T")
_CUSTOM: set[str] = set()
"""Agent kinds registered through :func:`register_agent` (they may play sweeps)."""
_LIST_OPTIONS = ("episodes", "categories")
"""Comma-separated on the command line; a list here."""
EVENT_COLUMNS = ("episode_id", "condition", "seq", "step", "kind", "agent")
"""The leading columns of :func:`load_events`; each event's own fields follow."""


# --- running from sync code ---------------------------------------------------------


def run_sync(make: Callable[[], Awaitable[T]]) -> T:
    """Run a coroutine to its end from sync code, also inside a running event loop."""

    async def main() -> T:
        return await make()

    return blocking(lambda: asyncio.run(main()))


def blocking(func: Callable[[], T]) -> T:
    """Call ``func`` here, or on a worker thread when this thread runs an event loop."""
    try:
        asyncio.get_running_loop()
    except RuntimeError:
        return func()
    with concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="cpartnr-api") as pool:
        return pool.submit(func).result()


# --- datasets and episodes ----------------------------------------------------------


def load_split(split: str | Path = "val") -> Dataset:
    """A split under ``tasks/`` (``val``) or a dataset folder: scenes and episodes."""
    from cpartnr.tasks.dataset import load_dataset

    return load_dataset(split)


async def run_episode(
    episode_id: str,
    *,
    split: str | Path = "val",
    robot: str | Agent | None = "scripted",
    human: str | Agent | None = "scripted",
    robot_options: Mapping[str, object] | None = None,
    human_options: Mapping[str, object] | None = None,
    record_events: bool = True,
    **options: object,
) -> EpisodeOutcome:
    """Play one episode and return its outcome (metrics, actions, messages, event log).

    Args:
        episode_id: the episode.
        split: a split or a dataset folder.
        robot: agent_0: a registered kind, an agent object, or None (Done from the start).
        human: agent_1, the same way.
        robot_options: options of the robot kind's factory.
        human_options: options of the human kind's factory.
        record_events: keep the event log (``outcome.events``).
        **options: simulator options (``condition``, ``range``, ``seed``, ... as for
            ``cpartnr play``) and, for LLM agents, ``llm`` (``"local"`` or server URLs)
            and the LLM options (``model``, ``action_mode``, ...).

    Raises:
        CpartnrError: a bad option or name, in one sentence.
    """
    from cpartnr.protocol.agent import HUMAN, ROBOT
    from cpartnr.runner.config import LLM, PLAY_SIM, validated_as
    from cpartnr.runner.episode import AgentResources, AgentSpec, EpisodeSpec, play_spec
    from cpartnr.sim.config import SimConfig
    from cpartnr.sim.engine import run_episode as engine_run

    llm_names = _names({"llm": LLM})
    llm_values = {llm_names[k][1]: v for k, v in options.items() if k in llm_names}
    targets = options.pop("llm", None)
    sim_values = {k: v for k, v in options.items() if k not in llm_names}
    config = validated_as(SimConfig, PLAY_SIM, _flag_names(PLAY_SIM, sim_values))
    dataset = load_split(split)
    episode = dataset.episode(episode_id)
    specs = {ROBOT: (robot, robot_options), HUMAN: (human, human_options)}
    async with contextlib.AsyncExitStack() as stack:
        resources = AgentResources()
        if any(spec == "llm" for spec, _ in specs.values()):
            resources = await _open_llm(stack, targets, llm_values, config)
        if isinstance(robot, str) and isinstance(human, str):  # two kinds: one spec
            spec = EpisodeSpec(
                episode_id=episode_id,
                sim=config,
                robot=AgentSpec(robot, dict(robot_options or {})),
                human=AgentSpec(human, dict(human_options or {})),
            )
            scene = dataset.scene_of(episode)
            return await play_spec(spec, scene, episode, resources, record_events=record_events)
        agents = {
            aid: _agent(spec, aid, {**resources.options_for(spec, aid), **(opts or {})})
            if isinstance(spec, str)
            else spec
            for aid, (spec, opts) in specs.items()
            if spec is not None
        }
        return await engine_run(
            dataset.scene_of(episode), episode, agents, config, record_events=record_events
        )


def play_episode(
    episode_id: str,
    *,
    split: str | Path = "val",
    robot: str | Agent | None = "scripted",
    human: str | Agent | None = "scripted",
    robot_options: Mapping[str, object] | None = None,
    human_options: Mapping[str, object] | None = None,
    record_events: bool = True,
    **options: object,
) -> EpisodeOutcome:
    """:func:`run_episode` from sync code (also inside a running loop, e.g. Jupyter)."""

    def start() -> Awaitable[EpisodeOutcome]:
        return run_episode(
            episode_id, robot=robot, human=human, record_events=record_events,
            split=split, robot_options=robot_options, human_options=human_options, **options,
        )  # fmt: skip

    return run_sync(start)


async def _open_llm(
    stack: contextlib.AsyncExitStack,
    targets: object,
    values: Mapping[str, object],
    config: SimConfig,
) -> AgentResources:
    from cpartnr.llm.client import open_llm
    from cpartnr.runner.config import RUN, RunConfig, llm_options, validated_as
    from cpartnr.runner.episode import AgentResources

    listed = [targets] if isinstance(targets, str) else list(_iterable(targets))
    run = validated_as(RunConfig, RUN, {"agents": "llm", "llm": listed, "seed": config.seed})
    llm = llm_options(run, values)
    client = await stack.enter_async_context(open_llm(llm))
    return AgentResources(client, llm)


def _mapping(options: Mapping[str, object], key: str) -> Mapping[str, object]:
    """``options[key]`` as the options of an agent's factory (None: none).

    Raises:
        CpartnrError: it is not a mapping.
    """
    value = options.get(key)
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise CpartnrError(f"{key}: give a dict of options, not {type(value).__name__}")
    return {str(k): v for k, v in value.items()}


def _iterable(value: object) -> Iterable[object]:
    """A list or tuple as it is; anything else (None) as nothing."""
    return value if isinstance(value, list | tuple) else ()


def _agent(spec: str | Agent, agent_id: str, options: Mapping[str, object]) -> Agent:
    if not isinstance(spec, str):
        return spec
    from cpartnr.agents import registry

    return registry.make(spec, agent_id, **options)


# --- sweeps -------------------------------------------------------------------------


async def asweep(**options: object) -> SweepOutcome:
    """:func:`sweep` for async code: the sweep runs on a worker thread while the loop goes on."""
    return await asyncio.to_thread(_sweep, options)


def sweep(**options: object) -> SweepOutcome:
    """Play episodes x conditions into a run directory, as ``cpartnr run`` does.

    Options are the flags of ``cpartnr run`` (``split``, ``limit``, ``episodes``,
    ``categories``, ``robot``, ``human``, ``agents``, ``out``, ``resume``, ``workers``,
    ``save_events``, ``seed``, ``llm``, the simulator's and the LLM's options), and:

    - ``condition``: one condition, a list of them, or ``"all"`` (the five of ``ablate``);
    - ``robot_options``, ``human_options``: options of the agents' factories;
    - ``progress``: show a progress bar.

    ``robot``/``human``/``agents`` may also name a kind registered with
    :func:`register_agent`. The result's ``path`` is the run directory; read it with
    :func:`load_results`.

    Raises:
        CpartnrError: a bad option or name, in one sentence (before any directory is made).
    """
    return blocking(lambda: _sweep(options))


def _sweep(options: Mapping[str, object]) -> SweepOutcome:
    from cpartnr.runner.episode import AgentSpec
    from cpartnr.runner.sweep import SweepRequest
    from cpartnr.runner.sweep import sweep as run

    given = dict(options)
    extras = {k: given.pop(k, None) for k in ("robot_options", "human_options", "progress")}
    cfg, conditions, custom = _sweep_config(given)
    request = SweepRequest.of(cfg, conditions)
    robot = AgentSpec(custom.get("robot", request.robot.kind), _mapping(extras, "robot_options"))
    human = AgentSpec(custom.get("human", request.human.kind), _mapping(extras, "human_options"))
    request = dataclasses.replace(request, robot=robot, human=human)
    out = Path(cfg.run.out or Path("runs") / f"sweep-{time.strftime('%Y%m%d-%H%M%S')}")
    command = ["cpartnr.sweep", *(f"{k}={v!r}" for k, v in options.items())]
    progress = None
    if extras["progress"]:
        from cpartnr.runner.progress import RichProgress

        progress = RichProgress("sweep")
    # A start that fails leaves no run directory: the sweep's no_half_run removes it.
    return run(request, out, resume=cfg.run.resume, command=command, progress=progress, options=cfg)


def _sweep_config(
    given: dict[str, object],
) -> tuple[SweepConfig, tuple[Condition, ...], dict[str, str]]:
    """The validated options, the conditions, and the roles played by registered kinds."""
    from cpartnr.protocol.conditions import CONDITIONS, as_condition
    from cpartnr.runner.config import LLM, RUN, SIM, sweep_config, validated

    custom = {r: str(given.pop(r)) for r in ("robot", "human", "agents") if given.get(r) in _CUSTOM}
    if "agents" in custom:
        kind = custom.pop("agents")
        custom = {"robot": kind, "human": kind, **custom}
    conditions: tuple[Condition, ...] = ()
    condition = given.pop("condition", None)
    if condition is not None:
        listed = [condition] if isinstance(condition, str) else list(_iterable(condition))
        for name in listed if listed != ["all"] else ():
            validated(SIM, {"condition": name})  # the flag's one-sentence error
        conditions = (
            CONDITIONS if listed == ["all"] else tuple(as_condition(str(c)) for c in listed)
        )
        if not conditions:
            raise CpartnrError("condition: give at least one condition")
    sections = {"run": RUN, "sim": SIM, "llm": LLM}
    names = _names(sections)
    values: dict[str, dict[str, object]] = {key: {} for key in sections}
    for key, value in given.items():
        if value is None:
            continue
        if key not in names:
            known = ", ".join(sorted({*names, "condition", "robot_options", "human_options"}))
            raise CpartnrError(f"unknown option {key!r}; the options are: {known}")
        section, field = names[key]
        if field in _LIST_OPTIONS and not isinstance(value, str):
            value = ",".join(map(str, _iterable(value)))
        elif field == "llm" and isinstance(value, str):
            value = [value]
        values[section][field] = value
    if conditions:
        values["sim"]["condition"] = conditions[0]
    cfg = sweep_config(values, sections)
    return cfg, conditions or (cfg.sim.condition,), custom


def _names(sections: Mapping[str, Section]) -> dict[str, tuple[str, str]]:
    """Keyword -> (section, field): each field by its flag's name and by its own."""
    out: dict[str, tuple[str, str]] = {}
    for key, section in sections.items():
        for name in section.fields():
            out[name] = (key, name)
            out.setdefault(section.flag_name(name)[2:].replace("-", "_"), (key, name))
    return out


def _flag_names(section: Section, values: Mapping[str, object]) -> dict[str, object]:
    """Keywords named like flags turned into the section's field names."""
    names = _names({section.key: section})
    return {names[k][1] if k in names else k: v for k, v in values.items()}


# --- run directories ----------------------------------------------------------------


def load_results(run_dir: Path | str) -> pd.DataFrame:
    """A run's ``results.jsonl``: one row per episode x condition x agents."""
    from cpartnr.report.load import load_results as load

    return load(run_dir)


def load_events(
    run_dir: Path | str, *, episode_id: str | None = None, condition: str | None = None
) -> pd.DataFrame:
    """A run's event logs as one long frame: one row per event, in each episode's order.

    Columns: :data:`EVENT_COLUMNS` (``seq`` is the event's place in its episode's log,
    ``agent`` the agent it concerns: the sender of a message, the actor of a satisfied
    proposition), then every field of the events (empty where a kind lacks it).

    Raises:
        InputFileError: no run directory there, or one without event logs (the run needs
            ``save_events=True``).
    """
    import pandas as pd

    from cpartnr.report.load import read_events
    from cpartnr.runner.rundir import EVENTS_DIR

    root = Path(run_dir)
    if not root.is_dir():
        raise InputFileError(root, "", "no such run directory")
    folder = root / EVENTS_DIR
    paths = sorted(folder.glob("*/*.jsonl")) if folder.is_dir() else []
    if not paths:
        raise InputFileError(root, "", "holds no event logs; run with save_events=True")
    rows: list[dict[str, object]] = []
    for path in paths:
        cond, episode = path.parent.name, path.stem
        if (condition is not None and cond != condition) or (
            episode_id is not None and episode != episode_id
        ):
            continue
        for seq, event in enumerate(read_events(path)):
            agent = event.get("agent", event.get("sender", event.get("actor")))
            head = {"episode_id": episode, "condition": cond, "seq": seq, "agent": agent}
            rows.append({**head, **event})
    columns = list(EVENT_COLUMNS)
    for row in rows:
        columns.extend(k for k in row if k not in columns)
    return pd.DataFrame(rows, columns=columns)


# --- agent kinds --------------------------------------------------------------------


def register_agent(name: str, factory: str | Callable[..., Agent]) -> None:
    """Register an agent kind: ``factory(agent_id, **options)`` makes one agent.

    ``factory`` is a callable or a ``"module:attr"`` entry point (imported when an agent
    of the kind is made). A kind registered here may also play :func:`sweep`. Registering
    a callable again under the same name replaces it (re-running a notebook cell).

    Raises:
        CpartnrError: the name is taken by another kind, or the entry point is malformed.
    """
    from cpartnr.agents import registry

    if not re.fullmatch(r"[A-Za-z_][\w.-]*", name):
        raise CpartnrError(f"agent kind {name!r}: use letters, digits, '_', '.' or '-'")
    if callable(factory):
        attr = "_agent_" + re.sub(r"\W", "_", name)
        globals()[attr] = factory
        factory = f"{__name__}:{attr}"
        if name in _CUSTOM and name in registry.kinds():
            return
    try:
        registry.register(name, factory)
    except ValueError as exc:
        raise CpartnrError(str(exc)) from None
    _CUSTOM.add(name)


__all__ = [
    "asweep",
    "load_events",
    "load_results",
    "load_split",
    "play_episode",
    "register_agent",
    "run_episode",
    "sweep",
]
