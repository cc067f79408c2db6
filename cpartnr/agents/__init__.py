"""Agent kinds: scripted policies, action scripts, the oracle plan executor, the LLM agent.

Each kind speaks the contract of :mod:`cpartnr.protocol`; :mod:`cpartnr.agents.registry`
looks kinds up by name.
"""
