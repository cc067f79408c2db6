"""The LLM ReAct agent: its prompt, its constrained decoding, and its turn loop.

The HTTP client it calls is :mod:`cpartnr.llm`, a plain library below the agents.
"""
