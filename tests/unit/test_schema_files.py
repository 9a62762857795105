"""The written schemas against the files they describe: every bundled robot.yaml and
scene validates against the schema its own ``$schema`` line names (in the checkout, in
the installed package and in an `openral examples copy`), and every property of the
robot.yaml and scene schemas carries a description an editor can show on hover."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import jsonschema
import pytest
import yaml
from typer.testing import CliRunner

from openral_cfg import resources
from openral_cfg.cli import app

REPO = Path(__file__).resolve().parents[2]
SCHEMAS = REPO / "schemas"
SCHEMA_LINE = re.compile(r"^# yaml-language-server: \$schema=(\S+)$", re.M)
runner = CliRunner()


def bundled_files(root: Path) -> list[Path]:
    return sorted([*root.glob("robots/*/robot.yaml"), *root.glob("scenes/*.yaml")])


def check_against_own_schema(file: Path) -> str:
    """Validate ``file`` against the schema its first-line ``$schema`` comment names,
    resolved relative to the file as yaml-language-server does; the schema's name."""
    text = file.read_text(encoding="utf-8")
    match = SCHEMA_LINE.search(text.splitlines()[0])
    assert match, f"{file}: the first line is not a yaml-language-server $schema line"
    schema_file = (file.parent / match.group(1)).resolve()
    assert schema_file.is_file(), f"{file}: $schema {match.group(1)} does not resolve"
    schema = json.loads(schema_file.read_text(encoding="utf-8"))
    jsonschema.Draft202012Validator.check_schema(schema)
    jsonschema.Draft202012Validator(schema).validate(yaml.safe_load(text))
    return schema_file.name


def test_the_checkout_has_the_bundled_files() -> None:
    names = {p.relative_to(REPO).as_posix() for p in bundled_files(REPO)}
    assert {"robots/panda_mobile/robot.yaml", "robots/franka_panda/robot.yaml",
            "scenes/kitchen.yaml"} <= names


@pytest.mark.parametrize("file", bundled_files(REPO), ids=lambda p: p.relative_to(REPO).as_posix())
def test_each_bundled_file_validates_against_the_schema_it_names(file: Path) -> None:
    expected = "scene.schema.json" if file.parent.name == "scenes" else "robot.schema.json"
    assert check_against_own_schema(file) == expected


def test_robot_any_takes_every_bundled_robot() -> None:
    any_schema = json.loads((SCHEMAS / "robot-any.schema.json").read_text(encoding="utf-8"))
    validator = jsonschema.Draft202012Validator(any_schema)
    for file in REPO.glob("robots/*/robot.yaml"):
        validator.validate(yaml.safe_load(file.read_text(encoding="utf-8")))


def test_a_schema_violation_is_caught() -> None:
    """The validation above can fail: a unit typo in the shipped robot is rejected."""
    robot = yaml.safe_load((REPO / "robots/panda_mobile/robot.yaml").read_text())
    robot["joints"][0]["velocity_limt"] = 1.0
    schema = json.loads((SCHEMAS / "robot.schema.json").read_text(encoding="utf-8"))
    with pytest.raises(jsonschema.ValidationError, match="velocity_limt"):
        jsonschema.Draft202012Validator(schema).validate(robot)


def undescribed(schema: dict[str, Any]) -> list[str]:
    """Every property, in the root and in every $defs model, without a description."""
    missing = []

    def walk(node: Any, where: str) -> None:
        if isinstance(node, dict):
            props = node.get("properties")
            if isinstance(props, dict):
                missing.extend(f"{where}.{name}" for name, spec in props.items()
                               if not str(spec.get("description", "")).strip())
            for key, value in node.items():
                if key != "if":  # robot-any's condition tests a value, describes nothing
                    walk(value, f"{where}/{key}" if key != "properties" else where)
        elif isinstance(node, list):
            for i, value in enumerate(node):
                walk(value, f"{where}[{i}]")

    walk(schema, "#")
    return missing


@pytest.mark.parametrize("name", ["robot.schema.json", "robot-0.2.schema.json",
                                  "scene.schema.json", "robot-any.schema.json"])
def test_every_property_has_a_description(name: str) -> None:
    schema = json.loads((SCHEMAS / name).read_text(encoding="utf-8"))
    counted = json.dumps(schema).count('"properties"')
    assert counted >= 3  # the walk has models to look at
    assert undescribed(schema) == []


def test_the_description_check_can_fail() -> None:
    schema = {"properties": {"a": {"description": "x"}, "b": {}},
              "$defs": {"M": {"properties": {"c": {"description": " "}}}}}
    assert undescribed(schema) == ["#.b", "#/$defs/M.c"]


def test_descriptions_carry_units_and_frames() -> None:
    """Spot checks of what a hover shows, on the fields people get wrong."""
    robot = json.loads((SCHEMAS / "robot.schema.json").read_text(encoding="utf-8"))
    joint = robot["$defs"]["JointSpec"]["properties"]
    assert "parent_link's frame, metres" in joint["origin_xyz"]["description"]
    assert "radians" in joint["origin_rpy"]["description"]
    capsule = robot["$defs"]["CapsuleShape"]["properties"]["length_m"]["description"]
    assert "starts at its origin" in capsule
    upstream = json.loads((SCHEMAS / "robot-0.2.schema.json").read_text(encoding="utf-8"))
    centred = upstream["$defs"]["UCapsule"]["properties"]["length_m"]["description"]
    assert "centred on the origin" in centred
    scene = json.loads((SCHEMAS / "scene.schema.json").read_text(encoding="utf-8"))
    assert "degrees" in scene["$defs"]["Pose2D"]["properties"]["yaw_deg"]["description"]


def test_installed_schemas_are_the_written_ones_and_print_path_names_them() -> None:
    result = runner.invoke(app, ["schema", "--print-path"])
    assert result.exit_code == 0, result.output
    printed = Path(result.stdout.strip())
    assert result.stdout.count("\n") == 1 and printed.is_absolute()
    assert printed == resources.bundled_dir("schemas").resolve()
    for file in SCHEMAS.glob("*.schema.json"):
        assert (printed / file.name).read_bytes() == file.read_bytes()
    # The bundled robots' $schema lines resolve inside the package too.
    for file in bundled_files(resources.bundled_dir("robots").parent):
        check_against_own_schema(file)


def test_print_path_with_other_options_is_a_usage_error() -> None:
    result = runner.invoke(app, ["schema", "--print-path", "--check"])
    assert result.exit_code == 2
    assert "--print-path takes neither --check nor --dir" in result.output


def test_examples_copy_writes_the_schemas_the_files_name(tmp_path: Path) -> None:
    result = runner.invoke(app, ["examples", "copy", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert f"wrote {tmp_path / 'schemas'}" in result.stdout
    copied = bundled_files(tmp_path)
    assert len(copied) == len(bundled_files(REPO))
    for file in copied:
        check_against_own_schema(file)
    assert not (tmp_path / "schemas" / "__init__.py").exists()
