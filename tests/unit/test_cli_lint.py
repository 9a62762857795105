"""`openral lint`: exit codes, text and JSON output, --strict, never a traceback."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from openral_cfg.commands import lint

REPO = Path(__file__).resolve().parent.parent.parent
CASES = REPO / "tests" / "cases"
runner = CliRunner()


@pytest.fixture(scope="module")
def app() -> typer.Typer:
    # Only the lint command: these tests do not depend on the other commands importing.
    app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)
    lint.register(app)

    @app.callback()
    def _root() -> None:  # keeps "lint" a subcommand, as in the real CLI
        pass

    return app


def run(app: typer.Typer, *args: str) -> tuple[int, str]:
    result = runner.invoke(app, ["lint", *args])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    return result.exit_code, result.output


def test_valid_exits_0(app: typer.Typer) -> None:
    code, out = run(app, str(CASES / "valid" / "tiny_arm"))
    assert code == 0
    assert out.strip() == "openral lint: 1 file, 0 errors, 0 warnings, 0 info"


def test_invalid_exits_1_with_file_line_col(app: typer.Typer) -> None:
    target = CASES / "invalid" / "fovy_mismatch" / "robot.yaml"
    code, out = run(app, str(target))
    assert code == 1
    first = out.splitlines()[0]
    assert first.startswith(f"{target}:44:7: OR307 error: ")
    assert out.splitlines()[1].startswith("  hint: ")


def test_every_invalid_case_exits_1_without_traceback(app: typer.Typer) -> None:
    code, out = run(app, str(CASES / "invalid"))
    assert code == 1
    assert "Traceback" not in out


def test_usage_error_exits_2(app: typer.Typer) -> None:
    assert run(app, "--format", "xml")[0] == 2
    assert run(app, "--no-such-option")[0] == 2


def test_missing_path_is_or110(app: typer.Typer, tmp_path: Path) -> None:
    code, out = run(app, str(tmp_path / "nope"))
    assert code == 1
    assert "OR110 error" in out


def test_json_output_shape(app: typer.Typer) -> None:
    code, out = run(
        app,
        "--format",
        "json",
        str(CASES / "invalid" / "duplicate_joint"),
        str(CASES / "valid" / "tiny_arm"),
    )
    assert code == 1
    payload = json.loads(out)
    assert payload["files"] == 2
    (d,) = payload["diagnostics"]
    assert set(d) == {"code", "severity", "path", "line", "col", "message", "hint"}
    assert (d["code"], d["severity"], d["line"]) == ("OR302", "error", 29)


def test_warnings_pass_unless_strict(app: typer.Typer) -> None:
    case = str(CASES / "invalid" / "no_liftable_camera")
    code, out = run(app, case)
    assert code == 0 and "OR314 warning" in out
    code, out = run(app, "--strict", case)
    assert code == 1 and "OR318 error" in out and "OR314 warning" in out


def test_info_never_fails_even_strict(app: typer.Typer) -> None:
    assert run(app, "--strict", str(CASES / "invalid" / "no_depth_sensor"))[0] == 0


def test_default_path_is_robots_else_the_bundled_examples(
    app: typer.Typer, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Issue 9 changed this: without ./robots, lint checks the bundled examples (it used
    # to be OR110), so an installed package works from any folder.
    monkeypatch.chdir(tmp_path)
    code, out = run(app)
    assert code == 0 and "2 files, 0 errors" in out, out
    shutil.copytree(CASES / "valid" / "tiny_arm", tmp_path / "robots" / "tiny_arm")
    code, out = run(app)
    assert code == 0 and "1 file," in out


def test_shipped_robots_lint_clean() -> None:
    """The real CLI over robots/: the shipped descriptions have no errors or warnings."""
    from openral_cfg.cli import app as real_app

    result = runner.invoke(real_app, ["lint", "--strict", str(REPO / "robots")])
    assert result.exit_code == 0, result.output
    assert "2 files" in result.output


def test_a_folder_without_robot_files_is_an_error(app: typer.Typer, tmp_path: Path) -> None:
    (tmp_path / "robots").mkdir()
    code, out = run(app, str(tmp_path / "robots"))
    assert code == 1 and "OR110" in out and "no robot.yaml under" in out
