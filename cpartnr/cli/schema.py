"""``cpartnr schema scene|episode|results|events|run``: the JSON Schema of a file format.

Each schema is JSON Schema draft 2020-12 (pydantic's dialect), and says so in ``$schema``.
``events`` is one line of an event log (any event; its ``kind`` says which; the schema's
``x-events-version`` is the log's format version), ``run`` is a run directory's ``run.json``.
"""

from __future__ import annotations

import json
from enum import StrEnum
from typing import TYPE_CHECKING

import typer

if TYPE_CHECKING:
    from pydantic.json_schema import JsonSchemaValue

DIALECT = "https://json-schema.org/draft/2020-12/schema"


class SchemaName(StrEnum):
    """The file formats with a schema."""

    scene = "scene"
    episode = "episode"
    results = "results"
    events = "events"
    run = "run"


TITLES = {
    SchemaName.events: "cpartnr event log line",
    SchemaName.run: "cpartnr run.json",
}


def json_schema(name: SchemaName) -> JsonSchemaValue:
    """The JSON Schema of one file format, with ``$schema`` first."""
    from pydantic import TypeAdapter

    extra: JsonSchemaValue = {}
    if name is SchemaName.scene:
        from cpartnr.scene.models import Scene

        schema = TypeAdapter(Scene).json_schema()
    elif name is SchemaName.episode:
        from cpartnr.tasks.models import Episode

        schema = TypeAdapter(Episode).json_schema()
    elif name is SchemaName.results:
        from cpartnr.runner.records import ResultRecord

        schema = TypeAdapter(ResultRecord).json_schema()
    elif name is SchemaName.events:
        from cpartnr.sim.events import event_adapter, events_schema_note

        schema = event_adapter().json_schema()
        extra = events_schema_note()
    else:
        from cpartnr.runner.rundir import RunRecord

        schema = TypeAdapter(RunRecord).json_schema()
    title = TITLES.get(name)
    if title is not None and "title" not in schema:
        schema = {"title": title, **schema}
    return {"$schema": DIALECT, **schema, **extra}


def register(app: typer.Typer) -> None:
    """Add ``schema`` to the app."""

    @app.command()
    def schema(
        name: SchemaName = typer.Argument(..., help="scene, episode, results, events or run"),
    ) -> None:
        """Print the JSON Schema (draft 2020-12) of a file format."""
        typer.echo(json.dumps(json_schema(name), indent=2))
