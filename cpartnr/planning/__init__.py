"""The oracle: episodes compiled to PDDL, solved by Fast Downward, scheduled for two agents.

Fast Downward is an engine of unified-planning's factory (:mod:`cpartnr.planning.engine`,
asked for by name in :mod:`cpartnr.planning.planners`).

``solve_episode(scene, episode)`` gives an :class:`OracleResult` (``status`` is a
:class:`PlanStatus`); :func:`build_schedule` turns its plan into a two-agent
:class:`Schedule` (waits included) whose makespan the simulator's replay equals: the
*best plan*, an achievable ``sim_steps``; two OracleAgents (:mod:`cpartnr.agents.oracle`)
play that schedule in the simulator (:mod:`cpartnr.runner.oracle`, the whole pipeline).
:func:`cpartnr.planning.bound.lower_bound` is the other figure: ``sim_steps`` that no pair
of agents can beat, proven from the simulator's rules without a planner.

How the evaluation becomes PDDL (details in :mod:`cpartnr.planning.goals`):

- "Any of" handle lists and ``number`` become a *disjunctive goal* over the groundings,
  so the planner picks the cheapest; ``is_same_*`` shares one target; Same- and
  DifferentArgConstraints are disjunctions over shared / distinct values.
- Temporal DAGs (and dependencies) are planned *in stages*: stage ``k`` starts where
  stage ``k - 1`` left the world, and its goal must hold at its end. Propositions under a
  TerminalSatisfactionConstraint stay in every later stage's goal. A proposition must
  hold at the end of its own stage (a little stronger than PARTNR's "was ever satisfied").
- The plan is one sequence for both agents minimizing their summed steps; the schedule
  then runs the two agents in parallel wherever no resource is shared.
- Every plan is checked by the real evaluator on the states it leads to before it is
  returned; the simulator replay then confirms it.

The best plan is only as good as these choices: ``lama-first`` (the default) ignores
costs while it searches, and stage-by-stage plans, like the problem's small set of places
(the goal's furniture, by each goal room's doors, floors of rooms the plan visits), are not
a global optimum. ``search="lmcut"`` is optimal in total cost per stage, but slow on
episodes with many objects; its results are cached for every later run to use.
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
