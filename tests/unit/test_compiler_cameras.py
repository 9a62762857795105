"""Camera derivation on fake robots whose names share nothing with the shipped ones
(ADR-0052 testing: generic over a fake two-camera description, link-framed camera first)."""

from __future__ import annotations

from robot_fixtures import fixture_robot

from openral_cfg.compiler.compile import compile_plan
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.description.models import RobotDescription
from openral_cfg.kinds import cameras as cam
from openral_cfg.kinds.object_detector import ObjectDetectorParams
from openral_cfg.kinds.sim_sensor_bridge import SimSensorBridgeParams
from openral_cfg.kinds.world_state import WorldStateParams

DETECT = LaunchOptions(enable_octomap=True, enable_object_detector=True)



def test_first_liftable_camera_is_chosen_not_the_first_listed() -> None:
    description, mjcf = fixture_robot("twocam")
    assert description.sensors[0].name == "gripper_cam"  # the fixture's point
    derived = cam.derive_cameras(description, mjcf)
    assert derived.detection is not None
    assert derived.detection.sensor_id == "cam_north"
    assert derived.detection.image_topic == "/openral/cameras/cam_north/image"
    assert derived.detection.frame_id == "cam_north_optical_frame"
    assert derived.detection.mjcf_camera == "cam_north"
    assert [s.name for s in derived.liftable] == ["cam_north", "cam_south"]
    assert [(r.sensor, r.reason) for r in derived.rejected] == [
        ("gripper_cam", "framed_on_robot_link")
    ]


def test_detector_sensor_id_and_image_topic_come_from_the_same_camera() -> None:
    description, mjcf = fixture_robot("twocam")
    plan = compile_plan(description, mjcf, DETECT, "twocam/robot.yaml").plan
    assert plan is not None
    detector = plan.component("object_detector")
    assert detector is not None
    params = detector.typed(ObjectDetectorParams)
    assert params.sensor_id == "cam_north"
    assert params.image_topic == "/openral/cameras/cam_north/image"
    assert params.segmentation_topic == "/openral/cameras/cam_north/segmentation"
    world = plan.component("world_state")
    assert world is not None
    assert [c.sensor_id for c in world.typed(WorldStateParams).cameras] == [
        "cam_north",
        "cam_south",
    ]


def test_bridge_broadcasts_optical_frames_and_skips_the_link_framed_camera() -> None:
    description, mjcf = fixture_robot("twocam")
    plan = compile_plan(description, mjcf, DETECT, "twocam/robot.yaml").plan
    assert plan is not None
    pairs = [(t.parent, t.child, t.sensor, t.mjcf_camera) for t in plan.tf_broadcasts]
    assert pairs == [
        ("base_link", "cam_north_optical_frame", "cam_north", "cam_north"),
        ("base_link", "cam_south_optical_frame", "cam_south", "cam_south"),
        ("base_link", "mast_depth_optical_frame", "mast_depth", "mast_depth"),
    ]
    assert all(t.child != "gripper_link" for t in plan.tf_broadcasts)
    bridge = plan.component("sim_sensor_bridge")
    assert bridge is not None
    params = bridge.typed(SimSensorBridgeParams)
    assert params.tf_broadcasts == plan.tf_broadcasts
    # the eye-in-hand camera is still rendered (its image is useful), just not broadcast
    assert "gripper_cam" in [c.sensor for c in params.cameras]
    segmented = [c.sensor for c in params.cameras if c.segmentation_topic is not None]
    assert segmented == ["cam_north"]


def test_segmentation_only_when_the_detector_is_on() -> None:
    description, mjcf = fixture_robot("twocam")
    plan = compile_plan(
        description, mjcf, LaunchOptions(enable_octomap=True), "twocam/robot.yaml"
    ).plan
    assert plan is not None
    bridge = plan.component("sim_sensor_bridge")
    assert bridge is not None
    cams = bridge.typed(SimSensorBridgeParams).cameras
    assert all(c.segmentation_topic is None for c in cams)
    # recorded anyway: the summary shows which camera a detector would use
    assert plan.detection_camera is not None
    assert plan.detection_camera.sensor_id == "cam_north"


def _with_sensor_changes(description: RobotDescription, **by_name: dict) -> RobotDescription:
    data = description.model_dump()
    for sensor in data["sensors"]:
        sensor.update(by_name.get(sensor["name"], {}))
    return RobotDescription.model_validate(data)


def test_each_rejection_reason() -> None:
    description, mjcf = fixture_robot("twocam")
    changed = _with_sensor_changes(
        description,
        cam_north={"frame_id": "cam_north_link_frame"},
        cam_south={"metadata": {"mjcf_camera": None}},
    )
    derived = cam.derive_cameras(changed, mjcf)
    assert derived.detection is None
    assert [(r.sensor, r.reason) for r in derived.rejected] == [
        ("gripper_cam", "framed_on_robot_link"),
        ("cam_north", "no_optical_frame"),
        ("cam_south", "no_mjcf_camera"),
    ]
    assert derived.rejected[1].detail.startswith("frame_id cam_north_link_frame")
    missing = mjcf.model_copy(update={"cameras": mjcf.cameras[1:]}) if mjcf else None
    derived = cam.derive_cameras(description, missing)
    assert derived.detection is not None and derived.detection.sensor_id == "cam_south"
    assert ("cam_north", "mjcf_camera_missing") in [(r.sensor, r.reason) for r in derived.rejected]


def test_swapping_camera_order_swaps_the_choice() -> None:
    description, mjcf = fixture_robot("twocam")
    data = description.model_dump()
    data["sensors"] = [data["sensors"][i] for i in (0, 2, 1, 3)]
    swapped = RobotDescription.model_validate(data)
    derived = cam.derive_cameras(swapped, mjcf)
    assert derived.detection is not None and derived.detection.sensor_id == "cam_south"


def test_no_liftable_camera_rejects_the_detector_listing_every_camera() -> None:
    description, mjcf = fixture_robot("twocam")
    changed = _with_sensor_changes(
        description,
        cam_north={"frame_id": "cam_north_mount"},
        cam_south={"metadata": {"mjcf_camera": "not_in_the_mjcf"}},
    )
    result = compile_plan(changed, mjcf, DETECT, "twocam/robot.yaml")
    assert result.plan is None
    assert [d.code for d in result.diagnostics] == ["OR402"]
    message = result.diagnostics[0].message
    for needle in (
        "gripper_cam: framed_on_robot_link",
        "cam_north: no_optical_frame",
        "cam_south: mjcf_camera_missing",
    ):
        assert needle in message


def test_hardware_robot_needs_no_mjcf_camera_and_broadcasts_nothing() -> None:
    description, mjcf = fixture_robot("hw_rover")
    assert mjcf is None and description.sim is None
    derived = cam.derive_cameras(description, None)
    assert derived.detection is not None and derived.detection.sensor_id == "bumper_cam"
    assert derived.detection.mjcf_camera is None
    assert [(r.sensor, r.reason) for r in derived.rejected] == [("pan_cam", "framed_on_robot_link")]
    assert cam.tf_broadcasts(description, None, derived) == ()
    assert cam.bridged_cameras(description, None) == ()


def test_a_link_named_like_an_optical_frame_is_still_a_link() -> None:
    """A link called *_optical_frame belongs to the state publisher: never claimed."""
    description, mjcf = fixture_robot("twocam")
    changed = _with_sensor_changes(description, cam_north={"frame_id": "mount_link"})
    data = changed.model_dump()
    data["joints"][2]["child_link"] = "cam_north_optical_frame"
    data["sensors"][1]["frame_id"] = "cam_north_optical_frame"
    linked = RobotDescription.model_validate(data)
    derived = cam.derive_cameras(linked, mjcf)
    assert ("cam_north", "framed_on_robot_link") in [(r.sensor, r.reason) for r in derived.rejected]
    assert "cam_north_optical_frame" not in [
        t.child for t in cam.tf_broadcasts(linked, mjcf, derived)
    ]
