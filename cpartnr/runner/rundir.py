"""The run directory (schemas.md, "A run directory"): run.json, results.jsonl, event logs.

``results.jsonl`` gets one line per finished episode and condition, written and flushed
to the operating system as each finishes, so a ``kill -9`` loses at most the episodes in
flight. It is fsynced at most once a second and on close: a power loss may cost the last
second's lines, never a line half written (resume drops a truncated last line). On
``--resume`` the existing lines are read back: a truncated last line (the kill came in
the middle of a write) is dropped, lines with ``status: error`` are dropped so that those
episodes run again, and the rest are skipped by their key (episode, condition, agents).
A resume whose configuration differs from ``run.json`` in anything that can change a
result (:func:`cpartnr.runner.resume_key.resume_key`) is refused; one that changes only
the rest (LLM servers, in-flight limit, timeouts, workers, executor, shard) runs, and its
entry in ``resumed`` lists what it changed.
"""

from __future__ import annotations

import datetime as dt
import json
import math
import os
import platform
import re
import subprocess
import time
from collections.abc import Iterable, Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, overload

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from cpartnr.errors import (
    ConfigMismatchError,
    CpartnrError,
    InputFileError,
    redact_json_text,
    redact_tree,
)
from cpartnr.io import SafeId, id_problem, inside
from cpartnr.io import write_atomic as _write_atomic
from cpartnr.runner.lock import RunLock, held
from cpartnr.runner.records import ResultRecord
from cpartnr.runner.resume_key import differences, resume_key
from cpartnr.sim.events import EVENTS_VERSION

if TYPE_CHECKING:
    from cpartnr.jsontypes import JSONObject, JSONValue
    from cpartnr.scene.models import Scene
    from cpartnr.tasks.models import Episode

RUN_FILE = "run.json"
RESULTS_FILE = "results.jsonl"
EVENTS_DIR = "episodes"
DATASET_DIR = "dataset"
"""The houses and tasks a run's event logs play in (written with the event logs), so a
copied run directory can be viewed anywhere."""
_PACKAGES = ("cpartnr", "pydantic", "simpy", "networkx", "typer", "rich", "httpx")
FSYNC_INTERVAL_S = 1.0
"""How often results.jsonl is synced to disk (every line is flushed at once)."""
_SECRET = re.compile(r"(key|token|secret|password|passwd)", re.IGNORECASE)

Key = tuple[str, str, str] | tuple[str, str, str, int]


@overload
def jsonable(value: Mapping[str, str]) -> dict[str, str]: ...
@overload
def jsonable(value: Mapping[str, object]) -> JSONObject: ...
@overload
def jsonable(value: object) -> JSONValue: ...
def jsonable(value: object) -> object:
    """A config value as plain JSON (infinite floats become the string ``"inf"``).

    Anything else that is not JSON (a model, an enum) becomes what pydantic's JSON mode
    makes of it, as run.json's writer would.
    """
    return _plain(value)


def _plain(value: object) -> JSONValue:
    if isinstance(value, float) and math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if value is None or isinstance(value, str | int | float | bool):
        return value
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    from pydantic_core import to_jsonable_python

    plain: JSONValue = to_jsonable_python(value)
    return plain


def _redacted(config: Mapping[str, object]) -> JSONObject:
    """A config as plain JSON with its secrets hidden (:func:`~cpartnr.errors.redact_tree`)."""
    return redact_tree(jsonable(dict(config)))


def redact_argv(argv: Sequence[str]) -> list[str]:
    """The command line with anything that looks like a secret replaced by ``***``."""
    out: list[str] = []
    hide_next = False
    for arg in argv:
        if hide_next:
            out.append("***")
            hide_next = False
            continue
        if arg.startswith("--") and _SECRET.search(arg):
            if "=" in arg:
                out.append(arg.split("=", 1)[0] + "=***")
            else:
                out.append(arg)
                hide_next = True
            continue
        # A JSON value (--llm-extra) loses its secret fields; any other is scrubbed.
        out.append(redact_json_text(arg))
    return out


def versions() -> dict[str, str]:
    """Python and the versions of the packages that shape a run."""
    out = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def git_commit() -> str | None:
    """The commit of the source checkout cpartnr runs from (None outside a git checkout)."""
    here = Path(__file__).resolve().parent
    try:
        done = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() or None if done.returncode == 0 else None


def _now() -> str:
    return dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


class Resumed(BaseModel):
    """One resume of a run."""

    at: str
    command: list[str]
    changed: dict[str, object] = Field(default_factory=dict)
    """What this resume ran with that run.json's ``config`` and ``options`` do not say:
    dotted path -> value (only options that cannot change a result line differ)."""


class RunRecord(BaseModel):
    """``run.json``: what made a run directory (schemas.md, "A run directory").

    Unknown keys (from another version) are kept as they are when a resume rewrites it.
    """

    model_config = ConfigDict(extra="allow")

    run_id: SafeId
    """The run's id (the directory's name)."""
    config: dict[str, object]
    """The configuration a resume must repeat (the results depend on it)."""
    options: dict[str, object] | None = None
    """Every option in force (also workers, save_events, out), so that runs can be told apart."""
    dataset_checksum: str
    """The checksum of the dataset the episodes come from."""
    versions: dict[str, str] = Field(default_factory=dict)
    """Python and the packages that shape a run."""
    git_commit: str | None = None
    """The commit of the source checkout, if any."""
    started_at: str = ""
    """When the run began (UTC, ISO 8601)."""
    command: list[str] = Field(default_factory=list)
    """The command line, secrets redacted."""
    resumed: list[Resumed] = Field(default_factory=list)
    """Each resume: when, and its command line."""
    events_version: int | None = None
    """The event log version its episodes' logs were written in (None: before version 2)."""

    def write(self, path: Path) -> None:
        """Write atomically as indented JSON."""
        data = self.model_dump(mode="json", exclude_none=False)
        if not self.resumed:
            data.pop("resumed")
        if self.options is None:
            data.pop("options")
        write_atomic(path, json.dumps(data, indent=2) + "\n")


def _first_difference(old: object, new: object, where: str = "") -> str | None:
    if isinstance(old, dict) and isinstance(new, dict):
        for key in sorted(set(old) | set(new)):
            found = _first_difference(
                old.get(key), new.get(key), f"{where}.{key}" if where else key
            )
            if found is not None:
                return found
        return None
    if old != new:
        return f"{where or 'config'}: {json.dumps(old)} then, {json.dumps(new)} now"
    return None


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a synced temporary file, so a kill leaves old or new.

    The path must lie inside its folder once resolved (:func:`cpartnr.io.inside`).

    Raises:
        WriteError: the file cannot be written, or a link would send it elsewhere.
    """
    _write_atomic(inside(path.parent, path.name), text)


def run_id_of(root: Path) -> str:
    """The run id of a run directory: its name, which must be a safe id.

    Raises:
        CpartnrError: the name is not a safe id.
    """
    name = root.name or root.resolve().name
    problem = id_problem(name)
    if problem is not None:
        raise CpartnrError(f"{root}: the run directory's name {problem}; choose another --out")
    return name


class RunDir:
    """An open run directory: finished keys, and an append-only results file.

    Use :meth:`open`; then :meth:`append` one JSON line per finished task and
    :meth:`close` at the end (also a context manager).
    """

    def __init__(self, path: Path, run_id: str, records: list[ResultRecord]) -> None:
        self.path = path
        self.run_id = run_id
        self.records = records
        self._fh = inside(path, RESULTS_FILE).open("a", encoding="utf-8", newline="\n")
        self._synced = time.monotonic()

    @property
    def results_path(self) -> Path:
        """``results.jsonl``."""
        return self.path / RESULTS_FILE

    @property
    def events_dir(self) -> Path:
        """``episodes/``: one folder per condition."""
        return self.path / EVENTS_DIR

    @classmethod
    def open(
        cls,
        path: Path | str,
        config: Mapping[str, object],
        *,
        resume: bool,
        dataset_checksum: str,
        command: Sequence[str] = (),
        options: Mapping[str, object] | None = None,
    ) -> RunDir:
        """Create a run directory, or reopen one to resume it.

        ``config`` is what a resume must repeat; ``options`` (every option in force) is
        recorded at creation and not compared.

        Raises:
            CpartnrError: the directory already holds a run and ``resume`` is off.
            ConfigMismatchError: ``resume`` with a configuration other than run.json's.
            InputFileError: run.json or a results line (other than a cut last one) is broken.
        """
        root = Path(path)
        run_id = run_id_of(root)
        run_file = inside(root, RUN_FILE)
        inside(root, RESULTS_FILE)  # a link planted there is refused before it is read
        # Secrets (an api_key in --llm-extra, a header) never reach run.json: the resume
        # check compares the redacted forms.
        wanted = _redacted(config)
        hidden = None if options is None else _redacted(options)
        if run_file.exists():
            if not resume:
                raise CpartnrError(
                    f"{root} already holds a run; "
                    "pass --resume to finish it or choose another --out"
                )
            meta = _read_run_json(run_file)
            diff = _first_difference(
                {"config": resume_key(meta.config), "dataset_checksum": meta.dataset_checksum},
                {"config": resume_key(wanted), "dataset_checksum": dataset_checksum},
            )
            if diff is not None:
                raise ConfigMismatchError(
                    f"{root} was made with a different configuration ({diff}); "
                    "resume with the same options or choose another --out"
                )
            now: JSONObject = {"config": wanted, "options": hidden or {}}
            changed = differences({"config": meta.config, "options": meta.options or {}}, now)
            if hidden is None:
                changed = {k: v for k, v in changed.items() if not k.startswith("options.")}
            meta.resumed.append(Resumed(at=_now(), command=redact_argv(command), changed=changed))
            meta.write(run_file)
            return cls(root, meta.run_id, load_results(root / RESULTS_FILE))
        if (root / RESULTS_FILE).exists():
            raise CpartnrError(
                f"{root} has a {RESULTS_FILE} but no {RUN_FILE}; choose another --out"
            )
        root.mkdir(parents=True, exist_ok=True)
        RunRecord(
            run_id=run_id,
            config=dict(wanted),
            options=None if hidden is None else dict(hidden),
            dataset_checksum=dataset_checksum,
            versions=versions(),
            git_commit=git_commit(),
            started_at=_now(),
            command=redact_argv(command),
            events_version=EVENTS_VERSION,
        ).write(run_file)
        return cls(root, run_id, [])

    def finished(self) -> set[Key]:
        """Keys (episode, condition, agents) that already have an ``ok`` line."""
        return {r.key for r in self.records if r.status == "ok"}

    def append(self, line: str) -> None:
        """Append one record line, flushed before returning (a process kill keeps it).

        An fsync per line cost about 4 ms here, more than an episode; syncing once a
        second bounds what a power loss can take.
        """
        self._fh.write(line.rstrip("\n") + "\n")
        self._fh.flush()
        now = time.monotonic()
        if now - self._synced >= FSYNC_INTERVAL_S:
            os.fsync(self._fh.fileno())
            self._synced = now

    def close(self) -> None:
        """Sync and close the results file."""
        if not self._fh.closed:
            self._fh.flush()
            os.fsync(self._fh.fileno())
            self._fh.close()

    def __enter__(self) -> RunDir:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _read_run_json(path: Path) -> RunRecord:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise InputFileError(
            path, "", f"cannot be read as JSON ({exc.__class__.__name__})"
        ) from None
    if not isinstance(data, dict):
        raise InputFileError(path, "", "is not a JSON object")
    data.setdefault("run_id", path.parent.name)
    try:
        return RunRecord.model_validate(data)
    except ValidationError as exc:
        err = exc.errors(include_url=False)[0]
        where = ".".join(str(p) for p in err["loc"])
        raise InputFileError(path, where, err["msg"]) from None


def read_results(path: Path) -> tuple[list[tuple[ResultRecord, bytes]], bool]:
    """Parse results.jsonl: (record, its line) pairs, and whether the last line was cut off.

    Raises:
        InputFileError: a complete line that is not a valid record.
    """
    if not path.exists():
        return [], False
    lines = path.read_bytes().split(b"\n")
    cut = lines[-1] != b""
    records: list[tuple[ResultRecord, bytes]] = []
    for number, raw in enumerate(lines[:-1], start=1):
        if not raw.strip():
            continue
        try:
            records.append((ResultRecord.model_validate_json(raw), raw))
        except ValidationError as exc:
            reason = exc.errors(include_url=False)[0]["msg"]
            raise InputFileError(path, f"line {number}", reason) from None
    return records, cut


def load_results(path: Path) -> list[ResultRecord]:
    """Read results.jsonl for a resume, and repair it in place if needed.

    A cut last line is dropped; ``error`` lines are dropped (their episodes run again);
    of two lines with one key the first is kept. The file is rewritten atomically only
    when something was dropped.
    """
    records, cut = read_results(path)
    kept: list[tuple[ResultRecord, bytes]] = []
    seen: set[Key] = set()
    for record, raw in records:
        if record.status != "ok" or record.key in seen:
            continue
        seen.add(record.key)
        kept.append((record, raw))
    if cut or len(kept) != len(records):
        if not held(path.parent):
            # Rewrites happen only under the run lock: a caller that holds none takes it
            # and reads the file again (another writer may have appended meanwhile).
            with RunLock(path.parent):
                return load_results(path)
        write_atomic(path, "".join(raw.decode("utf-8") + "\n" for _, raw in kept))
    return [record for record, _ in kept]


def pending(keys: Iterable[Key], finished: set[Key]) -> list[Key]:
    """The keys still to run, in their order."""
    return [k for k in keys if k not in finished]


def save_dataset(root: Path, scenes: Iterable[Scene], episodes: Iterable[Episode]) -> None:
    """Write ``dataset/scenes/<id>.json`` and ``dataset/episodes.jsonl`` into a run directory.

    The viewer (``cpartnr view``) reads the houses from there first. Files already there
    are replaced.

    Raises:
        InputFileError: the folder cannot be written.
    """
    folder = root / DATASET_DIR
    inside(root, DATASET_DIR, "scenes")
    try:
        (folder / "scenes").mkdir(parents=True, exist_ok=True)
        for scene in scenes:
            text = scene.model_dump_json(indent=1) + "\n"
            _write_atomic(inside(root, DATASET_DIR, "scenes", f"{scene.scene_id}.json"), text)
        lines = "".join(episode.model_dump_json() + "\n" for episode in episodes)
        _write_atomic(inside(root, DATASET_DIR, "episodes.jsonl"), lines)
    except OSError as exc:
        raise InputFileError(folder, "", f"cannot be written ({exc.strerror})") from None
