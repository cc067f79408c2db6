"""The OracleAgent: plays its share of the oracle's two-agent schedule in the simulator.

Both agents of a replay are given the same immutable
:class:`~cpartnr.planning.schedule.Schedule` and the true world graph
(``SimConfig(full_observability=True)``; :mod:`cpartnr.runner.oracle` runs the replay).
Each issues its own calls in order, in the simulator's syntax: before an action, the
filler calls the schedule gives it (``ScheduledAction.waits``: a Navigate to the furniture
it stands at, 10 steps each, or ``Wait[]`` before its first walk), so that the action
starts at the step the schedule says, after the other agent's actions it must follow.
The replay's ``sim_steps`` is then the schedule's makespan: the schedule is the plan the
simulator plays (:data:`~cpartnr.planning.schedule.REPLAY_CONSTANT` steps apart, 0).

A failed action means the simulator, the evaluator or the compiler disagrees with the
plan: the agent records it in :attr:`OracleAgent.failures` and stops (``Done[]``); so
does a decision at another step than the schedule foresees.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

from cpartnr.protocol.actions import Action, parse_call
from cpartnr.protocol.agent import AGENT_IDS, AgentUsage, EpisodeView, Observation
from cpartnr.rules.skills import WAIT as WAIT_SKILL
from cpartnr.sim.config import STEP_LIMIT

if TYPE_CHECKING:
    from cpartnr.planning.schedule import Schedule

WAIT = Action.call("Wait")
DONE = Action.call("Done")


@dataclass(frozen=True)
class _Call:
    """One simulator call of a plan step."""

    text: str
    steps: int
    index: int
    first: bool
    last: bool


def _queue(schedule: Schedule, agent_id: str) -> tuple[_Call, ...]:
    """One agent's calls, in order: each action's waits, then its own calls."""
    out: list[_Call] = []
    for action in schedule.of(agent_id):
        for text, steps in action.waits:
            out.append(_Call(text, steps, action.index, False, False))
        n = len(action.calls)
        for k, (text, steps) in enumerate(action.calls):
            out.append(_Call(text, steps, action.index, k == 0, k == n - 1))
    return tuple(out)


@dataclass(frozen=True)
class Timeline:
    """When each action of a schedule ends in a replay, and when each agent decides.

    Attributes:
        ends: plan index -> the sim step its action ends.
        decisions: agent -> the sim steps of its decisions, in order (its last one answers
            ``Done[]``).
    """

    ends: Mapping[int, int]
    decisions: Mapping[str, tuple[int, ...]]


def replay_timeline(
    schedule: Schedule, wait_steps: int = WAIT_SKILL.steps, limit: int = STEP_LIMIT
) -> Timeline:
    """Both agents' replay of a schedule, worked out without the simulator.

    Both agents decide at step 0; a call lasts the steps the schedule gives it, a Wait
    ``wait_steps``; decisions of one instant go in agent-id order, as in the engine; none
    happens at or after ``limit``. An agent waits before an action while one of the
    other agent's actions it must follow has not ended.
    """
    ends: dict[int, int] = {}
    queues = {a: list(_queue(schedule, a)) for a in AGENT_IDS}
    due: dict[str, int | None] = dict.fromkeys(AGENT_IDS, 0)
    decisions: dict[str, list[int]] = {a: [] for a in AGENT_IDS}
    while True:
        waiting = [(t, a) for a, t in due.items() if t is not None and t < limit]
        if not waiting:
            break
        now, agent = min(waiting, key=lambda item: (item[0], AGENT_IDS.index(item[1])))
        decisions[agent].append(now)
        queue = queues[agent]
        if not queue:
            due[agent] = None
            continue
        call = queue[0]
        if call.first and not _ready(schedule, ends, call.index, now):
            due[agent] = now + wait_steps
            continue
        queue.pop(0)
        if call.last:
            ends[call.index] = now + call.steps
        due[agent] = now + call.steps
    return Timeline(ends, {a: tuple(steps) for a, steps in decisions.items()})


def _ready(schedule: Schedule, ends: Mapping[int, int], index: int, now: int) -> bool:
    """Whether every action that ``index`` must follow has ended by ``now``."""
    for dep in schedule.actions[index].after:
        end = ends.get(dep)
        if end is None or end > now:
            return False
    return True


class OracleAgent:
    """Plays one agent's actions of a schedule, waiting for the other agent where needed.

    Why a timeline and no shared state: an observation says nothing of the partner's
    progress (the replay has no messages, and a world graph shows no agent's actions),
    yet an action may have to wait for the partner's. Both agents are deterministic and
    a call lasts exactly the steps the schedule gives it, so each agent works out, at
    construction, the whole replay (:func:`replay_timeline`): when every action ends and
    when each agent decides. It then waits on the partner's end steps from that timeline
    and checks each of its own decisions against it; a decision at another step than
    foreseen (the simulator's durations departing from the schedule's) is recorded as a
    failure and the agent stops, as on a failed action. An agent whose partner stopped
    on a failure goes on as foreseen; the replay has failed either way. The schedule's own
    waits make every dependency hold when its action comes; a ``Wait[]`` of the agent's
    own is only a safety net the replay then reports (its ``sim_steps`` would differ from
    the makespan).

    Args:
        agent_id: ``agent_0`` or ``agent_1``.
        schedule: the schedule both agents of the replay play.
    """

    kind = "oracle"

    def __init__(self, agent_id: str, schedule: Schedule, **_options: object) -> None:
        self.agent_id = agent_id
        self.schedule = schedule
        self.timeline = replay_timeline(schedule)
        self.failures: list[tuple[str, str]] = []
        self._all = _queue(schedule, agent_id)
        self._calls: list[_Call] = []
        self._last: _Call | None = None
        self._decided = 0
        self.reset_calls()

    def reset_calls(self) -> None:
        """Queue this agent's calls from the start."""
        self._calls = list(self._all)
        self.failures = []
        self._last = None
        self._decided = 0

    def reset(self, view: EpisodeView) -> None:
        """Start the schedule over for a new replay."""
        self.reset_calls()

    async def act(self, observation: Observation) -> Action:
        """The next call of the schedule, ``Wait[]`` while a dependency runs, or ``Done[]``."""
        last = self._last
        if last is not None and observation.last_success is False:
            self.failures.append((last.text, observation.result))
            self._calls = []
        foreseen = self.timeline.decisions[self.agent_id]
        expected = foreseen[self._decided] if self._decided < len(foreseen) else None
        self._decided += 1
        if self._calls and observation.step != expected:
            self.failures.append(
                (self._calls[0].text, f"decision at step {observation.step}, not {expected}")
            )
            self._calls = []
        if not self._calls:
            self._last = None
            return DONE
        call = self._calls[0]
        ends = self.timeline.ends
        if call.first and not _ready(self.schedule, ends, call.index, observation.step):
            self._last = None
            return WAIT
        self._calls.pop(0)
        self._last = call
        return parse_call(call.text)

    def usage(self) -> AgentUsage:
        """No LLM."""
        return AgentUsage()
