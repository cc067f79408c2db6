"""`cpartnr test-channel TARGET`: the channel laws on a channel model or a feedback mode.

Prints each law with its verdict (and the minimal counter-example Hypothesis shrank to
where one fails, or the model's reason where it waives the law); exit code 1 when a law
fails, 2 for a target that cannot be loaded. Only typer is imported here.
"""

from __future__ import annotations

import typer


def register(app: typer.Typer) -> None:
    """Add ``test-channel`` to the app."""

    @app.command("test-channel")
    def test_channel(
        target: str = typer.Argument(
            ..., help="A channel model or feedback mode: a registered name or module:attr."
        ),
        option: list[str] = typer.Option(
            [], "--option", help="An option of the factory as key=value; repeat for several."
        ),
        max_examples: int = typer.Option(
            100, "--max-examples", min=1, help="Hypothesis examples per law."
        ),
    ) -> None:
        """Check a channel model or feedback mode against the channel's laws."""
        from cpartnr.errors import CpartnrError
        from cpartnr.sim.config import parse_options
        from cpartnr.testing.channel_laws import check, load_model

        for item in option:
            if "=" not in item:
                raise CpartnrError(f"--option: {item!r} is not key=value")
        model = load_model(target, parse_options(option))
        results = check(model, max_examples)
        for r in results:
            typer.echo(f"{r.verdict.upper():7} {r.law}: {r.meaning}")
            if r.detail:
                typer.echo(
                    f"        {'counter-example' if r.verdict == 'failed' else 'reason'}: "
                    f"{r.detail}"
                )
        failed = [r.law for r in results if r.verdict == "failed"]
        counts = {v: sum(r.verdict == v for r in results) for v in ("passed", "failed", "waived")}
        typer.echo(
            f"{model.name}: {counts['passed']} passed, {counts['failed']} failed, "
            f"{counts['waived']} waived"
        )
        if failed:
            raise typer.Exit(1)
