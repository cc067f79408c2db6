"""The embedded server's prompt cache, counted in the bytes its saved states really hold.

llama-cpp-python's ``LlamaRAMCache`` keeps the evaluated state of recent prompts and
evicts the oldest when its size passes its capacity, but it counts only the KV part of a
state (``llama_state_size``). A state also holds a copy of the logits buffer (``scores``:
``n_batch x n_vocab`` floats, 100 MB for SmolLM2 with the default batch of 512) and the
token ids, so a "1 GiB" cache held about ten times that. :class:`TrueSizeRAMCache` counts
all three, so its capacity is what the cache really holds. :func:`install` makes the
server build it (``llama_cpp.server`` creates ``llama_cpp.LlamaRAMCache(capacity_bytes=
--cache_size)`` when it starts): this module runs in the server's process only.
"""

from __future__ import annotations

from typing import Any

import llama_cpp
from llama_cpp.llama_cache import LlamaRAMCache


def state_bytes(state: Any) -> int:
    """The bytes one saved ``LlamaState`` holds: KV data, logits copy, token ids."""
    return int(state.llama_state_size) + int(state.scores.nbytes) + int(state.input_ids.nbytes)


class TrueSizeRAMCache(LlamaRAMCache):  # type: ignore[misc]
    """``LlamaRAMCache`` whose size is the whole of its states (:func:`state_bytes`)."""

    @property
    def cache_size(self) -> int:
        """The bytes the cached states hold."""
        return sum(state_bytes(state) for state in self.cache_state.values())


def install() -> None:
    """Make ``llama_cpp.server`` build a :class:`TrueSizeRAMCache` for ``--cache True``."""
    llama_cpp.LlamaRAMCache = TrueSizeRAMCache
