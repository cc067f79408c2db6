"""The robot's role: it moves things, and leaves the human's skills to the human.

The robot (agent_0) cannot clean, fill or switch things; for a state subgoal it asks
the human, saying where the object is, once the subgoal is ready (its prerequisites have
held). It therefore also searches for those objects when a channel exists: a request that
says where the object is saves the human a search. In ``no_message`` it leaves them.
"""

from __future__ import annotations

from cpartnr.agents.policy.comm import request_text
from cpartnr.agents.policy.goals import Subgoal
from cpartnr.agents.policy.plan import Planner


class RobotPolicy(Planner):
    """The robot's scripted policy."""

    def can_do(self, goal: Subgoal) -> bool:
        """Placements only: the state skills are the human's."""
        return goal.kind != "state"

    def trusts_finished(self, goal: Subgoal) -> bool:
        """A finished human vouches for the state subgoals (the robot sees its moves anyway)."""
        return goal.kind == "state"

    def _asks(self) -> bool:
        return self.channel and self.comm.ask_for_skills

    def _searches_for(self, goal: Subgoal) -> bool:
        if goal.kind == "state":
            return self._asks() and goal.index not in self.mem.asked and goal.skill is not None
        return True

    def _role_messages(self) -> None:
        """Ask the human for each ready state subgoal whose object the robot has found."""
        if not self._asks():
            return
        mem = self.mem
        for goal in self.goalset.ordered():
            if goal.kind != "state" or goal.skill is None or goal.index in mem.asked:
                continue
            if goal.index in mem.ever or goal.index in mem.blocked or not self.ready(goal):
                continue
            for obj in goal.objects:
                belief = self.belief(obj)
                if belief is None or belief.furniture is None:
                    continue
                if belief.states.get(goal.state) == goal.value:
                    continue
                mem.asked.add(goal.index)
                self.say(request_text(goal.skill, obj, belief.furniture, belief.relation or "on"))
                break
