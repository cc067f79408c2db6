"""The ``cpartnr`` command: a typer app whose commands live one per file.

Command modules import only typer at module level, so ``cpartnr --help`` stays fast.
A :class:`~cpartnr.errors.CpartnrError` becomes one sentence on stderr and exit code 2.
"""

from __future__ import annotations

import errno
import importlib
import sys
from typing import TYPE_CHECKING, cast

import typer

from cpartnr.errors import CpartnrError

if TYPE_CHECKING:
    from typer._click.exceptions import UsageError

app = typer.Typer(
    name="cpartnr",
    help="A fast, symbolic testbed for human-robot collaboration with messages.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def version() -> str:
    """The installed distribution's version, else the package's own ``__version__``."""
    from importlib import metadata

    try:
        return metadata.version("cpartnr")
    except metadata.PackageNotFoundError:
        # The package is loaded already (this module is in it): read it, do not import it.
        package = sys.modules[__name__.partition(".")[0]]
        return str(getattr(package, "__version__", "unknown"))


def _show_version(value: bool) -> None:
    if value:
        typer.echo(f"cpartnr {version()}")
        raise typer.Exit()


@app.callback()
def _root(
    show_version: bool = typer.Option(
        False,
        "--version",
        is_eager=True,
        callback=_show_version,
        help="Print the version and exit.",
    ),
) -> None:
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
    "cpartnr.cli.study",
    "cpartnr.cli.llm",
    "cpartnr.cli.schema",
    "cpartnr.cli.bench",
    "cpartnr.cli.prompts",
    "cpartnr.cli.test_channel",
)

for _name in COMMAND_MODULES:
    importlib.import_module(_name).register(app)


def main() -> None:
    """Entry point of the console script.

    A user mistake, whether the command found it (:class:`~cpartnr.errors.CpartnrError`)
    or the option parser did (a value outside a flag's choices, an unknown option), is one
    line on stderr and exit code 2.
    """
    usage_error = _usage_error_type()
    try:
        code = app(standalone_mode=False)
    except CpartnrError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    except usage_error as exc:
        if type(exc).__name__ == "NoArgsIsHelpError":
            print(exc.format_message(), file=sys.stderr)
            sys.exit(2)
        where = f" (see '{exc.ctx.command_path} --help')" if exc.ctx is not None else ""
        message = " ".join(exc.format_message().split())
        print(f"error: {message}{where}", file=sys.stderr)
        sys.exit(2)
    except typer.Abort:
        print("aborted", file=sys.stderr)
        sys.exit(1)
    except OSError as exc:
        # A full disk, a read-only folder, a missing permission, wherever it struck: one
        # sentence and exit 1 (what was written before stays; files are replaced atomically).
        if exc.errno not in _DISK_ERRORS:
            raise
        where = f" {exc.filename}" if exc.filename else ""
        print(f"error: cannot write{where}: {exc.strerror or exc}", file=sys.stderr)
        sys.exit(1)
    except RecursionError:
        print("error: an input is nested too deeply to be read", file=sys.stderr)
        sys.exit(2)
    if code == 130:  # interrupted: every file is closed; no slow teardown of the interpreter
        from cpartnr.runner.interrupts import exit_now

        exit_now(130)
    sys.exit(code if isinstance(code, int) else 0)


_DISK_ERRORS = frozenset({errno.ENOSPC, errno.EROFS, errno.EDQUOT, errno.EACCES, errno.EPERM})


def _usage_error_type() -> type[UsageError]:
    """The option parser's usage-error class (typer vendors click in recent versions)."""
    for cls in typer.BadParameter.__mro__:
        if cls.__name__ == "UsageError":
            return cast("type[UsageError]", cls)
    return typer.BadParameter


if __name__ == "__main__":
    main()
