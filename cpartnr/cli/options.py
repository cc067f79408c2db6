"""Command-line options generated from the configuration models (:mod:`cpartnr.runner.config`).

:func:`with_sections` gives a command one option per field of each
:class:`~cpartnr.runner.config.Section` (help from the field's description, choices for a
``Literal`` field, the model's default shown) and ``--config FILE.toml``; the command
receives what the user gave as :class:`Given`. :func:`add_lazy` registers a command whose
options are built only when the command itself runs or shows its help, so that
``cpartnr --help`` imports no model.
"""

from __future__ import annotations

import functools
import inspect
import math
import typing
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import typer
from typer.core import TyperCommand

if TYPE_CHECKING:
    from pydantic import BaseModel

    from cpartnr.runner.config import Section, SweepConfig

    M = TypeVar("M", bound=BaseModel)

CONFIG_HELP = (
    "A TOML file of these options: tables \\[run], \\[sim], \\[llm], \\[oracle] keyed by the "
    "option's name (view_radius or view-radius); a flag given here overrides it."
)


@dataclass(frozen=True)
class Given:
    """What the user gave: per section, field -> value (None: not given), and ``--config``."""

    values: Mapping[str, Mapping[str, object]]
    file: Path | None
    sections: Mapping[str, Section]

    def merged(self) -> dict[str, dict[str, object]]:
        """Per section, the file's values overridden by the command line's."""
        from cpartnr.runner.config import merged

        return merged(self.sections, self.values, self.file)

    def model(self, key: str, kind: type[M], **extra: object) -> M:
        """The validated model of one section, a ``kind`` (``extra`` fields added)."""
        from cpartnr.runner.config import validated_as

        values = {**self.merged()[key], **extra}
        return validated_as(kind, self.sections[key], values, self.file, self.cli(key))

    def cli(self, key: str) -> dict[str, object]:
        """The values of one section given on the command line."""
        return {k: v for k, v in self.values.get(key, {}).items() if v is not None}

    def sweep(self) -> SweepConfig:
        """The validated :class:`~cpartnr.runner.config.SweepConfig`."""
        from cpartnr.runner.config import sweep_config

        cli = {key: self.cli(key) for key in self.sections}
        return sweep_config(self.merged(), self.sections, self.file, cli)


def _shown(value: object) -> str | bool:
    if value is None or value in ([], (), frozenset()):
        return False
    if isinstance(value, bool):
        return "on" if value else "off"
    if isinstance(value, float) and math.isinf(value):
        return "inf"
    return str(value)


def _parameters(section: Section) -> list[inspect.Parameter]:
    from cpartnr.runner.help_text import description

    model = section.model
    infos = section.field_infos()
    params = []
    for name in section.fields():
        info = infos[name]
        annotation: object = info.annotation
        help_text = description(model, name)
        if typing.get_origin(annotation) is frozenset:
            # A set of names is given as one comma-separated word; the model parses it.
            names = typing.get_args(typing.get_args(annotation)[0])
            if names:
                help_text += f" Choices: all, {', '.join(names)}."
            annotation = str
        elif typing.get_origin(annotation) is tuple:  # a repeatable option (channel_option)
            annotation = list[typing.get_args(annotation)[0]]  # type: ignore[misc]
        option = typer.Option(
            None,
            section.flag(name),
            help=help_text.replace("[", "\\["),
            show_default=_shown(info.get_default(call_default_factory=True)),
            rich_help_panel=section.panels.get(name, section.panel),
        )
        params.append(
            inspect.Parameter(
                f"{section.key}__{name}",
                inspect.Parameter.KEYWORD_ONLY,
                default=option,
                annotation=typing.Optional[annotation],  # noqa: UP045 (a runtime value)
            )
        )
    return params


def with_sections(func: Callable[..., None], sections: Sequence[Section]) -> Callable[..., None]:
    """``func`` with an option per field of each section and ``--config``.

    ``func`` takes its own parameters and ``given: Given``.
    """
    sig = inspect.signature(func)
    own = [p for name, p in sig.parameters.items() if name != "given"]
    config = inspect.Parameter(
        "config_file",
        inspect.Parameter.KEYWORD_ONLY,
        default=typer.Option(None, "--config", help=CONFIG_HELP, dir_okay=False),
        annotation=Path | None,
    )
    extra = [p for section in sections if not section.file_only for p in _parameters(section)]
    extra.append(config)
    by_key = {section.key: section for section in sections}

    @functools.wraps(func)
    def wrapper(**kwargs: object) -> None:
        values: dict[str, dict[str, object]] = {key: {} for key in by_key}
        for name in list(kwargs):
            key, sep, field = name.partition("__")
            if sep and key in by_key:
                value = kwargs.pop(name)
                values[key][field] = list(value) if isinstance(value, tuple) else value
        file = kwargs.pop("config_file")
        assert file is None or isinstance(file, Path)
        func(given=Given(values, file, by_key), **kwargs)

    params = own + extra
    wrapper.__signature__ = sig.replace(parameters=params)  # type: ignore[attr-defined]
    wrapper.__annotations__ = {p.name: p.annotation for p in params}
    return wrapper


def add_lazy(app: typer.Typer, name: str, build: Callable[[], Callable[..., None]]) -> None:
    """Register command ``name`` whose function ``build()`` makes when it is first needed.

    ``build`` returns the command's function (typically :func:`with_sections` of it); its
    docstring must be the same as ``build``'s, which ``cpartnr --help`` lists.
    """

    def stub() -> None:
        pass

    stub.__doc__ = build.__doc__
    app.command(name, cls=_lazy_class(build))(stub)


def _lazy_class(build: Callable[[], Callable[..., None]]) -> type[TyperCommand]:
    class LazyCommand(TyperCommand):
        """A typer command whose parameters and callback are built on first use."""

        _real: Any = None

        def _load(self) -> Any:
            if self._real is None:
                sub = typer.Typer(add_completion=False, pretty_exceptions_enable=False)
                sub.command(self.name)(build())
                self._real = typer.main.get_command(sub)
            return self._real

        @property
        def params(self) -> list[Any]:
            return self._load().params  # type: ignore[no-any-return]

        @params.setter
        def params(self, value: list[Any]) -> None:
            """The stub's parameters (none) are replaced by the real ones."""

        @property
        def callback(self) -> Any:
            return self._load().callback

        @callback.setter
        def callback(self, value: Any) -> None:
            """The stub's callback is replaced by the real one."""

    return LazyCommand
