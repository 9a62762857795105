"""compile_plan end to end on the fake robots: components, wiring, rejections, hashing."""

from __future__ import annotations

import pytest
from robot_fixtures import FIXTURES, fixture_robot

from openral_cfg.compiler.compile import compile_plan
from openral_cfg.compiler.plan import content_hash, plan_to_json
from openral_cfg.contracts.options import LaunchOptions, Override
from openral_cfg.description.models import RobotDescription
from openral_cfg.kinds.mujoco_sim import MujocoSimParams
from openral_cfg.kinds.octomap_server import OctomapServerParams
from openral_cfg.kinds.sim_sensor_bridge import SimSensorBridgeParams
from openral_cfg.kinds.voxel_bridge import VoxelBridgeParams
from openral_cfg.safety.params import SafetyKernelParams

PATH = "twocam/robot.yaml"



def _plan(name: str = "twocam", **flags: object):
    description, mjcf = fixture_robot(name)
    if description.sim is None:
        flags.setdefault("scene", None)
    result = compile_plan(description, mjcf, LaunchOptions(**flags), f"{name}/robot.yaml")
    assert result.plan is not None, result.diagnostics
    return result.plan


def test_baseline_plan_components_and_wiring() -> None:
    plan = _plan()
    assert [c.name for c in plan.components] == [
        "mujoco_sim",
        "sim_sensor_bridge",
        "task_controller",
        "safety_kernel",
    ]
    assert all(c.name == c.kind for c in plan.components)
    sim = plan.component("mujoco_sim")
    assert sim is not None
    params = sim.typed(MujocoSimParams)
    assert params.robot_mjcf == "twocam/twocam.xml"
    assert params.scene == "kitchen"
    assert params.command_topic == "/openral/kernel/joint_command"
    assert [j.name for j in params.joints] == ["lift_joint", "wrist_joint"]  # fixed one skipped
    assert params.home_joint_positions == {"lift_joint": 0.1, "wrist_joint": 0.0}
    assert sim.subscribes == ("/openral/kernel/joint_command",)
    kernel = plan.component("safety_kernel")
    assert kernel is not None
    assert kernel.subscribes == ("/openral/joint_states", "/openral/task/joint_command", "/tf",
                                 "/tf_static")
    assert kernel.publishes == ("/openral/kernel/joint_command", "/openral/kernel/status")
    kp = kernel.typed(SafetyKernelParams)
    assert kp.voxels_topic is None
    links = [g.link_name for g in kp.collision_geometry]
    assert links == ["mast_link", "gripper_link", "mount_link"]
    assert kp.allowed_collision_pairs == (("mast_link", "gripper_link"),)
    assert plan.external_topics == ()
    # Every topic names its ROS 2 message type; /tf_static is offered transient local.
    types = {t.name: (t.msg_type, t.qos) for t in plan.topics}
    assert types["/openral/joint_states"] == ("sensor_msgs/msg/JointState", "reliable")
    assert types["/openral/kernel/joint_command"] == ("trajectory_msgs/msg/JointTrajectory",
                                                      "reliable")
    assert types["/openral/kernel/status"] == ("diagnostic_msgs/msg/DiagnosticArray", "reliable")
    assert types["/tf"] == ("tf2_msgs/msg/TFMessage", "reliable")
    assert types["/tf_static"] == ("tf2_msgs/msg/TFMessage", "transient_local")
    assert sorted(types) == sorted({t for c in plan.components
                                    for t in (*c.publishes, *c.subscribes)})


def test_only_the_kernel_drives_the_actuators() -> None:
    """The task controller's commands reach the simulator only through the kernel."""
    plan = _plan(enable_octomap=True, enable_object_detector=True)
    driving = [c.name for c in plan.components if "/openral/kernel/joint_command" in c.publishes]
    assert driving == ["safety_kernel"]
    task = plan.component("task_controller")
    assert task is not None and task.publishes == ("/openral/task/joint_command",)


def test_octomap_adds_the_map_and_the_voxel_check() -> None:
    plan = _plan(enable_octomap=True)
    octomap = plan.component("octomap_server")
    voxels = plan.component("voxel_bridge")
    kernel = plan.component("safety_kernel")
    assert octomap is not None and voxels is not None and kernel is not None
    op = octomap.typed(OctomapServerParams)
    assert op.cloud_topic == "/openral/cameras/mast_depth/points"
    assert op.sensor_frame == "mast_depth_optical_frame"
    assert voxels.typed(VoxelBridgeParams).max_cells == plan.kernel.world_voxel_max_cells
    assert plan.kernel.world_voxel_enabled
    assert kernel.typed(SafetyKernelParams).voxels_topic == "/openral/world_voxels"
    assert "/openral/world_voxels" in kernel.subscribes
    assert plan.component("object_detector") is None


def test_octomap_without_kernel_check_publishes_voxels_the_kernel_ignores() -> None:
    plan = _plan(
        enable_octomap=True, enable_octomap_kernel_check=False, enable_object_detector=True
    )
    voxels = plan.component("voxel_bridge")
    kernel = plan.component("safety_kernel")
    world = plan.component("world_state")
    assert voxels is not None and kernel is not None and world is not None
    assert "/openral/world_voxels" in voxels.publishes
    assert "/openral/world_voxels" in world.subscribes
    assert "/openral/world_voxels" not in kernel.subscribes
    assert plan.kernel.checks == ("envelope", "self_collision")


def test_hardware_robot_lists_what_the_drivers_must_publish() -> None:
    plan = _plan("hw_rover", enable_octomap=True, enable_object_detector=True)
    assert plan.scene is None
    assert plan.component("mujoco_sim") is None and plan.component("sim_sensor_bridge") is None
    assert plan.external_topics == (
        "/openral/cameras/body_depth/depth",
        "/openral/cameras/body_depth/points",
        "/openral/cameras/bumper_cam/image",
        "/openral/cameras/bumper_cam/segmentation",
        "/openral/cameras/pan_cam/image",
        "/openral/joint_states",
        "/tf",
        "/tf_static",
    )
    assert plan.tf_broadcasts == ()
    assert plan.detection_camera is not None
    assert plan.detection_camera.sensor_id == "bumper_cam"


def test_no_capsules_warns_by_default_and_rejects_when_asked_explicitly() -> None:
    description, mjcf = fixture_robot("bare_arm")
    warned = compile_plan(description, mjcf, LaunchOptions(enable_octomap=True), "bare_arm/r")
    assert warned.plan is not None
    assert [d.code for d in warned.plan.diagnostics] == ["OR406"]
    assert warned.plan.kernel.checks == ("envelope", "self_collision")
    explicit = LaunchOptions(enable_octomap=True, octomap_kernel_check_explicit=True)
    rejected = compile_plan(description, mjcf, explicit, "bare_arm/r")
    assert rejected.plan is None
    assert [d.code for d in rejected.diagnostics] == ["OR405"]
    quiet = LaunchOptions(enable_octomap=True, enable_octomap_kernel_check=False)
    assert compile_plan(description, mjcf, quiet, "bare_arm/r").diagnostics == ()


def test_every_error_is_reported_at_once() -> None:
    description, _ = fixture_robot("hw_rover")
    data = description.model_dump()
    data["sensors"] = [s for s in data["sensors"] if s["modality"] != "depth"]
    data["sensors"][1]["frame_id"] = "bumper_mount"
    stripped = RobotDescription.model_validate(data)
    options = LaunchOptions(enable_object_detector=True, scene="kitchen")
    result = compile_plan(stripped, None, options, "hw_rover/robot.yaml")
    assert result.plan is None
    assert [d.code for d in result.diagnostics] == ["OR401", "OR402", "OR415"]
    assert all(d.path == "hw_rover/robot.yaml" and d.line == 0 for d in result.diagnostics)
    options = LaunchOptions(enable_octomap=True, enable_object_detector=True, scene=None)
    assert [d.code for d in compile_plan(stripped, None, options, "p").diagnostics] == [
        "OR402",
        "OR403",
    ]


def test_octomap_needs_a_rendered_depth_camera() -> None:
    description, mjcf = fixture_robot("twocam")
    data = description.model_dump()
    data["sensors"][3]["metadata"] = {"mjcf_camera": None}
    result = compile_plan(
        RobotDescription.model_validate(data), mjcf, LaunchOptions(enable_octomap=True), PATH
    )
    assert [d.code for d in result.diagnostics] == ["OR403"]
    assert "mjcf_camera" in result.diagnostics[0].message


def test_scene_none_for_a_sim_robot_is_allowed() -> None:
    plan = _plan(scene=None)
    assert plan.scene is None
    sim = plan.component("mujoco_sim")
    assert sim is not None and sim.typed(MujocoSimParams).scene is None


@pytest.mark.parametrize("name", ["twocam", "bare_arm", "hw_rover"])
def test_compile_is_deterministic_and_sealed(name: str) -> None:
    first = _plan(name, enable_octomap=True, enable_octomap_kernel_check=False)
    second = _plan(name, enable_octomap=True, enable_octomap_kernel_check=False)
    assert plan_to_json(first) == plan_to_json(second)
    assert first.plan_hash == content_hash(first) != ""
    assert len(first.plan_hash) == 64


def test_the_hash_covers_the_kernel() -> None:
    plan = _plan(enable_octomap=True)
    edited = plan.model_copy(update={"kernel": plan.kernel.model_copy(update={"checks": ()})})
    assert content_hash(edited) != plan.plan_hash


def test_plan_json_has_no_absolute_paths() -> None:
    text = plan_to_json(_plan(enable_octomap=True, enable_object_detector=True))
    assert str(FIXTURES) not in text
    assert '"/work' not in text and '"/tmp' not in text


def test_a_description_value_no_component_accepts_is_a_finding_not_a_crash() -> None:
    description, mjcf = fixture_robot("twocam")
    data = description.model_dump()
    data["sensors"][1]["rate_hz"] = 5000.0  # the description allows it, the bridge does not
    result = compile_plan(RobotDescription.model_validate(data), mjcf, LaunchOptions(), PATH)
    assert result.plan is None
    assert [d.code for d in result.diagnostics] == ["OR414"]
    assert "BridgeCamera" in result.diagnostics[0].message


def _segmentation_rates(plan) -> dict[str, float | None]:
    bridge = plan.component("sim_sensor_bridge")
    assert bridge is not None
    return {c.sensor: c.segmentation_rate_hz
            for c in bridge.typed(SimSensorBridgeParams).cameras if c.segmentation_topic}


def test_segmentation_is_rendered_at_the_detectors_rate() -> None:
    detect = {"enable_octomap": True, "enable_object_detector": True}
    plan = _plan(**detect)
    assert plan.detection_camera is not None
    sensor = plan.detection_camera.sensor_id
    assert _segmentation_rates(plan) == {sensor: 5.0}  # detector default 5 Hz, camera 10 Hz
    slower = _plan(**detect, overrides=(Override(component="object_detector", param="rate_hz",
                                                 value="2"),))
    assert _segmentation_rates(slower) == {sensor: 2.0}
    faster = _plan(**detect, overrides=(Override(component="object_detector", param="rate_hz",
                                                 value="30"),))
    assert _segmentation_rates(faster) == {sensor: 10.0}  # never faster than the camera
    assert _segmentation_rates(_plan()) == {}  # no detector: no segmentation at all


def test_a_self_collision_check_that_tests_nothing_is_said() -> None:
    description, mjcf = fixture_robot("twocam")
    links = ["mast_link", "gripper_link", "mount_link"]
    every_pair = tuple((a, b) for i, a in enumerate(links) for b in links[i + 1:])
    for update, code in ((every_pair, "OR416"), (None, "OR417")):
        changed = (description.model_copy(update={"allowed_collision_pairs": update})
                   if update is not None
                   else description.model_copy(update={"collision_geometry": ()}))
        result = compile_plan(changed, mjcf, LaunchOptions(), PATH)
        assert result.plan is not None  # a warning: two touching links may be all there is
        assert code in [d.code for d in result.plan.diagnostics]
        assert "self_collision" in result.plan.kernel.checks
    clean = compile_plan(description, mjcf, LaunchOptions(), PATH)
    assert clean.plan is not None
    assert not {"OR416", "OR417"} & {d.code for d in clean.plan.diagnostics}
