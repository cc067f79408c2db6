"""Shards: a deterministic, balanced, episode-wise split; ``--shard K/N`` parsing."""

from __future__ import annotations

import random
from dataclasses import dataclass

import pytest
from hypothesis import given
from hypothesis import strategies as st

from cpartnr.errors import CpartnrError
from cpartnr.runner.shard import ShardSpec, parse_shard, select_shard, shard


@dataclass(frozen=True)
class Ep:
    episode_id: str


@given(st.lists(st.text(min_size=1, max_size=6), max_size=60), st.integers(1, 9))
def test_shards_partition_the_selection_in_balanced_parts(keys: list[str], n: int) -> None:
    unique = list(dict.fromkeys(keys))
    parts = [shard(keys, k, n) for k in range(1, n + 1)]
    assert sorted(x for p in parts for x in p) == sorted(unique)
    sizes = [len(p) for p in parts]
    assert max(sizes) - min(sizes) <= 1
    for part in parts:  # each keeps the selection's order
        assert part == [k for k in unique if k in set(part)]


def test_a_shard_depends_on_the_set_of_ids_not_their_order() -> None:
    ids = [f"val_{i:04d}" for i in range(100)]
    shuffled = ids[:]
    random.Random(3).shuffle(shuffled)
    for k in (1, 2, 3):
        assert set(shard(ids, k, 3)) == set(shard(shuffled, k, 3))
    assert shard(ids, 2, 3)[:3] == ["val_0001", "val_0004", "val_0007"]


def test_select_shard_keeps_episodes_whole_and_refuses_an_empty_shard() -> None:
    eps = [Ep(f"e{i}") for i in range(5)]
    assert [e.episode_id for e in select_shard(eps, ShardSpec(2, 2))] == ["e1", "e3"]
    assert select_shard(eps, None) == eps
    with pytest.raises(CpartnrError, match="this shard is empty"):
        select_shard(eps, ShardSpec(7, 8))


@pytest.mark.parametrize("text", ["0/8", "9/8", "3", "a/b", "3/0", "-1/4", "1/2/3", ""])
def test_bad_shard_values_are_one_sentence(text: str) -> None:
    with pytest.raises(CpartnrError, match=r"^--shard: "):
        parse_shard(text)


def test_good_shard_values_parse() -> None:
    assert parse_shard("3/8") == ShardSpec(3, 8)
    assert parse_shard(" 1 / 1 ") == ShardSpec(1, 1)
    assert str(parse_shard("8/8")) == "8/8"
    with pytest.raises(ValueError):
        shard(["a"], 0, 1)
