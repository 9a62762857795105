"""Inputs found by a hostile-input review: each must be a coded finding, not a traceback
or a hang."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from openral_cfg.cli import app
from openral_cfg.compiler.overrides import parse_scalar
from openral_cfg.compiler.plan import plan_to_json
from openral_cfg.compose import compile_robot
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.description.mjcf_guard import mjcf_problems
from openral_cfg.lint.pipeline import lint_file

ROBOTS = Path(__file__).resolve().parents[2] / "robots"
runner = CliRunner()


def _robot_copy(tmp_path: Path, old: str, new: str) -> Path:
    shutil.copytree(ROBOTS / "panda_mobile", tmp_path / "panda_mobile")
    path = tmp_path / "panda_mobile" / "robot.yaml"
    text = path.read_text(encoding="utf-8")
    assert old in text
    path.write_text(text.replace(old, new), encoding="utf-8")
    return path


def test_a_5000_digit_integer_is_a_finding(tmp_path: Path) -> None:
    path = _robot_copy(tmp_path, "world_voxel_max_cells: 262144",
                       "world_voxel_max_cells: " + "9" * 5001)
    codes = {d.code for d in lint_file(path).diagnostics}
    assert codes == {"OR202"}


def test_a_nul_in_the_mjcf_path_is_a_finding(tmp_path: Path) -> None:
    path = _robot_copy(tmp_path, "mjcf: panda_mobile.xml", 'mjcf: "panda\\0.xml"')
    assert {d.code for d in lint_file(path).diagnostics} == {"OR207"}


def test_set_values_that_would_crash_a_parser_stay_strings() -> None:
    deep = "[" * 5000
    assert parse_scalar(deep) == deep
    huge = "9" * 5000
    assert parse_scalar(huge) == huge


def test_a_fifo_plan_file_is_refused_without_reading_it(tmp_path: Path) -> None:
    fifo = tmp_path / "plan.json"
    os.mkfifo(fifo)
    result = runner.invoke(app, ["run", str(fifo)])
    assert result.exit_code == 1
    assert "OR503" in result.output and "not a regular file" in result.output


def test_the_mjcf_guard_bounds_what_mujoco_would_allocate_or_read() -> None:
    ok = '<mujoco><worldbody><geom type="sphere" size="0.1"/></worldbody></mujoco>'
    assert mjcf_problems(ok) == []
    assert mjcf_problems('<mujoco><asset><mesh file="x.stl"/></asset></mujoco>')
    assert mjcf_problems('<mujoco><asset><texture type="cube" fileright="/etc/x.png"/>'
                         "</asset></mujoco>")
    assert mjcf_problems('<!DOCTYPE m [<!ENTITY a "b">]><mujoco/>')
    assert mjcf_problems('<mujoco><asset><texture builtin="checker" width="60000" '
                         'height="60000"/></asset></mujoco>')
    nested = ('<mujoco><worldbody><replicate count="200"><replicate count="200">'
              '<geom size="0.1"/></replicate></replicate></worldbody></mujoco>')
    assert mjcf_problems(nested) == ["<replicate> blocks make 40000 copies (limit 10000)"]


@pytest.mark.parametrize("command", ["run", "node"])
def test_a_5000_digit_integer_in_a_plan_is_or503_not_a_traceback(tmp_path: Path,
                                                                 command: str) -> None:
    """json refuses int() of more than 4300 digits with a bare ValueError; a plan file
    with one is OR503 at its line and column, in `run` and in `node`, exit 1."""
    plan = compile_robot("panda_mobile", ROBOTS, LaunchOptions()).plan
    assert plan is not None
    text = plan_to_json(plan)
    field = '"plan_version": 1'
    assert text.count(field) == 1
    path = tmp_path / "plan.json"
    path.write_text(text.replace(field, '"plan_version": ' + "9" * 5000), encoding="utf-8")
    at = text.index(field) + len('"plan_version": ')
    line, col = text.count("\n", 0, at) + 1, at - text.rfind("\n", 0, at)
    args = ["run", str(path)] if command == "run" else [
        "node", "safety_kernel", "--plan", str(path)]
    result = runner.invoke(app, args, catch_exceptions=False)
    assert result.exit_code == 1, result.output
    assert result.output.startswith(
        f"{path}:{line}:{col}: OR503 error: an integer of 5000 digits (more than 4300)")
    assert "Traceback" not in result.output and "set_int_max_str_digits" not in result.output
