"""cpartnr: a symbolic, discrete-event testbed for human-robot collaboration with messages.

The package mirrors the Communicative PARTNR study without a 3-D simulator: scenes are
abstract graphs with geometric room distances, skills take timed durations in sim steps,
and a range-limited message channel gives one of four kinds of feedback.
"""

__version__ = "0.1.0"
