"""``memory``: peak RSS of a scripted sweep after its first 500 episodes and at its end.

Each repeat is a fresh interpreter (``python -m cpartnr.bench.memory --episodes N --mark
M``) that runs the scripted ablation in that one process (one worker, so every episode
lives in the process measured) and reports its peak RSS (``VmHWM``) when the M-th
result has been written and when the last has. An "episode" is one episode under one
condition, as in ``results.jsonl``: 5,000 are the whole val split in the five conditions.
The figure is the growth of the peak from the mark to the end.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

from cpartnr.bench.core import Figure, Target, summarize
from cpartnr.runner.episode import Finished

TARGET = Target(0.10, "max", "peak RSS grows <= 10% from 500 to 5,000 episodes")
SIZES = {True: (10, 50, 1), False: (500, 5000, 3)}
"""quick -> (mark, episodes, repeats)."""


def peak_rss_mib() -> float:
    """This process's peak resident set size so far, in MiB.

    On Linux this is ``VmHWM`` of ``/proc/self/status``: the high-water mark of this
    process's own address space. ``ru_maxrss`` is not used there because the kernel
    carries it over from the parent across fork and exec, so a child started by a big
    benchmark process would report its parent's peak.
    """
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return kib / 2**20 if sys.platform == "darwin" else kib / 1024.0


class MarkProgress:
    """A sweep progress that notes the peak RSS after the ``mark``-th finished episode."""

    def __init__(self, mark: int) -> None:
        self.mark = mark
        self.count = 0
        self.at_mark: float | None = None

    def begin(self, total: int, done: int) -> None:
        """Nothing to show."""

    def advance(self, finished: Finished) -> None:
        """Count one episode; at the mark, read the peak RSS."""
        self.count += 1
        if self.count == self.mark:
            self.at_mark = peak_rss_mib()

    def end(self) -> None:
        """Nothing to close."""


def child(episodes: int, mark: int) -> dict[str, float]:
    """Run the sweep in this process; the peak RSS at the mark and at the end (MiB)."""
    from cpartnr.bench.sweep import ablation_request
    from cpartnr.runner.sweep import sweep
    from cpartnr.sim.config import CONDITIONS

    limit = -(-episodes // len(CONDITIONS))
    progress = MarkProgress(mark)
    with tempfile.TemporaryDirectory(prefix="cpartnr-bench-") as tmp:
        outcome = sweep(ablation_request(1, limit), Path(tmp) / "run", progress=progress)
    if progress.at_mark is None:
        raise RuntimeError(f"the sweep finished {progress.count} episodes, fewer than {mark}")
    return {
        "episodes": outcome.stats.ran,
        "peak_at_mark_mib": progress.at_mark,
        "peak_at_end_mib": peak_rss_mib(),
    }


def _spawn(episodes: int, mark: int) -> dict[str, float]:
    cmd = [sys.executable, "-m", "cpartnr.bench.memory", "--episodes", str(episodes)]
    out = subprocess.run(
        [*cmd, "--mark", str(mark)], capture_output=True, text=True, check=True, timeout=1800
    )
    data: dict[str, float] = json.loads(out.stdout.strip().splitlines()[-1])
    return data


def run(quick: bool) -> list[Figure]:
    """Repeat the child run; the growth, and the peaks at the mark and at the end."""
    mark, episodes, repeats = SIZES[quick]
    runs = [_spawn(episodes, mark) for _ in range(repeats)]
    growth = [r["peak_at_end_mib"] / r["peak_at_mark_mib"] - 1.0 for r in runs]
    target = TARGET if not quick else None
    details: dict[str, float | int | str] = {"mark": mark, "episodes": int(runs[0]["episodes"])}
    return [
        summarize("memory", "peak_rss_growth", "fraction", growth, target, details),
        summarize("memory", f"peak_rss_at_{mark}", "MiB", [r["peak_at_mark_mib"] for r in runs]),
        summarize("memory", f"peak_rss_at_{episodes}", "MiB", [r["peak_at_end_mib"] for r in runs]),
    ]


def main() -> None:
    """The child process: run the sweep, print one JSON line."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, required=True)
    parser.add_argument("--mark", type=int, required=True)
    args = parser.parse_args()
    print(json.dumps(child(args.episodes, args.mark)))


if __name__ == "__main__":
    main()
