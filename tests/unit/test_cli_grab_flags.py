"""`openral run --grab/--start`: bad input is a diagnostic or a usage error, never a run."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from openral_cfg.cli import app

ROBOTS = Path(__file__).resolve().parents[2] / "robots"
runner = CliRunner()


def _run(*args: str) -> tuple[int, str]:
    result = runner.invoke(app, ["run", "--robot", "panda_mobile", "--robots-dir", str(ROBOTS),
                                 *args])
    return result.exit_code, result.output


@pytest.mark.parametrize("flag", ["--grab", "--start"])
def test_a_label_that_is_not_a_name_is_a_usage_error(flag: str) -> None:
    code, out = _run("--enable-octomap", "--enable-object-detector", flag, "mug;rm -rf")
    assert code == 2 and "is not a name" in out and "Traceback" not in out


def test_grab_without_perception_is_OR450_and_runs_nothing() -> None:
    code, out = _run("--grab", "mug")
    assert code == 1
    assert "panda_mobile/robot.yaml: OR450 error" in out and "hint:" in out


def test_unknown_start_is_OR452_with_the_known_ones() -> None:
    code, out = _run("--start", "sofa")
    assert code == 1
    assert "OR452 error: scene kitchen has no start pose 'sofa'" in out
    assert "start poses in kitchen: clear" in out


def test_plan_file_takes_no_grab_flag(tmp_path: Path) -> None:
    plan = tmp_path / "plan.json"
    plan.write_text("{}")
    result = runner.invoke(app, ["run", str(plan), "--grab", "mug"])
    assert result.exit_code == 2


def test_recall_without_the_detector_is_OR453_and_runs_nothing() -> None:
    code, out = _run("--recall", "mug")
    assert code == 1
    assert "panda_mobile/robot.yaml: OR453 error: --recall mug needs the object detector" \
        in out
    assert "hint: pass --enable-octomap --enable-object-detector" in out
    assert "run panda_mobile" not in out  # refused before anything ran


@pytest.mark.parametrize("flag", ["--recall", "--grab"])
def test_a_label_no_detector_class_matches_is_OR454_before_the_run(flag: str) -> None:
    code, out = _run("--enable-octomap", "--enable-object-detector", "--start", "clear",
                     flag, "spoon")
    assert code == 1
    assert f"OR454 error: {flag} spoon: no object of scene kitchen is labelled like" in out
    assert "labels the detector knows in kitchen: apple, banana, bottle, bowl, can, mug" in out
    assert "run panda_mobile" not in out


def test_recall_is_checked_against_a_plan_files_options(tmp_path: Path) -> None:
    compiled = runner.invoke(app, ["plan", "--robot", "panda_mobile", "--robots-dir",
                                   str(ROBOTS), "--format", "json"])
    assert compiled.exit_code == 0
    plan = tmp_path / "plan.json"
    plan.write_text(compiled.stdout)
    result = runner.invoke(app, ["run", str(plan), "--robots-dir", str(ROBOTS),
                                 "--recall", "mug"])
    assert result.exit_code == 1 and f"{plan}: OR453 error" in result.output
