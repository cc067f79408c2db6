"""``cpartnr schema scene|episode|results``: the JSON Schema of a file format."""

from __future__ import annotations

import json
from enum import StrEnum

import typer


class SchemaName(StrEnum):
    """The file formats with a schema."""

    scene = "scene"
    episode = "episode"
    results = "results"


def register(app: typer.Typer) -> None:
    """Add ``schema`` to the app."""

    @app.command()
    def schema(name: SchemaName = typer.Argument(..., help="scene, episode or results")) -> None:
        """Print the JSON Schema of a file format (schemas.md)."""
        from pydantic import BaseModel

        model: type[BaseModel]
        if name is SchemaName.scene:
            from cpartnr.scene.models import Scene as model
        elif name is SchemaName.episode:
            from cpartnr.tasks.models import Episode as model
        else:
            from cpartnr.runner.records import ResultRecord as model
        typer.echo(json.dumps(model.model_json_schema(), indent=2))
