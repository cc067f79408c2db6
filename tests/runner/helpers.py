"""What the runner's tests share: the CLI as ``main`` runs it, and results to compare."""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path

from typer.testing import CliRunner

from cpartnr.cli.main import app
from cpartnr.errors import CpartnrError
from cpartnr.runner.rundir import RESULTS_FILE

RUNNER = CliRunner()


def invoke(*args: str) -> tuple[int, str]:
    """Run the CLI as ``main`` does: a CpartnrError is exit 2 and its sentence."""
    result = RUNNER.invoke(app, list(args))
    if isinstance(result.exception, CpartnrError):
        return 2, f"error: {result.exception}"
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise result.exception
    return result.exit_code, result.output


def comparable_lines(
    lines: Iterable[str], drop: tuple[str, ...] = ("wall_s", "run_id")
) -> list[str]:
    """Result lines without the fields that may differ between equal runs, sorted."""
    out = []
    for raw in lines:
        data = json.loads(raw)
        for name in drop:
            del data[name]
        out.append(json.dumps(data, sort_keys=True))
    return sorted(out)


def comparable(path: Path) -> list[str]:
    """A run directory's result lines without their wall time and run id, sorted."""
    return comparable_lines((path / RESULTS_FILE).read_text().splitlines())
