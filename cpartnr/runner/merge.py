"""Merging the run directories of one sweep's shards into one run directory.

:func:`merge` checks that the runs are parts of one sweep (their configurations agree
once the options that cannot change results and the selection are left out, see
:mod:`cpartnr.runner.resume_key`: shards, but also a pilot and the run that grew from it,
or runs of other episodes or conditions), then writes a new run directory: the result lines of
every part (a key seen twice is kept once, and two copies that disagree on anything but
their wall time and run id stop the merge), the event logs, and a run.json made from the
first part's with the shard removed, every part's conditions, and what each part
selected under ``merged_from``. The result lines get the merged run's id, the id a
resume of the merged directory writes too. The sources are only read.
"""

from __future__ import annotations

import datetime as dt
import json
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from pydantic import ValidationError

from cpartnr.errors import ConfigMismatchError, CpartnrError, InputFileError
from cpartnr.io import inside
from cpartnr.jsontypes import as_list, as_object
from cpartnr.runner.lock import RunLock
from cpartnr.runner.records import ResultRecord
from cpartnr.runner.resume_key import first_difference, resume_key, without_shard
from cpartnr.runner.rundir import EVENTS_DIR, RESULTS_FILE, RUN_FILE, run_id_of, write_atomic

if TYPE_CHECKING:
    from cpartnr.jsontypes import JSONObject

IGNORED_FIELDS = ("wall_s", "run_id")
"""Fields two copies of one result line may differ in (timing, and the directory's id)."""

Key = tuple[str, str, str] | tuple[str, str, str, int]


class MergeConflictError(CpartnrError):
    """Two runs hold different results for one (episode, condition, agents)."""


@dataclass(frozen=True)
class MergeOutcome:
    """What a merge wrote."""

    path: Path
    lines: int
    duplicates: int
    event_logs: int


def read_run(path: Path) -> JSONObject:
    """A part's run.json (it must hold ``config``).

    Raises:
        InputFileError: no run.json, not JSON, or no ``config`` object.
    """
    file = path / RUN_FILE
    if not file.is_file():
        raise InputFileError(file, "", "no such file (is this a run directory?)")
    try:
        data = json.loads(file.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise InputFileError(
            file, "", f"cannot be read as JSON ({exc.__class__.__name__})"
        ) from None
    if not isinstance(data, dict) or not isinstance(data.get("config"), dict):
        raise InputFileError(file, "config", "is missing or not an object")
    return data


def result_lines(path: Path) -> list[JSONObject]:
    """A part's complete, valid result lines as dicts (a cut last line is left out).

    Raises:
        InputFileError: a complete line that is not a valid record.
    """
    file = path / RESULTS_FILE
    if not file.exists():
        return []
    raw = file.read_bytes().split(b"\n")
    out: list[JSONObject] = []
    for number, line in enumerate(raw[:-1], start=1):
        if not line.strip():
            continue
        try:
            ResultRecord.model_validate_json(line)
        except ValidationError as exc:
            reason = exc.errors(include_url=False)[0]["msg"]
            raise InputFileError(file, f"line {number}", reason) from None
        out.append(json.loads(line))
    return out


def check_parts(runs: Sequence[tuple[Path, JSONObject]]) -> None:
    """Refuse runs that are not parts of one sweep.

    Raises:
        ConfigMismatchError: two configurations (or dataset checksums) differ.
    """
    first_path, first = runs[0]
    want = resume_key(as_object(first["config"]))
    for path, meta in runs[1:]:
        diff = first_difference(want, resume_key(as_object(meta["config"])))
        if diff is None and "dataset_checksum" in first and "dataset_checksum" in meta:
            diff = first_difference(first["dataset_checksum"], meta["dataset_checksum"], "dataset")
        if diff is not None:
            raise ConfigMismatchError(
                f"{path} and {first_path} are not parts of one sweep ({diff}); "
                "merge only runs of one configuration"
            )


def _key(line: JSONObject) -> Key:
    ids = (str(line["episode_id"]), str(line["condition"]), str(line["agents"]))
    sample = line.get("sample")
    if sample is None or isinstance(sample, list | dict):  # validated: a number if there
        return ids
    return (*ids, int(sample))


def _comparable(line: JSONObject) -> JSONObject:
    return {k: v for k, v in line.items() if k not in IGNORED_FIELDS}


def merge_lines(
    parts: Sequence[tuple[Path, list[JSONObject]]],
) -> tuple[list[JSONObject], int]:
    """The lines of every part, each key once; returns them and the duplicates dropped.

    An ``ok`` line replaces an earlier ``error`` line of its key (the error would run again
    on a resume anyway); two ``ok`` lines must agree on everything but wall time and run id.

    Raises:
        MergeConflictError: two ``ok`` lines of one key disagree.
    """
    kept: dict[Key, tuple[Path, JSONObject]] = {}
    duplicates = 0
    for path, lines in parts:
        for line in lines:
            key = _key(line)
            seen = kept.get(key)
            if seen is None:
                kept[key] = (path, line)
                continue
            duplicates += 1
            old_path, old = seen
            if old.get("status") != "ok":
                kept[key] = (path, line)
            elif line.get("status") == "ok" and _comparable(old) != _comparable(line):
                diff = first_difference(_comparable(old), _comparable(line))
                raise MergeConflictError(
                    f"{old_path} and {path} disagree on {'/'.join(map(str, key))} ({diff}); "
                    "they are not shards of one deterministic sweep"
                )
    return [line for _, line in kept.values()], duplicates


def copy_events(sources: Sequence[Path], out: Path) -> int:
    """Copy every event log (``episodes/<condition>/<id>.jsonl``); the first copy wins."""
    copied = 0
    for src in sources:
        root = src / EVENTS_DIR
        if not root.is_dir():
            continue
        for log in sorted(root.glob("*/*.jsonl")):
            # Checked inside the merged run directory: a planted link is refused.
            dest = inside(out, EVENTS_DIR, log.parent.name, log.name)
            if dest.exists() or dest.is_symlink():
                continue
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(log, dest)
            copied += 1
    return copied


def merged_meta(
    runs: Sequence[tuple[Path, JSONObject]], run_id: str, command: Sequence[str]
) -> JSONObject:
    """The merged run.json: the first part's, with the shard gone and the parts listed."""
    meta = dict(runs[0][1])
    meta.pop("resumed", None)
    meta["run_id"] = run_id
    config = meta["config"] = as_object(without_shard(as_object(meta["config"])))
    options = meta.get("options")
    if isinstance(options, dict) and isinstance(run := options.get("run"), dict):
        meta["options"] = {**options, "run": {**run, "shard": None}}
    meta["started_at"] = dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    meta["command"] = list(command)
    meta["merged_from"] = [
        {"path": str(p), "run_id": m.get("run_id", p.name), **_covers(as_object(m["config"]))}
        for p, m in runs
    ]
    conditions = [c for _, m in runs for c in as_list(as_object(m["config"]).get("conditions"))]
    if conditions:
        config["conditions"] = list(dict.fromkeys(conditions))
    return meta


def _covers(config: JSONObject) -> JSONObject:
    """What one part selected (its episodes, conditions, samples), for ``merged_from``."""
    return {k: config[k] for k in ("selection", "conditions", "samples") if k in config}


def merge(
    dirs: Sequence[Path | str], out: Path | str, *, command: Sequence[str] = ()
) -> MergeOutcome:
    """Merge the run directories ``dirs`` (shards of one sweep) into the new ``out``.

    Raises:
        CpartnrError: no directory given, or ``out`` already holds a run or is a source.
        InputFileError: a part without a valid run.json or with a broken result line.
        ConfigMismatchError: the parts are not of one sweep.
        MergeConflictError: two parts disagree on one result.
    """
    sources = [Path(d) for d in dirs]
    target = Path(out)
    if not sources:
        raise CpartnrError("merge needs at least one run directory")
    if any(s.resolve() == target.resolve() for s in sources):
        raise CpartnrError(f"--out {target} is one of the runs to merge; choose a new directory")
    if (target / RUN_FILE).exists() or (target / RESULTS_FILE).exists():
        raise CpartnrError(f"{target} already holds a run; choose another --out")
    runs = [(s, read_run(s)) for s in sources]
    check_parts(runs)
    lines, duplicates = merge_lines([(s, result_lines(s)) for s in sources])
    with RunLock(target):
        run_id = run_id_of(target)
        text = "".join(
            ResultRecord.model_validate({**line, "run_id": run_id}).model_dump_json() + "\n"
            for line in lines
        )
        write_atomic(target / RESULTS_FILE, text)
        logs = copy_events(sources, target)
        meta = merged_meta(runs, run_id, command)
        write_atomic(target / RUN_FILE, json.dumps(meta, indent=2) + "\n")
    return MergeOutcome(target, len(lines), duplicates, logs)
