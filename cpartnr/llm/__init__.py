"""LLM access: an OpenAI-compatible client, its response cache, and the embedded server.

A plain library: it knows HTTP, caching and the embedded llama.cpp process, and nothing of
agents, prompts or the simulator. ``open_llm(options)`` gives the shared client of a run.
"""

from cpartnr.llm.client import open_llm
from cpartnr.llm.local import LOCAL_MODEL
from cpartnr.llm.options import LLMOptions

__all__ = ["LOCAL_MODEL", "LLMOptions", "open_llm"]
