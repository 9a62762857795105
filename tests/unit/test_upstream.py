"""The upstream OpenRAL format ("0.2"): reader, conversion, the reference files, plans.

The reference files are the three real upstream descriptions beside the design notes
(not part of the project). They are looked for at $OPENRAL_UPSTREAM_ROBOTS, else at
../shared/reference/upstream-robots beside the checkout (where CI always has them). Their
tests skip when the folder is absent, except under CI (CI set): there they fail, so a CI
run without the files cannot pass with those checks silently gone."""

from __future__ import annotations

import json
import math
import os
import shutil
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from openral_cfg.cli import app
from openral_cfg.compose import compile_robot
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.description.models import CollisionGeometry
from openral_cfg.description.upstream_convert import centred_capsule_origin
from openral_cfg.geometry import rpy_to_matrix
from openral_cfg.lint.pipeline import lint_file
from openral_cfg.model.kinematics import CapsuleSet, KinematicTree
from openral_cfg.runner.inprocess import RunSettings, run_plan
from openral_cfg.safety.params import BASELINE_CHECKS

CASES = Path(__file__).resolve().parent.parent / "cases"
VALID = CASES / "valid"
# CI clones the project with shared/ beside it; a developer checkout has it at ../shared.
_BESIDE = Path(__file__).resolve().parents[3] / "shared" / "reference" / "upstream-robots"
REFERENCE = Path(os.environ.get("OPENRAL_UPSTREAM_ROBOTS", str(_BESIDE)))
_WHERE = (f"{REFERENCE} ($OPENRAL_UPSTREAM_ROBOTS, else ../shared/reference/upstream-robots "
          "beside the checkout)")
if REFERENCE.is_dir():
    needs_reference = pytest.mark.upstream_reference  # a plain label: nothing to add
elif os.environ.get("CI"):  # the same switch as the pinned hypothesis profile (conftest)
    needs_reference = pytest.mark.usefixtures("_reference_missing_in_ci")
else:
    needs_reference = pytest.mark.skip(reason=f"upstream reference robots not at {_WHERE}")


@pytest.fixture
def _reference_missing_in_ci() -> None:
    pytest.fail(f"CI is set but the upstream reference robots are not at {_WHERE}")
PERCEPTION = LaunchOptions(
    enable_octomap=True,
    enable_octomap_kernel_check=False,
    octomap_kernel_check_explicit=True,
    enable_object_detector=True,
    scene=None,
)
runner = CliRunner()


def _codes(path: Path) -> Counter[tuple[str, int]]:
    return Counter((d.code, d.line) for d in lint_file(path).diagnostics)


# --- conversion -------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(20))
def test_centred_capsule_converts_to_the_same_segment(seed: int) -> None:
    rng = np.random.default_rng(seed)
    xyz_rpy = tuple(rng.uniform(-1.5, 1.5, 6))
    length = float(rng.uniform(0.0, 0.5))
    rot = rpy_to_matrix(xyz_rpy[3:])
    centre = np.asarray(xyz_rpy[:3])
    half = rot @ np.array([0.0, 0.0, length / 2])
    upstream_ends = {tuple(np.round(centre - half, 12)), tuple(np.round(centre + half, 12))}
    start = np.asarray(centred_capsule_origin(xyz_rpy, length)[:3])
    end = start + rot[:, 2] * length  # format 1: from the origin along +z
    assert {tuple(np.round(start, 12)), tuple(np.round(end, 12))} == upstream_ends


def test_converted_capsules_are_where_upstream_meant_them() -> None:
    """Hand computation for up_arm at q = 0: link2 sits at z = 0.4 rotated +90° about x;
    its capsule is centred 0.125 m along link2's y with the shape's z turned onto y
    (rpy -90° about x), 0.25 m long. So it runs along base z from 0.4 to 0.65."""
    desc = lint_file(VALID / "up_arm" / "robot.yaml").description
    assert desc is not None
    tree = KinematicTree(desc.joints, desc.base_frame)
    caps = CapsuleSet(desc.collision_geometry, tree)
    start, end = caps.segments(tree.link_poses(np.zeros(len(tree.movable_names)))[None][0])
    by_link = {link: (start[0, i], end[0, i]) for i, link in enumerate(caps.links)}
    np.testing.assert_allclose(by_link["link2"][0], [0.0, 0.0, 0.4], atol=1e-9)
    np.testing.assert_allclose(by_link["link2"][1], [0.0, 0.0, 0.65], atol=1e-9)
    # link1: centred at z = 0.15 of link1 (at z = 0.1), 0.3 long: base z 0.1 .. 0.4.
    np.testing.assert_allclose(by_link["link1"][0], [0.0, 0.0, 0.1], atol=1e-9)
    np.testing.assert_allclose(by_link["link1"][1], [0.0, 0.0, 0.4], atol=1e-9)
    geometry = {g.link_name: g for g in desc.collision_geometry}
    assert isinstance(geometry["link1"], CollisionGeometry)
    assert geometry["link1"].origin_xyz_rpy == pytest.approx((0, 0, 0, 0, 0, 0), abs=1e-12)


def test_root_frame_becomes_a_fixed_joint_from_base_frame() -> None:
    desc = lint_file(VALID / "up_mobile" / "robot.yaml").description
    assert desc is not None
    mount = next(j for j in desc.joints if j.child_link == "arm_base")
    assert (mount.name, mount.joint_type, mount.parent_link) == (
        "base_link_to_arm_base", "fixed", "base_link")
    assert mount.origin_xyz == (0.1, 0.0, 0.4)
    assert mount.origin_rpy == pytest.approx((0.0, 0.0, math.pi / 2))
    tree = KinematicTree(desc.joints, desc.base_frame)
    poses = tree.link_poses(np.zeros(len(tree.movable_names)))[0]
    # joint1 is 0.1 m above arm_base, which is 0.4 m up and 0.1 m forward of base_link.
    np.testing.assert_allclose(poses[tree.link_index["link1"]][:3, 3], [0.1, 0.0, 0.5],
                               atol=1e-12)


def test_absent_speed_factor_takes_upstreams_default() -> None:
    mobile = lint_file(VALID / "up_mobile" / "robot.yaml").description
    arm = lint_file(VALID / "up_arm" / "robot.yaml").description
    assert mobile is not None and arm is not None
    assert mobile.safety.max_joint_speed_factor == 0.7  # not set: upstream's 0.7
    assert arm.safety.max_joint_speed_factor == 0.5  # set in the file


def test_mapped_kinds_roles_and_dropped_plumbing() -> None:
    desc = lint_file(VALID / "up_arm" / "robot.yaml").description
    assert desc is not None
    assert desc.embodiment_kind == "fixed_manipulator"
    assert desc.sim is None  # upstream's sim block names no MJCF: a hardware description
    assert [s.name for s in desc.sensors] == ["scene_camera", "scene_depth"]  # imu not carried
    assert all(j.sim_joint_name is None for j in desc.joints)  # "1", "arm/2": HAL plumbing
    assert {j.name: j.role for j in desc.joints}["hand_joint"] == "other"  # unknown -> other


# --- typos ------------------------------------------------------------------------------


def test_upstream_key_typos_are_errors_with_did_you_mean() -> None:
    found = lint_file(CASES / "invalid" / "up_typos" / "robot.yaml").diagnostics
    hints = {d.message.split("'")[1]: d.hint for d in found if d.code == "OR201"}
    assert hints == {
        "actuator_knd": "did you mean 'actuator_kind'?",
        "has_visoin": "did you mean 'has_vision'?",
        "max_ee_sped_m_s": "did you mean 'max_ee_speed_m_s'?",
        "mjfc": "did you mean 'mjcf'?",
        "mjcf_cam": "did you mean 'mjcf_camera'?",
    }
    assert all(d.is_error for d in found if d.code == "OR201")


# --- hostile assets ----------------------------------------------------------------------


def test_urdf_with_an_entity_is_refused_before_parsing(tmp_path: Path) -> None:
    robot = tmp_path / "up_arm"
    shutil.copytree(VALID / "up_arm", robot)
    secret = tmp_path / "secret.txt"
    secret.write_text("top secret")
    (robot / "up_arm.urdf").write_text(
        f'<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x SYSTEM "file://{secret}">]>'
        '<robot name="up_arm"><link name="&x;"/></robot>'
    )
    found = lint_file(robot / "robot.yaml").diagnostics
    assert [(d.code, d.line) for d in found if d.is_error] == [("OR339", 8)]
    assert all("top secret" not in d.message for d in found)


# --- the three reference files ------------------------------------------------------------

# Every finding on each real upstream file, as (code, line); docs/upstream-format.md says
# why each one is a real defect (or, for infos, a check that could not run).
REFERENCE_FINDINGS = {
    "panda_mobile": {
        ("OR336", 27): 1,  # footprint_radius 0.35 < 0.4301 circumscribed radius
        ("OR338", 60): 1,  # rd:panda_description cannot be read offline
        ("OR342", 61): 1,  # root_frame panda_link0 roots no joint (joint1 hangs off base_link)
        ("OR333", 106): 1,  # base_x on the default z axis
        ("OR333", 116): 1,  # base_y on the default z axis
        ("OR334", 130): 1,  # base_yaw limited to ±pi on an omni base
        ("OR210", 256): 1,  # end_effectors[0].parent_link (upstream drops it)
        ("OR210", 258): 1,  # end_effectors[0].grasp_force_n (upstream drops it)
        ("OR210", 278): 1,  # capabilities.has_humanoid_balance (upstream drops it)
        ("OR343", 390): 1,  # wrist framed on panda_hand: not in joints[], URDF unread
        ("OR330", 449): 1,  # front_depth renders from shoulder_left's camera, other frame
        ("OR341", 508): 1,  # [panda_link5, panda_link7] is not disabled in the SRDF
    },
    "franka_panda": {
        ("OR338", 37): 1,  # rd:panda_description
        ("OR338", 38): 1,  # rd:panda_mj_description
        ("OR320", 137): 1,  # panda_gripper hangs off panda_hand, which no joint produces
        ("OR314", 204): 1,  # no liftable RGB camera
        ("OR315", 204): 1,  # no depth sensor
        ("OR304", 207): 1,  # camera 'top' framed on world
    },
    "widowx": {
        ("OR338", 32): 1,  # menagerie:trossen_wx250s
        ("OR314", 124): 1,  # no liftable RGB camera
        ("OR315", 124): 1,  # no depth sensor
        ("OR317", 127): 1,  # camera 'top' framed on 'overhead_camera', in no file
    },
}


@needs_reference
@pytest.mark.parametrize("name", sorted(REFERENCE_FINDINGS))
def test_reference_file_findings(name: str) -> None:
    result = lint_file(REFERENCE / name / "robot.yaml")
    assert result.description is not None  # loads: no schema error
    assert result.source_format == "openral/0.2"
    assert _codes(REFERENCE / name / "robot.yaml") == Counter(REFERENCE_FINDINGS[name])


@needs_reference
def test_panda_mobile_plan_is_blocked_by_exactly_its_lint_errors() -> None:
    compiled = compile_robot("panda_mobile", REFERENCE, PERCEPTION)
    assert compiled.plan is None
    errors = sorted((d.code, d.line) for d in compiled.diagnostics if d.is_error)
    assert errors == [("OR333", 106), ("OR333", 116), ("OR336", 27), ("OR414", 0)]


@needs_reference
def test_panda_mobile_with_its_blocking_defects_fixed_plans_on_shoulder_left(
    tmp_path: Path,
) -> None:
    shutil.copytree(REFERENCE / "panda_mobile", tmp_path / "panda_mobile")
    path = tmp_path / "panda_mobile" / "robot.yaml"
    text = path.read_text()
    text = text.replace("footprint_radius: 0.35", "footprint_radius: 0.431")
    for link, axis in (("base_x_link", "[1, 0, 0]"), ("base_y_link", "[0, 1, 0]")):
        text = text.replace(f'    child_link: "{link}"\n',
                            f'    child_link: "{link}"\n    axis_xyz: {axis}\n')
    path.write_text(text)
    compiled = compile_robot("panda_mobile", tmp_path, PERCEPTION)
    plan = compiled.plan
    assert plan is not None, compiled.diagnostics
    assert plan.detection_camera is not None
    assert plan.detection_camera.sensor_id == "shoulder_left"
    assert plan.detection_camera.frame_id == "shoulder_left_optical_frame"
    assert plan.kernel.checks == BASELINE_CHECKS and not plan.kernel.world_voxel_enabled
    assert plan.robot.source_format == "openral/0.2"
    assert plan.component("mujoco_sim") is None and plan.tf_broadcasts == ()


# --- plans and run ------------------------------------------------------------------------


def test_upstream_robot_compiles_a_hardware_plan() -> None:
    compiled = compile_robot("up_mobile", VALID, PERCEPTION)
    plan = compiled.plan
    assert plan is not None, compiled.diagnostics
    assert plan.robot.source_format == "openral/0.2"
    assert plan.detection_camera is not None and plan.detection_camera.sensor_id == "front_camera"
    assert plan.liftable_cameras == ("front_camera",)
    assert [(r.sensor, r.reason) for r in plan.rejected_cameras] == [
        ("hand_camera", "framed_on_robot_link")]
    assert plan.kernel.checks == BASELINE_CHECKS
    assert plan.kernel.max_joint_speed_factor == 0.7
    kinds = {c.kind for c in plan.components}
    assert "mujoco_sim" not in kinds and "sim_sensor_bridge" not in kinds
    octomap = plan.component("octomap_server")
    assert octomap is not None and "/openral/cameras/front_depth/points" in octomap.subscribes
    format1 = compile_robot("real_hardware_no_sim", VALID, LaunchOptions(scene=None)).plan
    assert format1 is not None and format1.robot.source_format == "openral-cfg/1"


def test_run_refuses_a_plan_without_a_simulator(tmp_path: Path) -> None:
    plan = compile_robot("up_mobile", VALID, PERCEPTION).plan
    assert plan is not None
    outcome = run_plan(plan, RunSettings(robots_dir=VALID, scenes_dir=tmp_path, duration_s=0.1))
    assert outcome.exit_code == 1 and outcome.report is None
    assert [d.code for d in outcome.diagnostics] == ["OR520"]
    plan_file = tmp_path / "plan.json"
    result = runner.invoke(app, ["plan", "--robot", "up_mobile", "--robots-dir", str(VALID),
                                 "--format", "json", "-o", str(plan_file)])
    assert result.exit_code == 0, result.output
    assert json.loads(plan_file.read_text())["robot"]["source_format"] == "openral/0.2"
    result = runner.invoke(app, ["run", str(plan_file), "--robots-dir", str(VALID)])
    assert result.exit_code == 1
    assert "OR520" in result.output and "Traceback" not in result.output


@needs_reference
@pytest.mark.parametrize("name", sorted(REFERENCE_FINDINGS))
def test_reference_file_passes_the_upstream_json_schema(name: str) -> None:
    import jsonschema

    from openral_cfg.commands.schema import upstream_robot_schema
    from openral_cfg.description.loader import load

    doc = load(REFERENCE / name / "robot.yaml").doc
    assert doc is not None
    validator = jsonschema.Draft202012Validator(upstream_robot_schema())
    assert [e.message for e in validator.iter_errors(doc.data)] == []


def test_rgb_camera_without_a_camera_name_renders_from_its_own_name(tmp_path: Path) -> None:
    """Upstream: an RGB camera naming no MJCF camera renders from the one of its name,
    so an RGB sensor called 'depth_cam' shares scene_depth's camera (OR330)."""
    robot = tmp_path / "up_arm"
    shutil.copytree(VALID / "up_arm", robot)
    text = (robot / "robot.yaml").read_text()
    extra = (
        '  - name: "depth_cam"\n    modality: "rgb"\n'
        '    frame_id: "depth_cam_optical_frame"\n    rate_hz: 10.0\n'
        "    intrinsics: {width: 320, height: 240, fx: 207.846, fy: 207.846, cx: 160.0, "
        "cy: 120.0}\n"
    )
    text = text.replace('  - name: "hand_imu"\n', extra + '  - name: "hand_imu"\n')
    (robot / "robot.yaml").write_text(text)
    found = [d for d in lint_file(robot / "robot.yaml").diagnostics if d.code == "OR330"]
    line = text.splitlines().index('  - name: "depth_cam"') + 1
    assert [(d.line, d.severity) for d in found] == [(line, "warning")]
    assert "'depth_cam'" in found[0].message and "scene_depth" in found[0].message


@pytest.mark.parametrize(("ci", "code", "says"), [
    ("true", 1, "Failed: CI is set but the upstream reference robots are not at"),
    (None, 0, "SKIPPED")])
def test_absent_reference_files_fail_under_ci_and_skip_elsewhere(
        tmp_path: Path, ci: str | None, code: int, says: str) -> None:
    """One reference test, run with the files pointed at a folder that does not exist."""
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "CI"}
    env["OPENRAL_UPSTREAM_ROBOTS"] = str(tmp_path / "absent")
    if ci is not None:
        env["CI"] = ci
    test = f"{__file__}::test_panda_mobile_plan_is_blocked_by_exactly_its_lint_errors"
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           "-rfs", test], env=env, capture_output=True, text=True,
                          cwd=tmp_path)
    assert done.returncode == code and says in done.stdout, done.stdout
    assert str(tmp_path / "absent") in done.stdout  # it says where it looked
