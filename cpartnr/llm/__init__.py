"""LLM access: an OpenAI-compatible client, its response cache, and the embedded server.

``open_llm(options)`` gives the shared client of a run (see :mod:`cpartnr.llm.options`);
the rest is imported from the submodules where it lives.
"""

from cpartnr.llm.options import LOCAL_MODEL, LLMOptions, open_llm

__all__ = ["LOCAL_MODEL", "LLMOptions", "open_llm"]
