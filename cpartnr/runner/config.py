"""The configuration of a command, declared once: pydantic models, their flags, a TOML file.

Every option of ``run``, ``ablate``, ``play`` and ``oracle`` is a field of one model:
:class:`~cpartnr.sim.config.SimConfig` (section ``sim``), :class:`~cpartnr.llm.options.LLMOptions`
(``llm``), :class:`RunConfig` (``run``) or :class:`OracleConfig` (``oracle``). A
:class:`Section` says which fields of its model a command exposes and under which flag
(``--`` and the field name with dashes, unless :attr:`Section.flags` says otherwise); the
field's description is the flag's help. :mod:`cpartnr.cli.options` turns sections into
command-line options; :func:`resolve` turns what the user gave back into validated models.
A new option is one field in one model.

``--config FILE.toml`` holds the same options, in one table per section, keyed by the
field name or the flag's name (``view_radius`` or ``view-radius``)::

    [run]
    split = "val"
    limit = 50
    [sim]
    range = inf
    [llm]
    model = "smollm2"

A flag given on the command line overrides the file; a key that is not an option of the
command is an error naming the file and the key. Tables of sections the command does not
take are ignored, so one file can serve every command. The options' meaning is in
``docs/semantics.md``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal, TypeVar

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from cpartnr.errors import CpartnrError
from cpartnr.runner.config_file import KNOWN_SECTIONS as KNOWN_SECTIONS
from cpartnr.runner.config_file import file_key_line, read_file
from cpartnr.runner.sections import Section as Section  # re-exported

if TYPE_CHECKING:
    from cpartnr.llm.options import LLMOptions
    from cpartnr.sim.config import SimConfig

M = TypeVar("M", bound=BaseModel)
Values = Mapping[str, object]
"""One section's options as given: field -> value."""

SWEEP_KINDS = ("scripted", "llm")
"""The built-in agent kinds that can play a sweep (the others need per-episode inputs)."""
NOT_SWEEP_KINDS = ("script", "oracle")
"""Registered kinds that cannot play a sweep: a script file or a plan per episode."""
SIM_PANEL = "Simulator"
LLM_PANEL = "LLM agents"
ORACLE_PANEL = "Oracle"


class RunConfig(BaseModel):
    """The run-level options of ``run`` and ``ablate``: what to play, by whom, where.

    Each field's docstring is its description, shown as the help of its flag.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, use_attribute_docstrings=True)

    agents: str = "scripted"
    """Kind of both agents: a registered kind or module:attr of a factory or Agent class."""
    robot: str | None = None
    """Kind of the robot (agent_0), for mixes: a kind or module:attr."""
    human: str | None = None
    """Kind of the human (agent_1), for mixes: a kind or module:attr."""
    robot_option: list[str] = Field(default_factory=list)
    """An option of the robot's factory as key=value (the value is JSON if it parses, else
    a string); repeat for several."""
    human_option: list[str] = Field(default_factory=list)
    """An option of the human's factory as key=value; repeat for several."""
    split: str = "val"
    """A split under tasks/ (val) or a dataset folder."""
    limit: int | None = Field(default=None, ge=1)
    """Only the first N selected episodes."""
    episodes: str | None = None
    """Comma-separated episode ids."""
    categories: str | None = None
    """Comma-separated categories (any of): spatial, temporal, ..."""
    seed: int = 0
    """The episodes' seed (message loss draws), also the LLM sampling seed."""
    out: Path | None = None
    """Run directory (default runs/<command>-<time>)."""
    workers: int | None = Field(default=None, ge=1)
    """Worker processes (default: the number of cores)."""
    resume: bool = False
    """Run only what results.jsonl lacks."""
    executor: Literal["auto", "ray"] = "auto"
    """auto: worker processes (LLM agents: one process); ray: Ray actors, see docs/scale.md."""
    ray_address: str | None = None
    """The Ray cluster of --executor ray, as host:port (default: start a local instance)."""
    shard: str | None = None
    """Play only shard K of N of the selection, as K/N (join the shards with cpartnr merge)."""
    save_events: bool | None = None
    """Write episodes/<condition>/<id>.jsonl (default: on for LLM agents only)."""
    llm: list[str] = Field(default_factory=list)
    """'local' (embedded server) or a server URL; repeat for several."""
    samples: int = Field(default=1, ge=1)
    """Play each episode K times with K LLM sampling seeds (lines carry 'sample' when K > 1)."""
    max_error_rate: float = Field(default=0.0, ge=0.0, le=1.0)
    """Exit 1 when the share of 'error' lines is above this (results are kept; --resume
    reruns them)."""
    progress_every: float = Field(default=30.0, gt=0.0)
    """Seconds between progress lines when stderr is not a terminal."""

    @field_validator("agents", "robot", "human")
    @classmethod
    def _sweep_kind(cls, kind: str | None) -> str | None:
        if kind is None or kind in SWEEP_KINDS:
            return kind
        from cpartnr.agents import registry

        if kind in NOT_SWEEP_KINDS or not (kind in registry.kinds() or ":" in kind):
            raise ValueError(
                f"kind {kind!r} cannot play a sweep; use one of {', '.join(sweep_kinds())} "
                "or module:attr of a factory"
            )
        return kind

    @field_validator("robot_option", "human_option")
    @classmethod
    def _key_values(cls, items: list[str]) -> list[str]:
        for item in items:
            key, sep, _ = item.partition("=")
            if not sep or not key.strip().isidentifier():
                raise ValueError(f"{item!r} is not key=value (the key a Python name)")
        return items

    @classmethod
    def field_help(cls, name: str) -> str:
        """More help for a field, known only at run time: the installed agent kinds."""
        if name != "agents":
            return ""
        return f"Installed kinds: {', '.join(sweep_kinds(with_source=True))}."

    @property
    def robot_options(self) -> dict[str, object]:
        """``--robot-option`` as a dict (values parsed as JSON where they parse)."""
        from cpartnr.agents.registry import parse_options

        return {**parse_options(self.robot_option)}

    @property
    def human_options(self) -> dict[str, object]:
        """``--human-option`` as a dict (values parsed as JSON where they parse)."""
        from cpartnr.agents.registry import parse_options

        return {**parse_options(self.human_option)}

    @property
    def robot_kind(self) -> str:
        """The robot's kind (``--robot``, else ``--agents``)."""
        return self.robot or self.agents

    @property
    def human_kind(self) -> str:
        """The human's kind (``--human``, else ``--agents``)."""
        return self.human or self.agents

    @property
    def uses_llm(self) -> bool:
        """Whether an LLM agent plays."""
        return "llm" in (self.robot_kind, self.human_kind)

    @property
    def episode_ids(self) -> tuple[str, ...]:
        """``episodes`` split at commas."""
        return split_list(self.episodes)

    @property
    def category_names(self) -> tuple[str, ...]:
        """``categories`` split at commas."""
        return split_list(self.categories)


class AblateConfig(RunConfig):
    """``ablate``'s run-level options: a sweep's, and what it adds after the sweep.

    Each field's docstring is its description, shown as the help of its flag.
    """

    oracle: bool = True
    """Add the oracle's row (in a --config file: oracle = false, or no_oracle = true)."""
    report: bool = True
    """Build the report at the end (in a --config file: report = false, or no_report = true)."""


class OracleConfig(BaseModel):
    """How ``oracle`` solves and replays episodes.

    Each field's docstring is its description, shown as the help of its flag.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, use_attribute_docstrings=True)

    planner: Literal["fast-downward", "pyperplan"] = "fast-downward"
    """The PDDL planner."""
    search: Literal["lama-first", "wastar", "lmcut"] = "lama-first"
    """Fast Downward's search: lama-first, wastar (cost-aware), or lmcut (optimal per stage)."""
    time_limit: float = Field(default=60.0, gt=0.0)
    """Seconds per episode, all stages together."""
    workers: int = Field(default=1, ge=1)
    """Worker processes."""
    out: Path | None = None
    """Run directory to add oracle results to."""
    cache: Path | None = None
    """Result cache folder (default: ``oracle/`` in cpartnr's cache folder, ~/.cache/cpartnr)."""
    no_cache: bool = False
    """Solve again; store nothing."""
    replay: bool = True
    """Replay each plan in the simulator."""
    executor: Literal["auto", "ray"] = "auto"
    """auto: this process or forked workers; ray: --workers Ray actors."""
    ray_address: str | None = None
    """The Ray cluster of --executor ray, as host:port (default: a local one)."""


def sweep_kinds(*, with_source: bool = False) -> list[str]:
    """The registered kinds that can play a sweep (an installed one with its package)."""
    from cpartnr.agents import registry

    out = []
    for kind in registry.kinds():
        if kind in NOT_SWEEP_KINDS:
            continue
        where = registry.source(kind)
        out.append(f"{kind} ({where})" if with_source and where != "cpartnr" else kind)
    return out


def split_list(text: str | None) -> tuple[str, ...]:
    """A comma-separated list, stripped, without empty parts."""
    return tuple(p.strip() for p in (text or "").split(",") if p.strip())


SIM = Section(
    "sim",
    "cpartnr.sim.config:SimConfig",
    SIM_PANEL,
    exclude=frozenset({"seed", "full_observability"}),
    flags={"full_observability": "--full-observability/--partial-observability"},
)
"""The simulator options of a sweep (the seed is ``run.seed``)."""
PLAY_SIM = SIM.with_(exclude=frozenset())
"""The simulator options of ``play``: all of them."""
LLM = Section(
    "llm",
    "cpartnr.llm.options:LLMOptions",
    LLM_PANEL,
    exclude=frozenset(
        {"urls", "local", "seed", "api_key_env", "context_chars", "backoff_s", "max_backoff_s"}
    ),
    flags={
        "urls": "--llm",
        "local": "--llm",
        "cache_path": "--cache",
        "no_cache": "--no-llm-cache",
        "prompts_dir": "--prompts",
        "timeout_s": "--llm-timeout",
        "max_retries": "--llm-retries",
        "server_wait_s": "--server-wait",
        "extra": "--llm-extra",
        "robot_urls": "--robot-llm",
        "human_urls": "--human-llm",
        "keep_cut_answers": "--llm-keep-cut-answers",
    },
)
"""The LLM options (the servers are ``run.llm``, the seed ``run.seed``)."""
RUN = Section(
    "run",
    "cpartnr.runner.config:RunConfig",
    flags={"resume": "--resume"},
    panels={"llm": LLM_PANEL},
    others=frozenset({"oracle", "report", "no_oracle", "no_report"}),
)
ORACLE = Section(
    "oracle",
    "cpartnr.runner.config:OracleConfig",
    flags={"no_cache": "--no-cache"},
)
ABLATE_RUN = RUN.with_(model_path="cpartnr.runner.config:AblateConfig", others=frozenset())
"""``ablate``'s run options: ``run``'s, and ``--oracle/--no-oracle``, ``--report/--no-report``."""
ABLATE_ORACLE = ORACLE.with_(file_only=True)
"""The ``[oracle]`` table of an ``ablate --config`` file: how its oracle row is solved."""


def merged(
    sections: Mapping[str, Section],
    given: Mapping[str, Values],
    file: Path | None,
) -> dict[str, dict[str, object]]:
    """Per section, the file's values overridden by those given on the command line."""
    from_file = read_file(file, sections) if file is not None else {}
    out: dict[str, dict[str, object]] = {}
    for key in sections:
        cli = {k: v for k, v in given.get(key, {}).items() if v is not None}
        out[key] = {**from_file.get(key, {}), **cli}
    return out


def validated(
    section: Section,
    values: Values,
    file: Path | None = None,
    cli: Values | None = None,
    build: Callable[..., BaseModel] | None = None,
) -> BaseModel:
    """``section.model(**values)``; a failure is one sentence naming the flag (or file key).

    Args:
        section: the section the values belong to.
        values: field -> value.
        file: the ``--config`` file the values not in ``cli`` came from.
        cli: the values given on the command line (the others are the file's).
        build: the constructor (the model by default).
    """
    try:
        return (build or section.model)(**values)
    except ValidationError as exc:
        err = exc.errors(include_url=False)[0]
        from cpartnr.runner.help_text import error_name

        name = error_name(section.model, err["loc"])
        msg = str(err["msg"]).removeprefix("Value error, ")
        if file is not None and cli is not None and name in values and name not in cli:
            where = file_key_line(file, section.key, name, section)
            raise CpartnrError(f"{where}: {section.key}.{name}: {msg}") from None
        where = section.flag_name(name) if name in section.field_infos() else name
        raise CpartnrError(f"{where}: {msg}") from None


def validated_as(
    kind: type[M],
    section: Section,
    values: Values,
    file: Path | None = None,
    cli: Values | None = None,
) -> M:
    """:func:`validated`, known to be a ``kind`` (the section's model)."""
    model = validated(section, values, file, cli)
    if not isinstance(model, kind):
        raise TypeError(f"section {section.key} is a {type(model).__name__}, not {kind.__name__}")
    return model


@dataclass(frozen=True)
class SweepConfig:
    """Every option of a sweep, validated: the run's, the simulator's, the LLM's.

    Attributes:
        run: the run-level options.
        sim: the simulator options (``seed`` is ``run.seed``; ``condition`` is ``run``'s
            one condition, or set per task by ``ablate``).
        llm: the LLM options (an :class:`~cpartnr.llm.options.LLMOptions`), or None when
            no LLM agent plays.
    """

    run: RunConfig
    sim: SimConfig
    llm: LLMOptions | None = None


def sweep_config(
    values: Mapping[str, Values],
    sections: Mapping[str, Section],
    file: Path | None = None,
    cli: Mapping[str, Values] | None = None,
) -> SweepConfig:
    """The validated sweep options from per-section values (see :func:`merged`).

    Raises:
        CpartnrError: a value is invalid (naming its flag), or the LLM side is missing.
    """
    from cpartnr.sim.config import SimConfig

    cli = cli or {}
    run = validated_as(RunConfig, sections["run"], values.get("run", {}), file, cli.get("run"))
    check_agents(run)
    sim_values = {**values.get("sim", {}), "seed": run.seed}
    sim = validated_as(SimConfig, sections["sim"], sim_values, file, cli.get("sim"))
    llm = None
    if run.uses_llm:
        llm = llm_options(run, values.get("llm", {}), sections["llm"], file, cli.get("llm"))
    elif values.get("llm") and "llm" in sections:
        # No LLM agent plays: the [llm] table is still checked (a typo found today, not
        # on the night an LLM run needs it).
        llm_options(run, values["llm"], sections["llm"], file, cli.get("llm"))
    return SweepConfig(run, sim, llm)


def check_agents(run: RunConfig) -> None:
    """Check that both agents' factories exist and take their options, before a sweep.

    Raises:
        CpartnrError: a kind cannot be loaded, or an option its factory does not take.
    """
    from cpartnr.agents import registry
    from cpartnr.protocol.agent import HUMAN, ROBOT
    from cpartnr.runner.episode import supplied_options

    for agent_id, kind, options, flag in (
        (ROBOT, run.robot_kind, run.robot_options, "--robot-option"),
        (HUMAN, run.human_kind, run.human_options, "--human-option"),
    ):
        try:
            registry.check_options(kind, options, supplied_options(kind), agent_id)
        except CpartnrError as exc:
            raise CpartnrError(f"{flag}: {exc}" if options else str(exc)) from None


def llm_options(
    run: RunConfig,
    values: Values,
    section: Section = LLM,
    file: Path | None = None,
    cli: Values | None = None,
) -> LLMOptions:
    """The LLM options: ``run.llm`` are the servers (``local`` or URLs), ``run.seed`` the seed.

    A sweep keeps its answers in the response cache (:func:`cpartnr.llm.cache.
    default_cache_path` unless ``--cache FILE``), so the same command run again replays
    them; ``--no-llm-cache`` asks the servers every time.

    Raises:
        CpartnrError: the LLM side is not installed, or a value is invalid.
    """
    try:
        from cpartnr.llm.options import LLMOptions
    except ImportError as exc:
        raise CpartnrError(f"LLM agents are not available in this installation ({exc})") from None
    given: dict[str, object] = {**values, "seed": run.seed}
    if "local" in run.llm:
        given["local"] = True
    urls = [t for t in run.llm if t != "local"]
    if urls:
        given["urls"] = urls
    options = validated_as(LLMOptions, section, given, file, cli)
    if options.cache_path is None and not options.no_cache:
        from cpartnr.llm.cache import default_cache_path

        options = options.model_copy(update={"cache_path": default_cache_path()})
    from cpartnr.agents.llm.context import strategy
    from cpartnr.agents.llm.prompt import with_pack

    strategy(options.context)  # a plugin that does not load is refused before the run
    return with_pack(options)
