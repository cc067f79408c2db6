"""The human's role: state skills first (only it has them), then helping with placements.

The human (agent_1) does every subgoal it has the skill for. It does not see what the
robot does, so it learns the robot's progress from messages (claims, announcements,
"I am finished") or from its own eyes: without news it checks the goal objects itself
before it stops (in ``no_message`` always). While it waits for a prerequisite the robot
is working on, it goes to where that prerequisite's object should end up and waits
there, so it sees the object arrive (and is in range of the robot's announcement).
"""

from __future__ import annotations

from cpartnr.agents.policy.goals import Subgoal
from cpartnr.agents.policy.plan import Planner


class HumanPolicy(Planner):
    """The human's scripted policy."""

    def can_do(self, goal: Subgoal) -> bool:
        """Every placement, and every state subgoal it has the skill for."""
        return goal.kind != "state" or (goal.skill is not None and goal.skill in self.tools)

    def trusts_finished(self, goal: Subgoal) -> bool:
        """A finished robot vouches for the placements."""
        return goal.kind != "state"

    def _watch_target(self, pending: list[Subgoal]) -> str | None:
        """Where the first pending subgoal's object should end up.

        For a subgoal waiting on a prerequisite, the prerequisite's target; for a placement
        whose object the partner holds or claimed, its own target.
        """
        goals = self.goalset.goals
        for goal in pending:
            if self.ready(goal):
                found = self._target_of(goal)
                if found is not None:
                    return found
                continue
            for a in goal.after:
                if a not in self.mem.ever:
                    found = self._target_of(goals[a])
                    if found is not None:
                        return found
        return None

    def _target_of(self, goal: Subgoal) -> str | None:
        if goal.kind == "state" or not goal.targets:
            return None
        for obj in goal.objects:
            target = self.target(goal, obj)
            if target is not None:
                return target[1]
        return goal.targets[0]
