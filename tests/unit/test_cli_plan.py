"""`openral plan`: resolution, exit codes, atomic output, nothing written on rejection."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from openral_cfg import atomic
from openral_cfg.cli import app
from openral_cfg.description.models import MjcfFacts
from openral_cfg.lint.pipeline import lint_file

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "robots"
runner = CliRunner()


def run(*args: str) -> tuple[int, str, str]:
    result = runner.invoke(app, ["plan", *args])
    return result.exit_code, result.stdout, result.stderr


def fixture_args(robot: str = "twocam") -> list[str]:
    return ["--robot", robot, "--robots-dir", str(FIXTURES)]


@pytest.mark.parametrize("name", ["twocam", "bare_arm"])
def test_fixture_facts_match_the_real_mjcf(name: str) -> None:
    """The JSON facts the compiler tests use are what the lint pipeline extracts."""
    result = lint_file(FIXTURES / name / "robot.yaml", FIXTURES)
    assert not [d for d in result.diagnostics if d.is_error]
    saved = MjcfFacts.model_validate_json((FIXTURES / name / "mjcf_facts.json").read_text())
    assert result.mjcf == saved


def test_compiles_to_json_on_stdout() -> None:
    code, out, _ = run(
        *fixture_args(), "--enable-octomap", "--enable-object-detector", "--format", "json"
    )
    assert code == 0
    plan = json.loads(out)
    assert plan["detection_camera"]["sensor_id"] == "cam_north"
    assert plan["robot"]["description_path"] == "twocam/robot.yaml"
    assert plan["scene"] == "kitchen"
    assert plan["kernel"]["world_voxel_enabled"] is True


def test_default_format_is_the_summary() -> None:
    code, out, _ = run(*fixture_args())
    assert code == 0
    assert "checks: envelope, self_collision (= baseline)" in out


def test_kernel_check_flag_tristate() -> None:
    """Not typed: default on, and a robot without capsules only warns. Typed: rejected."""
    code, out, err = run(*fixture_args("bare_arm"), "--enable-octomap", "--format", "json")
    assert code == 0 and "OR406" in err
    options = json.loads(out)["options"]
    assert options["enable_octomap_kernel_check"] is True
    assert options["octomap_kernel_check_explicit"] is False
    code, out, err = run(
        *fixture_args("bare_arm"), "--enable-octomap", "--enable-octomap-kernel-check"
    )
    assert code == 1 and out == "" and "OR405" in err
    code, out, _ = run(
        *fixture_args("bare_arm"),
        "--enable-octomap",
        "--no-enable-octomap-kernel-check",
        "--format",
        "json",
    )
    assert code == 0
    assert json.loads(out)["options"]["enable_octomap_kernel_check"] is False


def test_rejection_exits_1_with_diagnostics_on_stderr(tmp_path: Path) -> None:
    target = tmp_path / "plan.json"
    code, out, err = run(*fixture_args(), "--enable-object-detector", "-o", str(target))
    assert code == 1
    assert out == ""
    assert "OR401" in err and "--no-enable-octomap-kernel-check" in err
    assert not target.exists()
    assert list(tmp_path.iterdir()) == []  # no temp file left either


def test_output_file_is_written_atomically(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    target = tmp_path / "plan.json"
    target.write_text("old\n")
    replaced: list[tuple[str, str]] = []
    real_replace = os.replace

    def spy(src: str, dst: str) -> None:
        replaced.append((str(src), str(dst)))
        assert Path(src).parent == tmp_path  # temp file in the same folder
        real_replace(src, dst)

    monkeypatch.setattr(atomic.os, "replace", spy)
    code, out, _ = run(*fixture_args(), "--format", "json", "-o", str(target))
    assert code == 0 and out == ""
    assert replaced and replaced[0][1] == str(target)
    assert json.loads(target.read_text())["robot"]["name"] == "twocam"
    assert [p.name for p in tmp_path.iterdir()] == ["plan.json"]


def test_failed_write_keeps_the_old_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    target = tmp_path / "plan.json"
    target.write_text("old\n")

    def boom(src: str, dst: str) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(atomic.os, "replace", boom)
    code, _, err = run(*fixture_args(), "-o", str(target))
    assert code == 1 and "disk full" in err
    assert target.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["plan.json"]


@pytest.mark.parametrize(
    "robot",
    ["../robots/panda_mobile", "/etc/passwd", "nope", "has space", "twocam/../../x"],
)
def test_names_that_do_not_resolve_inside_robots_dir_are_or413(robot: str) -> None:
    code, out, err = run("--robot", robot, "--robots-dir", str(FIXTURES))
    assert code == 1 and out == ""
    assert "OR413" in err


def test_symlink_escape_is_refused(tmp_path: Path) -> None:
    robots = tmp_path / "robots"
    robots.mkdir()
    outside = tmp_path / "outside"
    shutil.copytree(FIXTURES / "twocam", outside)
    (robots / "twocam").symlink_to(outside, target_is_directory=True)
    code, _, err = run("--robot", "twocam", "--robots-dir", str(robots))
    assert code == 1
    assert "OR413" in err and "outside" in err


def test_a_path_names_a_robot_file() -> None:
    code, out, _ = run("--robot", str(FIXTURES / "twocam" / "robot.yaml"), "--format", "json")
    assert code == 0
    assert json.loads(out)["robot"]["description_path"] == "twocam/robot.yaml"
    code, out, _ = run("--robot", str(FIXTURES / "twocam"), "--format", "json")
    assert code == 0


def test_lint_errors_stop_the_compile(tmp_path: Path) -> None:
    robots = tmp_path / "robots"
    shutil.copytree(FIXTURES / "twocam", robots / "twocam")
    yaml_file = robots / "twocam" / "robot.yaml"
    yaml_file.write_text(
        yaml_file.read_text().replace("mjcf_camera: cam_south", "mjcf_camera: nah")
    )
    code, out, err = run("--robot", "twocam", "--robots-dir", str(robots))
    assert code == 1 and out == ""
    assert "OR414" in err and "OR306" in err


def test_hardware_robot_gets_no_scene_unless_asked() -> None:
    code, out, _ = run(*fixture_args("hw_rover"), "--format", "json")
    assert code == 0
    assert json.loads(out)["scene"] is None
    code, _, err = run(*fixture_args("hw_rover"), "--scene", "kitchen")
    assert code == 1 and "OR415" in err


@pytest.mark.parametrize(
    "args",
    [
        ["--set", "no_equals_sign"],
        ["--format", "html"],
        ["--scene", "../kitchen"],
        ["--bogus"],
        ["-o", "/nonexistent-dir/plan.json"],
    ],
)
def test_usage_errors_exit_2(args: list[str]) -> None:
    code, out, _ = run(*fixture_args(), *args)
    assert code == 2 and out == ""


def test_missing_robot_option_is_usage() -> None:
    assert run()[0] == 2


def test_overrides_are_typed(tmp_path: Path) -> None:
    code, out, _ = run(
        *fixture_args(),
        "--enable-octomap",
        "--set",
        "octomap_server.resolution=0.1",
        "--format",
        "json",
    )
    assert code == 0
    nodes = {c["name"]: c for c in json.loads(out)["components"]}
    assert nodes["octomap_server"]["params"]["resolution"] == 0.1
    code, _, err = run(*fixture_args(), "--set", "octomap_server.resolution=0.1")
    assert code == 1 and "OR407" in err and "--enable-octomap" in err
    code, _, err = run(*fixture_args(), "--set", "safety_kernel.max_joint_speed_factor=0.9")
    assert code == 1 and "OR404" in err


@pytest.mark.parametrize("fmt", ["summary", "yaml", "json", "launch", "dot", "mermaid"])
def test_every_format_from_the_cli(fmt: str) -> None:
    code, out, _ = run(*fixture_args(), "--format", fmt)
    assert code == 0 and out.endswith("\n")


def test_output_file_gets_the_usual_permissions(tmp_path: Path) -> None:
    target = tmp_path / "plan.json"
    old = os.umask(0o022)
    try:
        code, _, _ = run(*fixture_args(), "--format", "json", "-o", str(target))
    finally:
        os.umask(old)
    assert code == 0
    assert target.stat().st_mode & 0o777 == 0o644  # not mkstemp's 0600
