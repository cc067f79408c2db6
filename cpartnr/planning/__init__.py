"""The oracle: episodes compiled to PDDL, solved by Fast Downward, scheduled for two agents.

``solve_episode(scene, episode)`` gives an :class:`OracleResult` (``status`` is a
:class:`PlanStatus`); :func:`build_schedule` turns its plan into a two-agent
:class:`Schedule` whose makespan is the bound on ``sim_steps``; the OracleAgent
(:mod:`cpartnr.agents.oracle`) plays that schedule in the simulator.
"""

from cpartnr.planning.compile import CompiledTask, compile_task
from cpartnr.planning.domain import DomainModel, load_domain
from cpartnr.planning.planners import PlannerSettings, PlanStatus
from cpartnr.planning.schedule import Schedule, ScheduledAction, build_schedule
from cpartnr.planning.solve import OracleResult, solve_episode
from cpartnr.planning.steps import PlanStep

__all__ = [
    "CompiledTask",
    "DomainModel",
    "OracleResult",
    "PlanStatus",
    "PlanStep",
    "PlannerSettings",
    "Schedule",
    "ScheduledAction",
    "build_schedule",
    "compile_task",
    "load_domain",
    "solve_episode",
]
