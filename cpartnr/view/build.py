"""Writing views: one episode's page, or a run's index with a page per logged episode."""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

from cpartnr.errors import CpartnrError, InputFileError, UnknownNameError
from cpartnr.io import write_atomic
from cpartnr.view.episode import episode_data
from cpartnr.view.html import page
from cpartnr.view.index import index_data
from cpartnr.view.source import RunSource

VIEW_DIR = "view"
INDEX_FILE = "index.html"


def page_name(episode_id: str, conditions: Sequence[str] = ()) -> str:
    """The file name of an episode's view (conditions named when only some are shown)."""
    stem = "-".join([episode_id, *conditions])
    return re.sub(r"[^A-Za-z0-9._-]", "_", stem) + ".html"


def _write(path: Path, text: str) -> Path:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(path, text)  # a full disk leaves the old page, never half of one
    except OSError as exc:
        raise InputFileError(path, "", f"cannot be written ({exc.strerror})") from None
    return path


def episode_page(
    source: RunSource, episode_id: str, conditions: Sequence[str], index: str | None = None
) -> str:
    """The HTML of one episode's view; all logged conditions when ``conditions`` is empty."""
    logged = source.logged().get(episode_id, [])
    if not conditions and not logged:
        raise UnknownNameError(
            f"episode {episode_id!r} has no event log in {source.root} (run with --save-events)"
        )
    chosen = list(conditions) or logged
    data = episode_data(source, episode_id, chosen)
    data["index"] = index
    data["show"] = len(conditions) if conditions else 1
    return page(f"{episode_id} · cpartnr view", "episode.js", data)


def write_episode_view(
    run_dir: Path | str,
    episode_id: str,
    conditions: Sequence[str] = (),
    out: Path | None = None,
    dataset: Path | None = None,
) -> Path:
    """Write one episode's view (default ``RUN_DIR/view/<episode>.html``); return its path."""
    source = RunSource.open(run_dir, dataset)
    target = out or source.root / VIEW_DIR / page_name(episode_id, conditions)
    return _write(target, episode_page(source, episode_id, conditions))


def write_index(
    run_dir: Path | str, out: Path | None = None, dataset: Path | None = None
) -> tuple[Path, int]:
    """Write the run's index and, beside it, a view of every logged episode.

    Returns the index's path and the number of episode views written.
    """
    source = RunSource.open(run_dir, dataset)
    target = out or source.root / VIEW_DIR / INDEX_FILE
    logged = source.logged()
    if not source.results and not logged:
        raise CpartnrError(f"{source.root} holds no results and no event logs")
    pages = {episode_id: page_name(episode_id) for episode_id in logged}
    for episode_id, name in pages.items():
        _write(target.parent / name, episode_page(source, episode_id, (), index=target.name))
    data = index_data(source, pages)
    _write(target, page(f"run {data['run']} · cpartnr view", "index.js", data))
    return target, len(pages)
