"""cpartnr: a symbolic, discrete-event testbed for human-robot collaboration with messages.

The package mirrors the Communicative PARTNR study without a 3-D simulator: scenes are
abstract graphs with geometric room distances, skills take timed durations in sim steps,
and a range-limited message channel gives one of four kinds of feedback.

The Python API (:mod:`cpartnr.api`) is here, loaded on first use so that importing the
package stays fast: ``cpartnr.load_split``, ``cpartnr.run_episode`` (async),
``cpartnr.play_episode``, ``cpartnr.sweep``, ``cpartnr.asweep`` (async),
``cpartnr.load_results``, ``cpartnr.load_events`` and ``cpartnr.register_agent``.
The environments for code that owns its loop are in :mod:`cpartnr.env`.
"""

# Not ``typing.TYPE_CHECKING``: importing typing would slow every start of the CLI.
TYPE_CHECKING = False

__version__ = "0.1.0"

_API = (
    "asweep",
    "load_events",
    "load_results",
    "load_split",
    "play_episode",
    "register_agent",
    "run_episode",
    "sweep",
)

__all__ = ["__version__", *_API]

if TYPE_CHECKING:
    from typing import Any

    from cpartnr.api import asweep as asweep
    from cpartnr.api import load_events as load_events
    from cpartnr.api import load_results as load_results
    from cpartnr.api import load_split as load_split
    from cpartnr.api import play_episode as play_episode
    from cpartnr.api import register_agent as register_agent
    from cpartnr.api import run_episode as run_episode
    from cpartnr.api import sweep as sweep


def __getattr__(name: str) -> "Any":
    """The API's functions, imported on first use."""
    if name in _API:
        import importlib

        value = getattr(importlib.import_module("cpartnr.api"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'cpartnr' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_API})
