"""`--pipeline on` at compile time: the stage, the latency in whole ticks (OR456), and
the kernel's voxel deadline never exceeded by latency + grid period (OR457)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from openral_cfg.cli import app
from openral_cfg.compose import compile_robot
from openral_cfg.contracts.options import LaunchOptions

ROBOTS = Path(__file__).resolve().parents[2] / "robots"
PERCEPTION = ["--enable-octomap", "--enable-object-detector"]
runner = CliRunner()


def plan(*flags: str) -> tuple[int, str]:
    result = runner.invoke(app, ["plan", "--robot", "panda_mobile", "--robots-dir",
                                 str(ROBOTS), "--format", "json", *flags])
    return result.exit_code, result.stdout + result.stderr


def test_the_default_latency_is_one_perception_period() -> None:
    code, out = plan(*PERCEPTION, "--no-enable-octomap-kernel-check", "--pipeline", "on")
    assert code == 0, out
    p = json.loads(out)
    assert p["options"]["pipeline"] is True
    assert p["pipeline"] == {
        "components": ["octomap_server", "voxel_bridge", "object_detector", "world_state"],
        "latency_s": 0.2, "latency_ticks": 10, "base_hz": 50.0,
        "kernel_grid_age_max_s": None,
        # Only the stage reads the depth camera: the worker renders it (test_worker_render).
        "worker_cameras": ["front_depth"]}


def test_off_is_the_serial_plan() -> None:
    code, out = plan(*PERCEPTION, "--no-enable-octomap-kernel-check", "--pipeline", "off")
    assert code == 0, out
    assert json.loads(out)["pipeline"] is None
    # Nothing to pipeline without perception: serial, whatever was asked.
    code, out = plan("--pipeline", "on")
    assert code == 0 and json.loads(out)["pipeline"] is None


@pytest.mark.parametrize("latency", ["0.03", "0.001", "0.5001"])
def test_a_latency_between_ticks_is_refused(latency: str) -> None:
    code, out = plan(*PERCEPTION, "--no-enable-octomap-kernel-check", "--pipeline", "on",
                     "--perception-latency", latency)
    assert code == 1
    assert "OR456" in out and "whole number" in out


def test_a_latency_past_the_kernel_deadline_is_refused_at_compile_time() -> None:
    # Voxel check on (the clear start allows it): deadline 1.0 s, grids at 5 Hz.
    code, out = plan(*PERCEPTION, "--start", "clear", "--pipeline", "on",
                     "--perception-latency", "0.9")
    assert code == 1
    assert "OR457" in out and "1.1 s old" in out and "world_voxel_deadline_s 1 s" in out
    # The largest latency that fits: 0.8 + 0.2 = 1.0, the deadline itself.
    code, out = plan(*PERCEPTION, "--start", "clear", "--pipeline", "on",
                     "--perception-latency", "0.8")
    assert code == 0, out
    assert json.loads(out)["pipeline"]["kernel_grid_age_max_s"] == 1.0
    # With the voxel check off there is no kernel deadline to meet.
    code, out = plan(*PERCEPTION, "--no-enable-octomap-kernel-check", "--pipeline", "on",
                     "--perception-latency", "0.9")
    assert code == 0, out


def test_the_deadline_is_never_raised_to_make_room() -> None:
    """A --set can only tighten the kernel's deadline (OR404 for a longer one); a
    tightened deadline is what the latency is judged against."""
    code, out = plan(*PERCEPTION, "--start", "clear", "--pipeline", "on",
                     "--perception-latency", "0.9",
                     "--set", "safety_kernel.world_voxel_deadline_s=2.0")
    assert code == 1 and "OR404" in out
    options = LaunchOptions(enable_octomap=True, enable_object_detector=True, start="clear",
                            pipeline=True, perception_latency_s=0.4,
                            overrides=({"component": "safety_kernel",
                                        "param": "world_voxel_deadline_s", "value": "0.5"},))
    compiled = compile_robot("panda_mobile", ROBOTS, options)
    assert compiled.plan is None
    assert [d.code for d in compiled.diagnostics if d.is_error] == ["OR457"]


def test_a_plan_file_keeps_its_pipeline_and_refuses_the_flag(tmp_path: Path) -> None:
    code, out = plan(*PERCEPTION, "--no-enable-octomap-kernel-check", "--pipeline", "on")
    assert code == 0
    path = tmp_path / "plan.json"
    path.write_text(out)
    result = runner.invoke(app, ["run", str(path), "--robots-dir", str(ROBOTS),
                                 "--pipeline", "off"])
    assert result.exit_code == 2
    assert "--pipeline" in result.output
