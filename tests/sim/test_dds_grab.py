"""`openral run --grab LABEL --transport dds` (issue 20, part 3): the grab over DDS, on
real Cyclone DDS, no mocks.

The task controller runs as its own process; the referee (GrabMonitor) runs in the
simulator's process on its MuJoCo after every tick, exactly as in-process; the run ends
when the task has (done, or aborted and 1 s later), by a final lockstep acknowledgement.

What is compared with the in-process run of the same plan and seed, and why it can be:
the lockstep runs the in-process schedule, so the task sees the same inputs on the same
ticks. The only inexact part of the wire is a transform's rotation (matrix -> quaternion
-> matrix, ~1e-16; wire/convert.py), which moves the detections by 1e-9 to 1e-6 m and
the mug's final height by ~1e-5 m. The phases (their sequence, their details as printed)
and the tick the run ends on are decisions taken on those inputs; in every run measured
they were identical to the tick. Their times are asserted to within one task-controller
period (a decision flips only if an input sits within ~1e-6 of its threshold), the
sequence exactly.

Loopback Cyclone configuration (`lo`, multicast off) for every participant, a leased
domain id per test, every wait bounded, every process started here ended by its pid and
every process of the run gone afterwards (pid_gone).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from conftest import ROBOTS, SCENES, kitchen_copy, pid_gone

from openral_cfg import compose
from openral_cfg.compiler.plan import RuntimePlan
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.contracts.report import RunReport
from openral_cfg.kinds.task_controller import TaskControllerParams
from openral_cfg.runner.inprocess import RunSettings, run_plan
from openral_cfg.transport.dds import lease_domain_id, loopback_config

pytestmark = [pytest.mark.sim, pytest.mark.scenario]

OPENRAL = [sys.executable, "-m", "openral_cfg.cli"]
README_FLAGS = ["--enable-octomap", "--no-enable-octomap-kernel-check",
                "--enable-object-detector"]
# What `openral run` compiles from README_FLAGS + --grab mug (the check's "no" is explicit).
GRAB = LaunchOptions(enable_octomap=True, enable_octomap_kernel_check=False,
                     octomap_kernel_check_explicit=True, enable_object_detector=True,
                     grab="mug")
GRAB_MAX_DURATION_S = 60.0  # what `openral run --grab` runs at most (commands/run.py)
FINGER_BODIES = {"gripper0_leftfinger", "gripper0_rightfinger"}
BASE_BODY = "mobilebase0_base"
MUG = r'<body name="obj_mug" pos="1.63 0.3 0.9005"'
ENV = {**os.environ, "CYCLONEDDS_URI": loopback_config(), "MUJOCO_GL": "egl"}


def _in_process(scenes: Path) -> RunReport:
    got = run_plan(_plan(scenes), RunSettings(robots_dir=ROBOTS, scenes_dir=scenes,
                                     duration_s=GRAB_MAX_DURATION_S, recall="mug"))
    assert got.exit_code == 0 and got.report is not None, got.diagnostics
    assert got.report.grab is not None
    return got.report


def _plan(scenes: Path) -> RuntimePlan:
    """What `openral run` compiles from README_FLAGS + --grab mug with these scenes."""
    compiled = compose.compile_robot("panda_mobile", ROBOTS, GRAB, scene_given=False,
                                     scenes_dir=scenes, require_scene=True)
    assert compiled.plan is not None, compiled.diagnostics
    return compiled.plan


def _dds(scenes: Path, out: Path) -> tuple[int, dict[str, Any], str]:
    """`openral run --grab mug --transport dds`, as a user runs it; the run's own process
    ended by its pid however the test ends (its nodes end with it: ProcessGroup)."""
    lease = lease_domain_id()
    cli = subprocess.Popen(
        [*OPENRAL, "run", "--robot", "panda_mobile", "--robots-dir", str(ROBOTS),
         "--scenes-dir", str(scenes), *README_FLAGS, "--grab", "mug", "--transport", "dds",
         "--domain-id", str(lease.domain_id), "--format", "json", "--out", str(out)],
        env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        stdout, stderr = cli.communicate(timeout=400)
    finally:
        if cli.poll() is None:
            cli.kill()  # by its pid: SIGTERM would leave nothing, but the test is over
            cli.communicate(timeout=30)
        lease.release()
    assert pid_gone(cli.pid)
    report = json.loads(stdout) if stdout else {}
    return cli.returncode, report, stderr.decode()


def _processes_ended(report: dict[str, Any]) -> None:
    procs = report["dds"]["processes"]
    assert {p["name"] for p in procs} >= {"mujoco_sim", "task_controller", "safety_kernel"}
    assert all(p["end"] == "completed" for p in procs), procs
    assert all(pid_gone(p["pid"]) for p in procs), "a process outlived the run"


def _controller_period() -> float:
    node = _plan(SCENES).component("task_controller")
    assert node is not None
    return 1.0 / node.typed(TaskControllerParams).rate_hz


def _same_phases(dds: dict[str, Any], inproc: RunReport, period: float) -> None:
    assert inproc.grab is not None
    got = dds["grab"]["phases"]
    want = inproc.grab.phases
    # the same sequence, with the same details (the track, the grasp, the base pose)
    assert [(p["phase"], p["detail"]) for p in got] == [(p.phase, p.detail) for p in want]
    for a, b in zip(got, want, strict=True):
        assert abs(a["start_s"] - b.start_s) <= period + 1e-9, (a, b)


def test_a_dds_grab_of_the_mug_succeeds_with_the_in_process_phases(tmp_path: Path) -> None:
    inproc = _in_process(SCENES)
    assert inproc.grab is not None and inproc.grab.success  # the reference itself
    code, report, err = _dds(SCENES, tmp_path / "out")
    assert code == 0, err[-3000:]
    assert report["plan_hash"] == inproc.plan_hash  # the same plan as in-process
    assert report["completed"] is True and report["fault"] is None
    _processes_ended(report)
    g = report["grab"]
    # MuJoCo's judgement, in the simulator's process: lifted, held, fingers only.
    assert g["success"], g["failures"]
    assert g["failures"] == [] and g["outcome"] == "done"
    assert g["final_height_m"] - g["rest_height_m"] >= 0.05
    assert g["min_height_last_1s_m"] - g["rest_height_m"] >= 0.05
    assert not g["kernel_estop"] and not report["kernel"]["estop"]["triggered"]
    assert g["contacts"], "MuJoCo saw no contact at all"
    for c in g["contacts"]:
        robot, other = c["robot_geom"].split("/")[0], c["other_geom"].split("/")[0]
        scene_allows = (robot in FINGER_BODIES and other == "obj_mug") or (
            robot == BASE_BODY and c["other_geom"] == "world/floor")
        assert scene_allows and c["allowed"], c
    assert {c["robot_geom"].split("/")[0] for c in g["contacts"]
            if c["other_geom"].startswith("obj_mug/")} == FINGER_BODIES
    # The kernel's counts came from the kernel's process: every command it forwarded.
    assert g["kernel_accepted"] == report["kernel"]["accepted_commands"] > 0
    # The task's account, from the task controller's process: the in-process phases.
    period = _controller_period()
    _same_phases(report, inproc, period)
    assert g["phases"][-1]["phase"] == "done"
    assert abs(g["time_to_grasp_s"] - inproc.grab.time_to_grasp_s) <= period + 1e-9
    # The run ended on the tick the task did (not the 60 s bound), as in-process.
    done_at = g["phases"][-1]["start_s"]
    assert report["timing"]["sim_s"] == pytest.approx(done_at, abs=1e-9)
    assert inproc.timing.sim_s == pytest.approx(inproc.grab.phases[-1].start_s, abs=1e-9)
    assert done_at < GRAB_MAX_DURATION_S / 2
    assert all(p["sim_time"] <= done_at + 1e-9 for p in report["dds"]["processes"])
    # --out: the simulator's process rendered the end (grab.png), as in-process.
    assert (tmp_path / "out" / "grab.png").stat().st_size > 1000
    assert json.loads((tmp_path / "out" / "report.json").read_text())["grab"] == g


def test_a_dds_grab_that_finds_nothing_aborts_exit_4_one_second_later(tmp_path: Path) -> None:
    """The mug where no view of the search shows it: the search's four views (the look
    where the base stands, then three slides of the base), aborted, exit 4 with one
    sentence, and the run ends 1 s (ABORT_LINGER_S) after the abort, the tick the
    in-process run ends on; the search's views come from the task's process."""
    scenes = kitchen_copy(tmp_path, MUG, '<body name="obj_mug" pos="0.5 1.6 0.9005"')
    inproc = _in_process(scenes)
    assert inproc.grab is not None and not inproc.grab.success
    code, report, err = _dds(scenes, tmp_path / "out")
    assert code == 4, err[-3000:]
    assert err.count("not done: the grab of 'mug' failed: not found after 4 views") == 1, err
    assert report["completed"] is True and report["fault"] is None
    _processes_ended(report)
    g = report["grab"]
    assert not g["success"] and g["outcome"] == inproc.grab.outcome
    assert [p["phase"] for p in g["phases"]] == ["recall", "search", "aborted"]
    _same_phases(report, inproc, _controller_period())
    assert [(v["arm"], v["seen"]) for v in g["views"]] == [
        (v.arm, v.seen) for v in inproc.grab.views] == [("look", False)] * 4
    assert [v["base_xy_yaw"] for v in g["views"]] == [
        list(v.base_xy_yaw) for v in inproc.grab.views]
    aborted_at = g["phases"][-1]["start_s"]
    assert report["timing"]["sim_s"] == pytest.approx(aborted_at + 1.0, abs=1e-9)
    assert inproc.timing.sim_s == pytest.approx(inproc.grab.phases[-1].start_s + 1.0,
                                                abs=1e-9)
    assert g["contacts"] == [] and not report["kernel"]["estop"]["triggered"]


def test_a_dds_grab_whose_simulator_is_killed_is_a_fault_exit_3() -> None:
    """The simulator's process SIGKILLed mid-grab (it holds the referee): exit 3 (OR544),
    and the grab block says that nothing measured it, rather than judging a missing
    object; the task's phases so far still come from the task controller's process."""
    from openral_cfg.runner.dds_run import DdsRunSettings, run_dds

    lease = lease_domain_id()
    try:
        outcome = run_dds(_plan(SCENES), DdsRunSettings(
            robots_dir=ROBOTS, scenes_dir=SCENES, duration_s=GRAB_MAX_DURATION_S,
            recall="mug", domain_id=lease.domain_id, kill_at=("mujoco_sim", 3.0),
            wall_budget_s=300))
    finally:
        lease.release()
    assert outcome.exit_code == 3
    assert [d.code for d in outcome.diagnostics or []] == ["OR544"]
    report = outcome.report
    assert report is not None and report.dds is not None and report.grab is not None
    assert report.dds.died == "mujoco_sim"
    assert all(pid_gone(p.pid) for p in report.dds.processes), "a process outlived the run"
    g = report.grab
    assert not g.success and g.outcome.startswith("still in phase ")
    assert "the simulator's process left no measurement (it ended before the run did)" \
        in g.failures
    assert not any(f.startswith("no scene object") for f in g.failures)
    assert [p.phase for p in g.phases][:3] == ["recall", "plan", "carry"]
    assert outcome.grab_image is None
