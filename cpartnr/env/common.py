"""What the three environments share: the render modes, the episode drawn and started, ``info``.

The AEC (:mod:`cpartnr.env.aec`), parallel (:mod:`cpartnr.env.parallel`) and single-agent
(:mod:`cpartnr.env.single`) environments differ in who answers when; they start an
episode, name what a call may name, render and end the same way, here.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

from gymnasium.utils import seeding

from cpartnr.env.session import RENDER_MODES, Session
from cpartnr.errors import CpartnrError

if TYPE_CHECKING:
    from cpartnr.env.spaces import ToolCalls
    from cpartnr.sim.outcome import EpisodeOutcome
    from cpartnr.tasks.models import Episode

from cpartnr.env.views import Info as Info  # re-exported


def check_render_mode(mode: str | None) -> str | None:
    """The render mode, if it is one of :data:`RENDER_MODES` (or None).

    Raises:
        CpartnrError: another mode.
    """
    if mode is not None and mode not in RENDER_MODES:
        raise CpartnrError(f"render_mode {mode!r}: use one of {', '.join(RENDER_MODES)}")
    return mode


def episode_names(session: Session, episode: Episode) -> list[str]:
    """What a call's arguments may name in this episode: rooms, furniture, objects."""
    scene = session.dataset.scene_of(episode)
    rooms = [r.id for r in scene.rooms]
    return [*rooms, *(f.id for f in scene.all_furniture), *(o.id for o in episode.objects)]


def end_info(outcome: EpisodeOutcome) -> Info:
    """The ``info`` of an agent once the episode is over."""
    m = outcome.metrics
    return {
        "success": m.success,
        "percent_complete": m.percent_complete,
        "sim_steps": m.sim_steps,
        "planning_cycles": dict(m.planning_cycles),
        "error": outcome.error,
        "valid_actions": [],
        "action_mask": (),
    }


def percent_complete(info: Info) -> float:
    """``info["percent_complete"]`` as a float (the reward is its change)."""
    value = info["percent_complete"]
    assert isinstance(value, int | float), value
    return float(value)


class EpisodeStarter:
    """Which episode a reset plays, and its seed: drawn with the environment's generator.

    Args:
        session: the environment's session (its ``episode_id``: always that episode).
    """

    def __init__(self, session: Session) -> None:
        self.session = session
        self.rng, _ = seeding.np_random(None)
        self.seed = session.config.seed

    def start(self, seed: int | None, spaces: Iterable[ToolCalls]) -> Episode:
        """Start the episode of this reset; ``seed`` (None: the last one) is its seed.

        The action spaces learn the names the episode's calls may use.
        """
        if seed is not None:
            self.rng, _ = seeding.np_random(seed)
            self.seed = seed
        session = self.session
        if session.episode_id is not None:
            episode = session.dataset.episode(session.episode_id)
        else:
            episodes = session.dataset.episodes
            episode = episodes[int(self.rng.integers(len(episodes)))]
        session.start(episode, self.seed)
        names = episode_names(session, episode)
        for space in spaces:
            space.use_names(names)
        return episode


def render(session: Session, mode: str | None) -> str | None:
    """The events of the last step (``ansi``), or print them (``human``)."""
    import gymnasium

    if mode is None:
        gymnasium.logger.warn("render() without a render_mode: pass render_mode='ansi'")
        return None
    text = "\n".join(session.events)
    if mode == "human":
        print(text)
        return None
    return text
