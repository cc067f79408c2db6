"""The console the commands print through: tables are not folded at 80 columns in a log."""

from __future__ import annotations

import pytest

from cpartnr.cli import output


def test_a_console_writing_to_a_pipe_is_wide_enough_for_the_tables(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.delenv("COLUMNS", raising=False)
    console = output.console()
    assert not console.is_terminal and console.width >= output.LOG_WIDTH


def test_a_wider_width_asked_for_is_kept(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("COLUMNS", "200")
    assert output.console().width == 200
