"""Shards: one deterministic part of a sweep's selection, for a job array.

:func:`shard` deals the selected episode ids round-robin over their sorted order: shard
``K`` of ``N`` gets the ids at positions ``K-1, K-1+N, ...``. Shards are disjoint, their
union is the selection, their sizes differ by at most one, and the split depends only on
the set of ids (not the order they were selected in). It works on episodes, not tasks,
so every condition of one episode lands in the same shard and the pairing by episode
that the report's paired tests need holds inside every shard.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import NamedTuple, Protocol, TypeVar

from cpartnr.errors import CpartnrError

_SPEC = re.compile(r"^\s*(\d+)\s*/\s*(\d+)\s*$")


class ShardSpec(NamedTuple):
    """Shard ``k`` (1-based) of ``n``."""

    k: int
    n: int

    def __str__(self) -> str:
        return f"{self.k}/{self.n}"


class HasEpisodeId(Protocol):
    """Anything with an episode id (an Episode)."""

    @property
    def episode_id(self) -> str:
        """The episode's id."""
        ...


T = TypeVar("T", bound=HasEpisodeId)


def parse_shard(text: str, flag: str = "--shard") -> ShardSpec:
    """``"3/8"`` as a :class:`ShardSpec`.

    Raises:
        CpartnrError: not of the form K/N with 1 <= K <= N.
    """
    found = _SPEC.match(text)
    if found is None:
        raise CpartnrError(f"{flag}: {text!r} is not of the form K/N (e.g. 3/8)")
    k, n = int(found.group(1)), int(found.group(2))
    if n < 1 or not 1 <= k <= n:
        raise CpartnrError(f"{flag}: {text!r} needs 1 <= K <= N")
    return ShardSpec(k, n)


def shard(keys: Sequence[str], k: int, n: int) -> list[str]:
    """The keys of shard ``k`` of ``n``, in their given order (duplicates kept once).

    Raises:
        ValueError: ``k`` or ``n`` out of range (parse user input with :func:`parse_shard`).
    """
    if n < 1 or not 1 <= k <= n:
        raise ValueError(f"shard {k}/{n} needs 1 <= k <= n")
    unique = list(dict.fromkeys(keys))
    mine = set(sorted(unique)[k - 1 :: n])
    return [key for key in unique if key in mine]


def select_shard(episodes: Sequence[T], spec: ShardSpec | None) -> list[T]:
    """The episodes of one shard of a selection (all of them when ``spec`` is None).

    Raises:
        CpartnrError: the shard is empty (more shards than episodes).
    """
    if spec is None:
        return list(episodes)
    mine = set(shard([e.episode_id for e in episodes], spec.k, spec.n))
    chosen = [e for e in episodes if e.episode_id in mine]
    if not chosen:
        raise CpartnrError(
            f"--shard {spec}: the selection has {len(episodes)} episodes, so this shard is empty"
        )
    return chosen
