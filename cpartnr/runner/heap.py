"""Keep the cyclic garbage collector off what a sweep loads once and keeps to the end.

A sweep loads its scenes, episodes and geometries before the first episode and holds
them until the last. Every full collection would walk all of them again: with 64 LLM
episodes in flight one such pass took 130 ms on the benchmark machine, during which no
server answer was read. :func:`frozen_heap` collects once, then moves every live object
to the permanent generation (:func:`gc.freeze`), so later collections walk only what the
episodes themselves create. Frozen before the workers fork, it also spares their
collections from writing to the parent's pages (the use the ``gc`` docs describe).
And since a full collection waits until the survivors grow by a quarter of the
long-lived objects, which frozen ones no longer count, the garbage cycles of finished
episodes go back sooner: over a 5,000-episode sweep the peak RSS grew 8.4% instead of
11.8% (``cpartnr bench memory``). On exit the objects are handed back to the collector,
so a process that runs several sweeps (a test session) keeps no garbage frozen.
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def frozen_heap() -> Iterator[None]:
    """Freeze what is alive now for the duration of the block."""
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()
