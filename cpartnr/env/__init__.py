"""Environments over the testbed's episodes, for code that owns its own loop.

:func:`env` is a PettingZoo AEC environment with both agents decided from outside,
:func:`parallel_env` its ``ParallelEnv`` twin; :func:`single_agent_env` is a Gymnasium
environment for one agent, its partner any registered agent kind, also made by
``gymnasium.make("cpartnr/Robot-v0")`` or ``"cpartnr/Human-v0"`` (registered when this
package is imported); :func:`vector_env` runs several episodes side by side. All step the
engine in the caller's thread (:class:`~cpartnr.sim.engine.Simulation`). They need the
``env`` extra (``pip install cpartnr[env]``). docs/env.md shows a loop.
"""

from gymnasium.envs.registration import register, registry

from cpartnr.env.aec import CpartnrEnv, env
from cpartnr.env.parallel import CpartnrParallelEnv, parallel_env
from cpartnr.env.single import ENV_IDS, SingleAgentEnv, single_agent_env, vector_env
from cpartnr.env.spaces import ToolCalls

for _role, _id in ENV_IDS.items():
    if _id not in registry:
        register(id=_id, entry_point="cpartnr.env.single:SingleAgentEnv", kwargs={"role": _role})

__all__ = [
    "ENV_IDS",
    "CpartnrEnv",
    "CpartnrParallelEnv",
    "SingleAgentEnv",
    "ToolCalls",
    "env",
    "parallel_env",
    "single_agent_env",
    "vector_env",
]
