"""Environments over the testbed's episodes, for code that owns its own loop.

:func:`env` is a PettingZoo AEC environment with both agents decided from outside;
:func:`single_agent_env` is a Gymnasium environment for one agent, its partner any
registered agent kind. Both need the ``env`` extra (``pip install cpartnr[env]``).
docs/env.md shows a loop.
"""

from cpartnr.env.aec import CpartnrEnv, env
from cpartnr.env.single import SingleAgentEnv, single_agent_env

__all__ = ["CpartnrEnv", "SingleAgentEnv", "env", "single_agent_env"]
