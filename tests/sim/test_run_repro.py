"""`openral run` end to end on MuJoCo: kernel outcomes, the lift, plan refusal, faults."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import json
import math
import time
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import pytest
from typer.testing import CliRunner

from openral_cfg.cli import app
from openral_cfg.compiler.plan import RuntimePlan
from openral_cfg.components.task_controller import TaskController
from openral_cfg.compose import compile_robot
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.contracts.report import RunReport, render_text
from openral_cfg.runner.inprocess import RunOutcome, RunSettings, run_plan, task_script_plan
from openral_cfg.safety.posture import is_baseline

ROOT = Path(__file__).resolve().parents[2]
ROBOTS = ROOT / "robots"
SCENES = ROOT / "scenes"
SETTINGS = RunSettings(robots_dir=ROBOTS, scenes_dir=SCENES, duration_s=2.0, seed=0)
MAIN_FLAGS = ["--enable-octomap", "--no-enable-octomap-kernel-check",
              "--enable-object-detector", "--recall", "mug"]
runner = CliRunner()

pytestmark = pytest.mark.sim


def _plan(**flags: Any) -> RuntimePlan:
    compiled = compile_robot("panda_mobile", ROBOTS, LaunchOptions(**flags))
    assert compiled.plan is not None, compiled.diagnostics
    return compiled.plan


def _run(plan: RuntimePlan, duration: float = 2.0, recall: str | None = None) -> RunOutcome:
    settings = RunSettings(robots_dir=ROBOTS, scenes_dir=SCENES, duration_s=duration,
                           recall=recall)
    return run_plan(plan, settings)


@pytest.fixture(scope="module")
def main_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], Path]:
    out = tmp_path_factory.mktemp("main_run")
    result = runner.invoke(app, ["run", "--robot", "panda_mobile", "--robots-dir", str(ROBOTS),
                                 *MAIN_FLAGS, "--duration", "3", "--format", "json",
                                 "--out", str(out)], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout), out


@pytest.fixture(scope="module")
def baseline_run() -> RunOutcome:
    return _run(_plan(enable_octomap=False), duration=1.0)


@pytest.mark.parametrize("pipeline", [False, True], ids=["serial", "pipelined"])
def test_kernel_check_on_estops_in_the_kitchen_without_motion(pipeline: bool) -> None:
    plan = _plan(enable_octomap=True, pipeline=pipeline)
    assert "world_voxel" in plan.kernel.checks
    task = plan.component("task_controller")
    assert task is not None and task.params["script"] == []  # nothing but holding home
    outcome = _run(plan, duration=0.5)
    assert outcome.exit_code == 0 and outcome.report is not None
    estop = outcome.report.kernel.estop
    assert estop.triggered and estop.kind == "world"
    # Pipelined, the first grid reaches the kernel L ticks after its frame: until then
    # every command is refused for want of a grid (fail-closed), then the same E-stop.
    latency = plan.pipeline.latency_ticks if plan.pipeline is not None else 0
    assert estop.step is not None and latency <= estop.step <= latency + 2
    if pipeline:
        assert outcome.report.kernel.rejected_commands.get("no_grid") == latency
    assert estop.links and estop.cell is not None
    assert estop.min_distance_m is not None and estop.min_distance_m < 0.02
    assert outcome.report.kernel.accepted_commands == 0  # nothing ever reached the robot
    # The compiler predicted it (OR455), naming the link the kernel tripped on: one of the
    # open fingers, both 1.0 cm over the counter (equal to ~1e-12 m, so either may be
    # named first, and either may be the one the kernel meets).
    (predicted,) = [d for d in plan.diagnostics if d.code == "OR455"]
    fingers = ["panda_leftfinger", "panda_rightfinger"]
    assert estop.links[0] in fingers
    fingers.remove(estop.links[0])
    named = [f", {a} is 1.0 cm from counter_back_top (also {b} 1.0 cm, panda_link7 3.0 cm,"
             for a, b in ((estop.links[0], fingers[0]), (fingers[0], estop.links[0]))]
    assert any(n in predicted.message for n in named), predicted.message
    # And the text report says it in words, in the kernel's terms.
    half = 0.05 * math.sqrt(3) / 2
    assert estop.margin_m == 0.02 and estop.voxel_half_diagonal_m == pytest.approx(half)
    text = render_text(outcome.report)
    assert (f"E-stop at step {estop.step} (t={estop.sim_time:.3f} s): {estop.links[0]} is "
            f"{(estop.min_distance_m + half) * 100:.1f} cm from a voxel (cell ") in text
    assert "; the margin is 6.3 cm (2.0 cm plus half a 5.0 cm voxel's diagonal)" in text
    assert "refused (" in text and "{" not in text


@pytest.mark.parametrize("pipeline", [False, True], ids=["serial", "pipelined"])
def test_a_quiet_voxel_bridge_goes_stale_at_the_kernel_deadline(
        pipeline: bool, monkeypatch: pytest.MonkeyPatch) -> None:
    """From the clear start (the voxel check allows it) the voxel bridge stops at 0.5 s:
    the kernel forwards the held commands until its last grid (stamp 0.4 s) is older
    than world_voxel_deadline_s, then refuses every one as stale. Pipelined, that grid
    arrived 0.2 s late, but its stamp is its frame's, so it goes stale on the same tick;
    the first grid arriving L ticks late costs L commands refused for want of a grid."""
    from openral_cfg.components.voxel_bridge import VoxelBridge

    plan = _plan(enable_octomap=True, enable_object_detector=True, start="clear",
                 pipeline=pipeline)
    quiet_at, duration = 0.5, 2.5
    if pipeline:
        settings = RunSettings(robots_dir=ROBOTS, scenes_dir=SCENES, duration_s=duration,
                               pipeline_fault_at=("voxel_bridge", quiet_at, "skip"))
    else:
        step = VoxelBridge.step
        monkeypatch.setattr(VoxelBridge, "step", lambda self, t: None
                            if t >= quiet_at - 1e-9 else step(self, t))
        settings = RunSettings(robots_dir=ROBOTS, scenes_dir=SCENES, duration_s=duration)
    outcome = run_plan(plan, settings)
    assert outcome.exit_code == 0 and outcome.report is not None
    kernel = outcome.report.kernel
    assert kernel.world_voxel_enabled and not kernel.estop.triggered
    kernel_node = plan.component("safety_kernel")
    assert kernel_node is not None
    deadline = kernel_node.params["posture"]["world_voxel_deadline_s"]
    ticks = [k / 50 for k in range(round(duration * 50) + 1)]
    last_grid = 0.4  # the last 5 Hz grid before the bridge went quiet
    stale = sum(1 for t in ticks if t - last_grid > deadline)
    latency = plan.pipeline.latency_ticks if plan.pipeline is not None else 0
    assert stale == 55
    assert kernel.rejected_commands == ({"stale": stale, "no_grid": latency} if pipeline
                                        else {"stale": stale})
    assert kernel.accepted_commands == len(ticks) - stale - latency


def test_main_run_lifts_and_recalls_the_mug(main_run: tuple[dict[str, Any], Path],
                                            baseline_run: RunOutcome) -> None:
    report, _ = main_run
    assert baseline_run.report is not None
    k = report["kernel"]
    assert k["estop"]["triggered"] is False
    # The kernel is exactly the --no-enable-octomap kernel, plus a perception topic.
    assert k["checks"] == list(baseline_run.report.kernel.checks) == ["envelope",
                                                                      "self_collision"]
    assert k["world_voxel_enabled"] is False
    main_plan = _plan(enable_octomap=True, enable_octomap_kernel_check=False,
                      enable_object_detector=True)
    assert main_plan.kernel == _plan(enable_octomap=False).kernel  # every knob, not just checks
    assert report["topics"]["/openral/world_voxels"] > 0
    assert "mug" in {o["label"] for o in report["detected_objects"]}
    truth = {g["label"]: np.array(g["xyz"]) for g in report["ground_truth"]}
    recall = report["recall"]
    assert recall["label"] == "mug" and recall["found"]
    best = np.array(recall["matches"][0]["xyz"])
    assert np.linalg.norm(best - truth["mug"]) < 0.03


def test_main_run_outputs(main_run: tuple[dict[str, Any], Path]) -> None:
    report, out = main_run
    assert {p.name for p in out.iterdir()} == {"plan.json", "report.json", "detection.png"}
    assert json.loads((out / "report.json").read_text()) == report
    schema = json.loads((ROOT / "schemas" / "report.schema.json").read_text())
    jsonschema.validate(report, schema)
    RunReport.model_validate(report)
    plan = json.loads((out / "plan.json").read_text())
    assert plan["plan_hash"] == report["plan_hash"]
    from PIL import Image

    with Image.open(out / "detection.png") as img:
        assert img.size == (640, 480)  # the 320x240 camera image, upscaled 2x for labels


def test_no_octomap_is_the_baseline(baseline_run: RunOutcome) -> None:
    report = baseline_run.report
    assert report is not None and baseline_run.exit_code == 0
    plan = _plan(enable_octomap=False)
    assert is_baseline(plan.kernel)
    assert report.topics.get("/openral/world_voxels", 0) == 0
    assert not report.kernel.estop.triggered
    assert report.kernel.accepted_commands > 0 and report.kernel.rejected_commands == {}


def test_folding_the_arm_into_itself_estops_self() -> None:
    script = [{"t": 1.5, "positions": {"panda_joint4": -3.0, "panda_joint6": 0.5}}]
    outcome = _run(task_script_plan(_plan(enable_octomap=False), script), duration=2.0)
    assert outcome.report is not None
    estop = outcome.report.kernel.estop
    assert estop.triggered and estop.kind == "self" and len(estop.links) == 2
    assert outcome.report.kernel.accepted_commands > 10  # it moved first, then stopped


def test_command_beyond_a_joint_limit_estops_envelope() -> None:
    # The finger opens slowly (0.02 m/s, within the speed bound) from home (0.04 m) to its
    # 0.05 m limit at t = 0.5 s, then keeps going: the first tick past the limit trips.
    script = [{"t": 0.5, "positions": {"panda_finger_joint1": 0.05}},
              {"t": 0.75, "positions": {"panda_finger_joint1": 0.055}}]
    outcome = _run(task_script_plan(_plan(enable_octomap=False), script), duration=0.75)
    assert outcome.report is not None
    estop = outcome.report.kernel.estop
    assert estop.triggered and estop.kind == "envelope"
    assert estop.links == ("panda_finger_joint1",)
    assert estop.sim_time == pytest.approx(0.52, abs=1e-6)
    assert "outside" in estop.detail


def test_a_jump_estops_on_speed() -> None:
    script = [{"t": 0.5, "positions": {"panda_joint1": 0.0}},
              {"t": 0.5, "positions": {"panda_joint1": 0.8}}]  # a step: 40 rad/s
    outcome = _run(task_script_plan(_plan(enable_octomap=False), script), duration=1.0)
    assert outcome.report is not None
    estop = outcome.report.kernel.estop
    assert estop.kind == "envelope" and "would move" in estop.detail
    assert estop.sim_time == pytest.approx(0.5, abs=0.03)


def test_component_fault_exits_3_names_it_and_does_not_hang(
        monkeypatch: pytest.MonkeyPatch) -> None:
    def boom(self: TaskController, t: float) -> None:
        if t >= 0.2:
            raise RuntimeError("injected failure")

    monkeypatch.setattr(TaskController, "step", boom)
    started = time.monotonic()
    result = runner.invoke(app, ["run", "--robot", "panda_mobile", "--robots-dir", str(ROBOTS),
                                 "--duration", "30", "--format", "json"],
                           catch_exceptions=False)
    assert result.exit_code == 3
    assert time.monotonic() - started < 60
    report = json.loads(result.stdout)
    assert report["fault"]["component"] == "task_controller"
    assert "injected failure" in report["fault"]["message"]
    assert report["completed"] is False
    assert report["timing"]["sim_s"] == pytest.approx(0.2, abs=0.03)


def test_same_seed_same_report() -> None:
    plan = _plan(enable_octomap=True, enable_octomap_kernel_check=False,
                 enable_object_detector=True)
    a, b = (_run(plan, duration=1.0, recall="mug").report for _ in range(2))
    assert a is not None and b is not None
    strip: Any = {"timing": True, "kernel": {"check_ms_mean", "check_ms_max"}}  # wall clock
    assert a.model_dump(exclude=strip) == b.model_dump(exclude=strip)


def test_a_compiled_plan_file_runs(tmp_path: Path) -> None:
    plan = runner.invoke(app, ["plan", "--robot", "panda_mobile", "--robots-dir", str(ROBOTS),
                               "--format", "json"], catch_exceptions=False)
    assert plan.exit_code == 0, plan.output
    path = tmp_path / "plan.json"
    path.write_text(plan.stdout)
    result = runner.invoke(app, ["run", str(path), "--robots-dir", str(ROBOTS),
                                 "--duration", "0.2"], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    assert "no E-stop" in result.stdout and "envelope, self_collision" in result.stdout
