"""The real command line in a child process: ``python -m cpartnr`` as a user runs it.

Tests that need what only a process shows (the exit code ``main`` gives, a traceback that
must not be printed, a memory or a time limit, a child that writes under its own working
folder) call :func:`cli`; in-process tests use ``tests.runner.helpers.invoke`` instead.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
from collections.abc import Callable, Mapping
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
"""The checkout under test: first on the child's ``PYTHONPATH``."""


def memory_limit(limit: int) -> Callable[[], None]:
    """A ``preexec_fn`` that caps the child's address space at ``limit`` bytes."""

    def apply() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    return apply


def cli(
    *args: str,
    cwd: Path,
    timeout: float = 120,
    env: Mapping[str, str] | None = None,
    own_cache: bool = True,
    preexec_fn: Callable[[], None] | None = None,
) -> subprocess.CompletedProcess[str]:
    """Run ``python -m cpartnr *args`` in ``cwd``; a hang past ``timeout`` seconds fails.

    The child sees this process's environment (the test's private ``$CPARTNR_CACHE_DIR``
    among it), this checkout on ``PYTHONPATH``, and ``env`` on top; with ``own_cache``
    its cache is ``cwd/cache`` instead, so what it writes stays under the test's folder.
    """
    child = {**os.environ, "PYTHONPATH": str(ROOT), **(env or {})}
    if own_cache:
        child["CPARTNR_CACHE_DIR"] = str(cwd / "cache")
    return subprocess.run(
        [sys.executable, "-m", "cpartnr", *args],
        cwd=cwd,
        env=child,
        capture_output=True,
        text=True,
        timeout=timeout,
        preexec_fn=preexec_fn,
    )
