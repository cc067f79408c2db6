"""The lower-bound check: no successful episode may take fewer sim steps than its bound.

:func:`cpartnr.planning.bound.lower_bound` is proven from the simulator's rules
(docs/semantics.md, "The oracle's lower bound"), so a successful episode below it is an
error, in the simulator or in the bound's argument, never a result. ``ablate`` runs this
check over every line of its run directory (agents and oracle alike) and fails on any
such episode, naming it and both numbers; the test suite runs it on small episodes.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from cpartnr.runner.records import ResultRecord
    from cpartnr.scene.models import Scene
    from cpartnr.tasks.models import Episode


@dataclass(frozen=True)
class BelowBound:
    """One successful line that took fewer sim steps than its episode's lower bound."""

    episode_id: str
    condition: str
    agents: str
    sim_steps: int
    lower_bound: int

    def sentence(self) -> str:
        """The error, in one sentence."""
        return (
            f"{self.episode_id} ({self.agents}, {self.condition}) succeeded in "
            f"{self.sim_steps} sim steps, below its lower bound of {self.lower_bound}: "
            "an error in the simulator or in the bound"
        )


@dataclass(frozen=True)
class BoundCheck:
    """The check's verdict: how many successful lines it read, and those below."""

    checked: int
    below: tuple[BelowBound, ...]

    def summary(self) -> str:
        """One line for the terminal."""
        return (
            f"lower bound: {self.checked} successful episode lines checked, "
            f"{len(self.below)} below their episode's bound"
        )


def check_bounds(
    records: Iterable[ResultRecord], pairs: Iterable[tuple[Scene, Episode]]
) -> BoundCheck:
    """Every successful ``ok`` line against its episode's lower bound.

    Lines of episodes not among ``pairs`` are not checked (not counted).
    """
    from cpartnr.planning.bound import bounds_of

    bounds = bounds_of(pairs)
    checked = 0
    below: list[BelowBound] = []
    for r in records:
        bound = bounds.get(r.episode_id)
        if bound is None or r.status != "ok" or not r.success:
            continue
        checked += 1
        if r.sim_steps < bound.steps:
            below.append(BelowBound(r.episode_id, r.condition, r.agents, r.sim_steps, bound.steps))
    return BoundCheck(checked, tuple(below))
