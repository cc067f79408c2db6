"""The part of a run's configuration that decides its results (what a resume must repeat).

The selection (``--limit``, ``--episodes``, ``--categories``, the shard), the conditions
and the number of samples say which results a run holds, not what any of them is: they
are left out too (:data:`SELECTION`), so ``--resume`` with a larger ``--limit``, more
episodes, more conditions or more samples grows a run by the missing work only, and
``merge`` joins runs of one configuration whatever each one selected. One sample and
several are told apart (a line of a one-sample run has no ``sample`` field).

A run's ``config`` (run.json) also records options that change how a run goes but not
what it finds: where the LLM server is, how many requests are in flight, timeouts and
retries, how many workers, which executor, the Ray address, which shard. A resume that
changes only these plays the same episodes to the same results, so :func:`resume_key`
drops them and the resume check compares what is left. Everything else is kept, including
options whose effect is only probable (the model name, ``local``).
"""

from __future__ import annotations

import copy
from collections.abc import Mapping

VOLATILE: tuple[str, ...] = (
    "workers",
    "executor",
    "ray_address",
    "shard",
    "selection.shard",
    "max_in_flight",
    "llm.urls",
    "llm.max_in_flight",
    "llm.timeout_s",
    "llm.max_retries",
    "llm.server_wait_s",
    "llm.backoff_s",
    "llm.max_backoff_s",
    "llm.api_key_env",
    "llm.cache_path",
    "llm.no_cache",
    "llm.keep_cut_answers",
)
"""Dotted paths of the configuration options that cannot change a result line.

``llm.urls``: the same model behind another host answers the same; ``api_key_env`` names
the variable that holds the key, not the model. ``cache_path``, ``no_cache``: the cache
is keyed by everything that decides an answer (model, prompt, sampling, sample index), so
which file holds the answers, or none, is like which host answered. Paths absent from a
configuration are ignored, so the key also fits configurations written before an option
existed.
"""


SELECTION: tuple[str, ...] = ("selection", "conditions", "samples")
"""Dotted paths of what a run covers (which episodes, conditions and samples)."""


Tree = dict[str, object]
"""A configuration as run.json holds it: JSON objects as dicts, read by dotted paths."""

ADDED: tuple[tuple[str, object], ...] = (
    ("sim.channel", "partnr"),
    ("sim.channel_option", []),
    ("sim.feedback_mode", None),
    ("llm.list_states", False),
)
"""Options added after run directories were first written, with the value they had before.

A run.json written before an option existed lacks it; its key gets the option's value of
that time, so such a run still resumes and merges with a run of today's defaults.
"""


MOVED: tuple[tuple[str, str], ...] = (("sim.list_states", "llm.list_states"),)
"""Options that moved, old path -> new path: an old run.json's value is read at the new
place (and dropped where no such table is: a run without LLM agents never read it)."""


def _move(tree: Tree, old: str, new: str) -> None:
    head, _, rest = old.partition(".")
    child = tree.get(head)
    if not isinstance(child, dict) or rest not in child:
        return
    value = child.pop(rest)
    head, _, rest = new.partition(".")
    target = tree.get(head)
    if isinstance(target, dict):
        target.setdefault(rest, value)


def _fill(tree: Tree, path: str, value: object) -> None:
    head, _, rest = path.partition(".")
    child = tree.get(head)
    if isinstance(child, dict) and rest not in child:
        child[rest] = copy.deepcopy(value)


def _drop(tree: Tree, path: str) -> None:
    head, _, rest = path.partition(".")
    if not rest:
        tree.pop(head, None)
        return
    child = tree.get(head)
    if isinstance(child, dict):
        _drop(child, rest)


def resume_key(config: Mapping[str, object]) -> Tree:
    """The configuration without the options of :data:`VOLATILE` and :data:`SELECTION`.

    Two runs whose keys are equal give the same result lines (wall times aside), so one
    may resume or be merged with the other.
    """
    key: Tree = copy.deepcopy(dict(config))
    samples = key.get("samples")
    sampled = isinstance(samples, int) and samples > 1
    for path in (*VOLATILE, *SELECTION):
        _drop(key, path)
    if sampled:
        key["sampled"] = True  # lines with a sample index; a one-sample run's have none
    for old, new in MOVED:
        _move(key, old, new)
    for path, value in ADDED:
        _fill(key, path, value)
    return key


def without_shard(config: Mapping[str, object]) -> Tree:
    """The configuration of a whole run from one of its shards' (the shard removed)."""
    out: Tree = copy.deepcopy(dict(config))
    for path in ("shard", "selection.shard"):
        _drop(out, path)
    return out


def differences(old: object, new: object, where: str = "") -> Tree:
    """Every value of ``new`` that differs from ``old``: dotted path -> new value."""
    if isinstance(old, dict) and isinstance(new, dict):
        out: Tree = {}
        for name in sorted(set(old) | set(new)):
            path = f"{where}.{name}" if where else name
            out.update(differences(old.get(name), new.get(name), path))
        return out
    return {} if old == new else {where or "config": new}


def first_difference(old: object, new: object, where: str = "") -> str | None:
    """The dotted path of the first value that differs, with both values; None if equal."""
    if isinstance(old, dict) and isinstance(new, dict):
        for name in sorted(set(old) | set(new)):
            found = first_difference(
                old.get(name), new.get(name), f"{where}.{name}" if where else name
            )
            if found is not None:
                return found
        return None
    if old != new:
        return f"{where or 'config'}: {old!r} against {new!r}"
    return None
