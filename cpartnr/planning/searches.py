"""Fast Downward's searches by name, and the chains that hand over when one gives up.

A module of plain data (no unified-planning import), read by the oracle's settings
(:mod:`cpartnr.planning.planners`) and by its engine (:mod:`cpartnr.planning.engine`).
"""

from __future__ import annotations

SEARCHES = {
    "lama-first": (
        "let(hlm,eval_modify_costs(landmark_sum(lm_factory=lm_reasonable_orders_hps(lm_rhw()),"
        "pref=false),cost_type=one),let(hff,eval_modify_costs(ff(),cost_type=one),"
        "lazy_greedy([hff,hlm],preferred=[hff,hlm],cost_type=one,reopen_closed=false)))"
    ),
    "wastar": (
        "let(hff,eval_modify_costs(ff(),cost_type=plusone),eager_wastar([hff],preferred=[hff],w=2))"
    ),
    "lmcut": "astar(lmcut())",
}
"""Search name -> Fast Downward search configuration.

``lama-first`` is the driver's alias of that name: greedy, and blind to action costs.
``wastar`` is weighted A* (w = 2) on the FF heuristic with the real costs: its plans are
much cheaper, but on a few episodes it wanders, so after 10 s it hands over to
``lama-first``. ``lmcut`` is A* with LM-cut: optimal, but slow on episodes with many
objects."""
WASTAR_CAP = 10.0
"""Seconds ``wastar`` searches before it hands over to ``lama-first``."""
CHAINS: dict[str, tuple[tuple[str, float | None], ...]] = {
    "wastar": (("wastar", WASTAR_CAP), ("lama-first", None)),
}
"""Searches that hand over to another when they give up: (search, seconds cap or None)."""


OPTIMAL_SEARCHES = frozenset({"lmcut"})
"""Fast Downward searches whose plans are cost-optimal and whose failures are proofs."""
