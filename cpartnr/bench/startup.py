"""``startup``: wall time of ``cpartnr --help`` in a fresh interpreter (imports are lazy)."""

from __future__ import annotations

import subprocess
import sys

from cpartnr.bench.core import Figure, Target, repeat, summarize, timed

TARGET = Target(0.5, "max", "cpartnr --help <= 0.5 s")


def run(quick: bool) -> list[Figure]:
    """Time ``python -m cpartnr --help`` several times."""
    cmd = [sys.executable, "-m", "cpartnr", "--help"]

    def once() -> None:
        subprocess.run(cmd, check=True, capture_output=True)

    samples = repeat(timed(once), repeats=3 if quick else 10, warmup=1)
    return [summarize("startup", "help_wall", "s", samples, TARGET)]
