"""`openral schema [--check] [--dir DIR]`: write (or verify) the generated JSON Schemas.

``SCHEMAS`` maps a file name to a builder; another model's schema is one more entry.
Output is deterministic (sorted keys, indent 2, trailing newline) so the committed files
can be compared byte for byte and a drifted model fails ``--check`` in CI.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

if TYPE_CHECKING:  # the models load when a schema is built, not to build the CLI
    from pydantic import BaseModel

JSON_SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"
DEFAULT_DIR = Path("schemas")


def model_schema(model: type[BaseModel], file_name: str, title: str) -> dict[str, Any]:
    """A model's JSON Schema with the dialect, a stable $id and a title."""
    schema = model.model_json_schema()
    schema["$schema"] = JSON_SCHEMA_DIALECT
    schema["$id"] = f"urn:openral-cfg:schema:{file_name}"
    schema["title"] = title
    return schema


def robot_schema() -> dict[str, Any]:
    from openral_cfg.description.models import RobotDescription

    return model_schema(RobotDescription, "robot.schema.json", "openral robot.yaml")


def upstream_robot_schema() -> dict[str, Any]:
    """The upstream OpenRAL format ("0.2"), as this openral reads it (unknown keys are
    errors everywhere, unlike upstream's own models)."""
    from openral_cfg.description.upstream import UpstreamRobot

    return model_schema(
        UpstreamRobot, "robot-0.2.schema.json", "OpenRAL robot.yaml (schema_version \"0.2\")"
    )


def robot_any_schema() -> dict[str, Any]:
    """One schema for any robot.yaml, for editors that bind one schema to a file name:
    ``schema_version: 1`` validates against format 1's, anything else (``"0.2"``, or no
    key, as upstream defaults it) against the upstream format's. Both are embedded as
    their own resources (their ``$id``), so their internal ``#/$defs`` refs resolve."""
    format1, upstream = robot_schema(), upstream_robot_schema()
    for embedded in (format1, upstream):
        del embedded["$schema"]
    return {
        "$schema": JSON_SCHEMA_DIALECT,
        "$id": "urn:openral-cfg:schema:robot-any.schema.json",
        "title": "robot.yaml (openral-cfg format 1, or OpenRAL \"0.2\"), by schema_version",
        "$defs": {"format1": format1, "upstream": upstream},
        "if": {"type": "object", "required": ["schema_version"],
               "properties": {"schema_version": {"const": 1}}},
        "then": {"$ref": format1["$id"]},
        "else": {"$ref": upstream["$id"]},
    }


def plan_schema() -> dict[str, Any]:
    from openral_cfg.compiler.plan import RuntimePlan

    return model_schema(RuntimePlan, "plan.schema.json", "openral RuntimePlan")


def scene_schema() -> dict[str, Any]:
    from openral_cfg.description.scene import scene_json_schema

    return scene_json_schema()


def report_schema() -> dict[str, Any]:
    from openral_cfg.contracts.report import RunReport

    return model_schema(RunReport, "report.schema.json", "RunReport")


# file name -> builder. Add a schema by adding one line here.
SCHEMAS: dict[str, Callable[[], dict[str, Any]]] = {
    "robot.schema.json": robot_schema,
    "robot-0.2.schema.json": upstream_robot_schema,
    "robot-any.schema.json": robot_any_schema,
    "plan.schema.json": plan_schema,
    "scene.schema.json": scene_schema,
    "report.schema.json": report_schema,
}


def render(schema: dict[str, Any]) -> str:
    return json.dumps(schema, indent=2, sort_keys=True, ensure_ascii=False) + "\n"


def stale_files(directory: Path) -> list[str]:
    """Names of schema files that are missing or differ from what the models generate."""
    stale = []
    for name, build in sorted(SCHEMAS.items()):
        target = directory / name
        try:
            current = target.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):
            current = None
        if current != render(build()):
            stale.append(name)
    return stale


def schema_command(
    check: Annotated[
        bool, typer.Option("--check", help="exit 1 if a committed schema is out of date")
    ] = False,
    directory: Annotated[
        Path, typer.Option("--dir", help="where the schema files live", metavar="DIR")
    ] = DEFAULT_DIR,
    print_path: Annotated[
        bool, typer.Option("--print-path", help="print the folder of the installed schemas "
                           "(for an editor's settings) and exit")
    ] = False,
) -> None:
    """Generate the JSON Schemas of robot.yaml and the other file formats from the models."""
    if print_path:
        if check or directory != DEFAULT_DIR:
            raise typer.BadParameter("--print-path takes neither --check nor --dir",
                                     param_hint="--print-path")
        from openral_cfg.resources import bundled_dir

        # Absolute: an editor's settings are read from another working directory.
        typer.echo(str(bundled_dir("schemas").resolve()))
        return
    if check:
        stale = stale_files(directory)
        for name in stale:
            typer.echo(
                f"{directory / name}: out of date; regenerate with `openral schema`", err=True
            )
        if stale:
            raise typer.Exit(1)
        typer.echo(f"{len(SCHEMAS)} schemas up to date in {directory}")
        return
    directory.mkdir(parents=True, exist_ok=True)
    for name, build in sorted(SCHEMAS.items()):
        (directory / name).write_text(render(build()), encoding="utf-8")
        typer.echo(f"wrote {directory / name}")


def register(app: typer.Typer) -> None:
    app.command("schema", short_help="Write (or --check) the JSON Schemas of the formats.")(
        schema_command)
