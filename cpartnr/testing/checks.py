"""Conformance checks for a new agent kind or a new task (like Gymnasium's ``check_env``).

``check_agent`` plays an agent kind on small handmade episodes in every condition and
checks the agent API: ``reset`` then ``act`` returning :class:`Action` objects, no
exception escaping, the same actions for the same seed (``seed_test``), and ``reset``
really forgetting the previous episode. ``check_task`` checks a scene and an episode:
strict validation, a JSON round trip, the semantic checks of ``tasks verify``, and
(optionally) that the oracle solves it and its plan succeeds in the simulator.

Each check raises :class:`ConformanceError` with one sentence saying what is wrong.
"""

from __future__ import annotations

import asyncio
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from cpartnr.protocol.actions import Action
from cpartnr.protocol.agent import AGENT_IDS, Agent, AgentUsage, EpisodeView, Observation
from cpartnr.scene.models import Scene
from cpartnr.sim.config import CONDITIONS, SimConfig
from cpartnr.tasks.models import Episode

AgentMaker = Callable[[str, Scene, Episode], Agent]
"""Makes the agent for ``agent_id`` in an episode (kinds such as the oracle need the episode)."""


class ConformanceError(AssertionError):
    """An agent kind or a task breaks the contract; the message says how."""


@dataclass
class _Recorder:
    """Wraps an agent, checking every call it gets and every answer it gives."""

    inner: Agent
    kind: str
    actions: list[str]
    resets: int = 0

    def reset(self, view: EpisodeView) -> None:
        self.resets += 1
        self.inner.reset(view)

    async def act(self, observation: Observation) -> Action:
        if self.resets == 0:
            raise ConformanceError(f"{self.kind}: act() was reached before reset()")
        action = await self.inner.act(observation)
        if not isinstance(action, Action):
            raise ConformanceError(
                f"{self.kind}: act() returned {type(action).__name__}, not an Action"
            )
        self.actions.append(f"{observation.agent_id}@{observation.step}:{action.text}")
        return action

    def usage(self) -> AgentUsage:
        usage = self.inner.usage()
        if not isinstance(usage, AgentUsage):
            raise ConformanceError(f"{self.kind}: usage() did not return an AgentUsage")
        return usage


def _play(
    scene: Scene, episode: Episode, agents: dict[str, Agent], condition: str, seed: int
) -> tuple[list[str], dict[str, object]]:
    from cpartnr.sim.engine import run_episode

    kind = next(iter(agents.values())).kind
    trace: list[str] = []
    wrapped: dict[str, Agent] = {aid: _Recorder(a, kind, trace) for aid, a in agents.items()}
    config = SimConfig.model_validate({"condition": condition, "seed": seed})
    outcome = asyncio.run(run_episode(scene, episode, wrapped, config, record_events=False))
    if outcome.error is not None:
        raise ConformanceError(
            f"{kind}: episode {episode.episode_id} ended in error: {outcome.error}"
        )
    for agent in wrapped.values():
        agent.usage()
    metrics = {
        "success": outcome.metrics.success,
        "sim_steps": outcome.metrics.sim_steps,
        "planning_cycles": dict(outcome.metrics.planning_cycles),
    }
    return trace, metrics


def check_agent(
    make: AgentMaker,
    cases: Sequence[tuple[Scene, Episode]],
    conditions: Sequence[str] = CONDITIONS,
    seed: int = 0,
    reusable: bool = True,
) -> None:
    """Check an agent kind on the given episodes in every condition.

    Args:
        make: builds the agent for an id in an episode.
        cases: (scene, episode) pairs, small ones: every case runs several times.
        conditions: the conditions to play.
        seed: the seed of the determinism check.
        reusable: whether one agent object may play several episodes (false for kinds
            built for one episode, such as the oracle with its plan): then the reset
            check is skipped.

    Raises:
        ConformanceError: the first broken rule.
    """
    if not cases:
        raise ConformanceError("check_agent needs at least one episode")
    for scene, episode in cases:
        probe = make(AGENT_IDS[0], scene, episode)
        if not isinstance(probe, Agent) or not isinstance(getattr(probe, "kind", None), str):
            raise ConformanceError(
                f"{type(probe).__name__} does not implement the Agent protocol "
                "(kind, reset, act, usage)"
            )
        for condition in conditions:
            first = _play(scene, episode, _pair(make, scene, episode), condition, seed)
            again = _play(scene, episode, _pair(make, scene, episode), condition, seed)
            if first != again:
                raise ConformanceError(
                    f"{probe.kind}: two runs of {episode.episode_id} under {condition} with "
                    f"seed {seed} differ (first divergence: {_divergence(first[0], again[0])})"
                )
    if reusable:
        _check_reset(make, cases, conditions[0], seed)


def _pair(make: AgentMaker, scene: Scene, episode: Episode) -> dict[str, Agent]:
    return {aid: make(aid, scene, episode) for aid in AGENT_IDS}


def _check_reset(
    make: AgentMaker, cases: Sequence[tuple[Scene, Episode]], condition: str, seed: int
) -> None:
    """Agents reused across episodes must act as fresh ones: reset forgets everything."""
    scene, episode = cases[0]
    fresh = _play(scene, episode, _pair(make, scene, episode), condition, seed)
    reused = _pair(make, scene, episode)
    for other_scene, other in cases[1:2]:
        _play(other_scene, other, reused, condition, seed)
    again = _play(scene, episode, reused, condition, seed)
    if fresh != again:
        kind = next(iter(reused.values())).kind
        raise ConformanceError(
            f"{kind}: an agent reused after another episode acts differently from a fresh one "
            f"on {episode.episode_id} (reset does not forget): "
            f"{_divergence(fresh[0], again[0])}"
        )


def _divergence(a: list[str], b: list[str]) -> str:
    for x, y in zip(a, b, strict=False):
        if x != y:
            return f"{x!r} vs {y!r}"
    return f"{len(a)} vs {len(b)} decisions"


def check_task(scene: Scene, episode: Episode, *, solvable: bool = False) -> None:
    """Check a task: validation, JSON round trip, semantic checks, optionally the oracle.

    Raises:
        ConformanceError: the first problem found.
    """
    from cpartnr.tasks.dataset import episode_problems

    if episode.scene_id != scene.scene_id:
        raise ConformanceError(
            f"{episode.episode_id}: scene_id {episode.scene_id!r} is not {scene.scene_id!r}"
        )
    for model, name in ((scene, scene.scene_id), (episode, episode.episode_id)):
        again = type(model).model_validate(json.loads(model.model_dump_json()))
        if again != model:
            raise ConformanceError(f"{name}: a JSON round trip changes it")
    problems = episode_problems(scene, episode)
    if problems:
        raise ConformanceError(f"{episode.episode_id}: {problems[0]}")
    if solvable:
        _check_solvable(scene, episode)


def _check_solvable(scene: Scene, episode: Episode) -> None:
    from cpartnr.runner.oracle import solvability_check

    status = solvability_check()(scene, episode)
    if status is not None:
        raise ConformanceError(f"{episode.episode_id}: the oracle does not solve it ({status})")
