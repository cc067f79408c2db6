"""The OracleAgent: plays its share of the oracle's two-agent schedule in the simulator.

Both agents of a replay are given the same :class:`~cpartnr.planning.schedule.Schedule`
and the true world graph (``SimConfig(full_observability=True)``). Each issues its own
actions in order, in the simulator's syntax. Before an action that must wait for the
other agent, it reads the schedule's shared ledger, where the other agent wrote the step
at which that action ends; while it has not ended, it issues ``Wait[]``. Wait takes 600
steps, so a replay's ``sim_steps`` can exceed the schedule's makespan: the makespan is the
bound, the replay is the check that the plan works.

A failed action means the simulator, the evaluator or the compiler disagrees with the
plan: the agent records it in :attr:`OracleAgent.failures` and stops (``Done[]``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from cpartnr.protocol.actions import Action, parse_call
from cpartnr.protocol.agent import AgentUsage, EpisodeView, Observation

if TYPE_CHECKING:
    from cpartnr.planning.schedule import Schedule
    from cpartnr.scene.geometry import Geometry
    from cpartnr.scene.models import Scene
    from cpartnr.sim.outcome import EpisodeOutcome
    from cpartnr.tasks.models import Episode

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


class OracleAgent:
    """Plays one agent's actions of a schedule, waiting for the other agent where needed.

    Args:
        agent_id: ``agent_0`` or ``agent_1``.
        schedule: the schedule shared by both agents of the replay.
    """

    kind = "oracle"

    def __init__(self, agent_id: str, schedule: Schedule, **_options: Any) -> None:
        self.agent_id = agent_id
        self.schedule = schedule
        self.failures: list[tuple[str, str]] = []
        self._calls: list[_Call] = []
        self._mine: set[int] = set()
        self._last: _Call | None = None
        self.reset_calls()

    def reset_calls(self) -> None:
        """Queue this agent's calls from the start and clear its ledger entries."""
        self._calls = []
        self._mine = set()
        for action in self.schedule.of(self.agent_id):
            self._mine.add(action.index)
            n = len(action.calls)
            for k, (text, steps) in enumerate(action.calls):
                self._calls.append(_Call(text, steps, action.index, k == 0, k == n - 1))
        for index in self._mine:
            self.schedule.ledger.pop(index, None)
        self.failures = []
        self._last = None

    def reset(self, view: EpisodeView) -> None:
        """Start the schedule over for a new replay."""
        self.reset_calls()

    async def act(self, observation: Observation) -> Action:
        """The next call of the schedule, ``Wait[]`` while a dependency runs, or ``Done[]``."""
        last = self._last
        if last is not None and observation.last_success is False:
            self.failures.append((last.text, observation.result))
            self._calls = []
        if not self._calls:
            self._last = None
            return DONE
        call = self._calls[0]
        if call.first and not self._ready(call.index, observation.step):
            self._last = None
            return WAIT
        self._calls.pop(0)
        if call.last:
            self.schedule.ledger[call.index] = observation.step + call.steps
        self._last = call
        return parse_call(call.text)

    def _ready(self, index: int, now: int) -> bool:
        action = self.schedule.actions[index]
        for dep in action.after:
            end = self.schedule.ledger.get(dep)
            if end is None or end > now:
                return False
        return True

    def usage(self) -> AgentUsage:
        """No LLM."""
        return AgentUsage()


def replay_config(**overrides: Any) -> Any:
    """The simulator options of an oracle replay.

    Full observability; no message channel; the planning-cycle cap lifted to the step
    limit (Waits are decisions too, and the cap is an LLM safeguard, not a task rule).
    """
    from cpartnr.sim.config import STEP_LIMIT, SimConfig

    options: dict[str, Any] = {
        "condition": "no_message",
        "full_observability": True,
        "max_planning_cycles": STEP_LIMIT,
    }
    options.update(overrides)
    return SimConfig(**options)


async def replay_schedule(
    scene: Scene,
    episode: Episode,
    schedule: Schedule,
    *,
    geometry: Geometry | None = None,
    record_events: bool = False,
) -> tuple[EpisodeOutcome, list[tuple[str, str, str]]]:
    """Play a schedule in the simulator with two OracleAgents.

    Returns:
        The outcome, and every failed call as ``(agent, call, result text)``.
    """
    from cpartnr.sim.engine import run_episode

    agents = {a: OracleAgent(a, schedule) for a in ("agent_0", "agent_1")}
    outcome = await run_episode(
        scene, episode, agents, replay_config(), geometry=geometry, record_events=record_events
    )
    failures = [(a, text, result) for a, agent in agents.items() for text, result in agent.failures]
    return outcome, failures
