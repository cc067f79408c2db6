"""The sweep's frozen heap: frozen inside the block, handed back to the collector after."""

from __future__ import annotations

import gc

import pytest

from cpartnr.runner.heap import frozen_heap


def test_what_lives_at_entry_is_frozen_and_given_back_on_exit() -> None:
    assert gc.get_freeze_count() == 0
    with frozen_heap():
        assert gc.get_freeze_count() > 0
    assert gc.get_freeze_count() == 0


def test_the_heap_is_given_back_when_the_block_raises() -> None:
    with pytest.raises(RuntimeError), frozen_heap():
        raise RuntimeError("a sweep that fails")
    assert gc.get_freeze_count() == 0
