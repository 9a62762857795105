"""`openral schema`: the committed schemas equal the generated ones; --check; registry."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest
import typer
from typer.testing import CliRunner

from openral_cfg.commands import schema

REPO = Path(__file__).resolve().parent.parent.parent
runner = CliRunner()


@pytest.fixture(scope="module")
def app() -> typer.Typer:
    app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)
    schema.register(app)

    @app.callback()
    def _root() -> None:
        pass

    return app


@pytest.mark.parametrize("name", sorted(schema.SCHEMAS))
def test_committed_schema_is_current(name: str) -> None:
    committed = (REPO / "schemas" / name).read_text(encoding="utf-8")
    assert committed == schema.render(schema.SCHEMAS[name]()), "run `openral schema`"


def test_robot_schema_is_a_valid_2020_12_schema() -> None:
    built = schema.robot_schema()
    jsonschema.Draft202012Validator.check_schema(built)
    assert built["$schema"] == schema.JSON_SCHEMA_DIALECT
    assert built["$id"] == "urn:openral-cfg:schema:robot.schema.json"
    assert built["additionalProperties"] is False


def test_render_is_deterministic() -> None:
    text = schema.render(schema.robot_schema())
    assert text == schema.render(schema.robot_schema())
    assert text.endswith("}\n") and json.loads(text) == schema.robot_schema()
    assert list(json.loads(text)) == sorted(json.loads(text))


def test_write_then_check(app: typer.Typer, tmp_path: Path) -> None:
    out = tmp_path / "schemas"
    first = runner.invoke(app, ["schema", "--check", "--dir", str(out)])
    assert first.exit_code == 1 and "openral schema" in first.output
    assert runner.invoke(app, ["schema", "--dir", str(out)]).exit_code == 0
    assert runner.invoke(app, ["schema", "--check", "--dir", str(out)]).exit_code == 0
    target = out / "robot.schema.json"
    target.write_text(target.read_text().replace('"title"', '"Title"', 1))
    stale = runner.invoke(app, ["schema", "--check", "--dir", str(out)])
    assert stale.exit_code == 1 and "robot.schema.json" in stale.output


def test_registry_takes_more_schemas(
    app: typer.Typer, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(schema.SCHEMAS, "extra.schema.json", lambda: {"type": "object"})
    assert runner.invoke(app, ["schema", "--dir", str(tmp_path)]).exit_code == 0
    assert (tmp_path / "extra.schema.json").read_text() == '{\n  "type": "object"\n}\n'
    assert schema.stale_files(tmp_path) == []
