"""The embedded server's prompt cache, counted in the bytes its saved states really hold.

llama-cpp-python's ``LlamaRAMCache`` keeps the evaluated state of recent prompts and
evicts the oldest when its size passes its capacity, but it counts only the KV part of a
state (``llama_state_size``). A state also holds a copy of the logits buffer (``scores``:
``n_batch x n_vocab`` floats, 100 MB for SmolLM2 with the default batch of 512, 12 MB
with the server's 64) and the token ids. Measured for SmolLM2-135M at ``n_ctx`` 4096:
the KV data is 23 KB per token (46 MB for a 2,000-token prompt, 94 MB for a full
context), the logits copy 100 MB whatever the length at the default batch, so a state
held up to three times what was counted.

:class:`TrueSizeRAMCache` counts all three, so its capacity is what the cache really
holds, and it keeps one row of the logits instead of ``n_batch``: the server never asks for
logprobs (it runs with ``--logits_all False``), so the copy is never read (llama.cpp
samples from the context's own logits, which are part of the KV data; ``load_state``
broadcasts the row).
A state is then its KV data, and 1 GiB holds about 20 recent prompts. :func:`install`
makes the server build it (``llama_cpp.server`` creates ``llama_cpp.LlamaRAMCache(
capacity_bytes=--cache_size)`` when it starts): this module runs in the server only.
"""

from __future__ import annotations

from collections.abc import Sequence

import llama_cpp
from llama_cpp.llama import LlamaState
from llama_cpp.llama_cache import LlamaRAMCache


def state_bytes(state: LlamaState) -> int:
    """The bytes one saved ``LlamaState`` holds: KV data, logits copy, token ids."""
    return int(state.llama_state_size) + int(state.scores.nbytes) + int(state.input_ids.nbytes)


class TrueSizeRAMCache(LlamaRAMCache):
    """``LlamaRAMCache`` whose size is the whole of its states (:func:`state_bytes`)."""

    @property
    def cache_size(self) -> int:
        """The bytes the cached states hold."""
        return sum(state_bytes(state) for state in self.cache_state.values())

    def __setitem__(self, key: Sequence[int], value: LlamaState) -> None:
        """Keep the state with one row of its logits copy (see the module's docstring)."""
        if len(value.scores) > 1:
            value.scores = value.scores[-1:].copy()
        super().__setitem__(key, value)


def install() -> None:
    """Make ``llama_cpp.server`` build a :class:`TrueSizeRAMCache` for ``--cache True``."""
    # ``llama_cpp`` re-exports the class by a star import, which type checkers do not follow.
    vars(llama_cpp)["LlamaRAMCache"] = TrueSizeRAMCache
