"""The scripted agents' policy, one concept per module.

``goals`` turns an episode's structured evaluation into ordered subgoals, ``explore``
finds objects room by room, ``comm`` is the communication policy (when to send what,
and how to react to each feedback mode), ``core`` is the decision loop both roles share,
and ``robot`` / ``human`` are the two roles.
"""

from cpartnr.agents.policy.comm import CommPolicy

__all__ = ["CommPolicy"]
