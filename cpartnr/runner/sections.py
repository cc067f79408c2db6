"""A section of a command's options: which fields of one config model, under which flags.

:mod:`cpartnr.runner.config` declares the sections (``SIM``, ``LLM``, ``RUN``, ...);
:mod:`cpartnr.cli.options` turns them into flags and :mod:`cpartnr.runner.config_file`
reads their ``--config`` tables.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Mapping
from dataclasses import dataclass, field

from pydantic import BaseModel
from pydantic.fields import FieldInfo


@dataclass(frozen=True)
class Section:
    """The fields of one model a command exposes as options.

    Attributes:
        key: the section's name: the TOML table and the prefix of the parameters.
        model_path: ``module:Class`` of the model (imported when a command is built).
        panel: the help panel of its flags (None: the command's own panel).
        exclude: fields that are not options of this command.
        flags: field -> flag declaration, where it is not ``--field-name`` (a bool
            field gets ``--x/--no-x``; a declaration without ``/`` is a plain flag).
        panels: field -> help panel, where it is not ``panel``.
        file_only: a table of the ``--config`` file only (no flags): ``ablate`` reads
            ``[oracle]`` for its oracle row, whose flags are ``oracle``'s.
    """

    key: str
    model_path: str
    panel: str | None = None
    exclude: frozenset[str] = frozenset()
    flags: Mapping[str, str] = field(default_factory=dict)
    panels: Mapping[str, str] = field(default_factory=dict)
    file_only: bool = False
    others: frozenset[str] = frozenset()
    """Keys of this table that another command reads (skipped here: one file serves all)."""

    @property
    def model(self) -> type[BaseModel]:
        """The model class."""
        module, name = self.model_path.split(":")
        model: type[BaseModel] = getattr(importlib.import_module(module), name)
        return model

    def field_infos(self) -> Mapping[str, FieldInfo]:
        """The model's options by name (SimConfig's by their flat names)."""
        from cpartnr.runner.help_text import fields_of

        return fields_of(self.model)

    def groups(self) -> Mapping[str, Mapping[str, str]]:
        """The model's groups of options (SimConfig's ``channel``...): field -> flat name."""
        from cpartnr.runner.help_text import groups_of

        return groups_of(self.model)

    def fields(self) -> list[str]:
        """The model's fields this section exposes, in declaration order."""
        return [name for name in self.field_infos() if name not in self.exclude]

    def flag(self, name: str) -> str:
        """The flag declaration of a field (``--view-radius``, ``--wake-up/--no-wake-up``)."""
        if name in self.flags:
            return self.flags[name]
        flag = "--" + name.replace("_", "-")
        annotation = self.field_infos()[name].annotation
        if annotation in (bool, bool | None):
            return f"{flag}/--no-{flag[2:]}"
        return flag

    def flag_name(self, name: str) -> str:
        """The flag that sets a field (``--wake-up``)."""
        return self.flag(name).split("/")[0]

    def with_(self, **changes: object) -> Section:
        """This section with other attributes (e.g. more excluded fields)."""
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]
