"""``cpartnr view``: an episode on the house's floor plan, with both agents and every message.

:func:`write_episode_view` writes one self-contained HTML page for an episode (one or
more conditions side by side); :func:`write_index` writes a run's index with a page per
logged episode. Both read only the run directory and the dataset it names (docs/view.md).
"""

from cpartnr.view.build import write_episode_view, write_index

__all__ = ["write_episode_view", "write_index"]
