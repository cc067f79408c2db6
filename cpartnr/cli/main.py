"""The ``cpartnr`` command: a typer app whose commands live one per file.

Command modules import only typer at module level, so ``cpartnr --help`` stays fast.
A :class:`~cpartnr.errors.CpartnrError` becomes one sentence on stderr and exit code 2.
"""

from __future__ import annotations

import importlib
import sys

import typer

from cpartnr.errors import CpartnrError

app = typer.Typer(
    name="cpartnr",
    help="A fast, symbolic testbed for human-robot collaboration with messages.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


@app.callback()
def _root() -> None:
    """A fast, symbolic testbed for human-robot collaboration with messages."""


# Each module has ``register(app)``; the order is the order of ``--help``.
COMMAND_MODULES = (
    "cpartnr.cli.tasks",
    "cpartnr.cli.play",
    "cpartnr.cli.run",
    "cpartnr.cli.oracle",
    "cpartnr.cli.merge",
    "cpartnr.cli.grid",
    "cpartnr.cli.report",
    "cpartnr.cli.view",
    "cpartnr.cli.llm",
    "cpartnr.cli.schema",
    "cpartnr.cli.bench",
)

for _name in COMMAND_MODULES:
    importlib.import_module(_name).register(app)


def main() -> None:
    """Entry point of the console script."""
    try:
        app()
    except CpartnrError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    main()
