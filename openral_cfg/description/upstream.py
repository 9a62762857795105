"""The upstream OpenRAL robot.yaml format (``schema_version: "0.2"``), typed.

One model per upstream model, field for field (docs/upstream-format.md has the table),
with one deliberate difference: every model forbids unknown keys. Upstream ignores them
in most models, so ``has_visoin: false`` there silently leaves ``has_vision`` at its
default; here it is OR201 with a did-you-mean. The only open mappings are the two
free-form bags upstream defines as such: ``onboard_compute`` and
``hal.parameters.defaults``.

Three keys that real upstream files carry but upstream's models do not have are accepted
and reported as OR330 (``DROPPED_KEYS``): upstream drops them, so the default applies.

These models only read; ``upstream_convert`` turns one into the internal
``RobotDescription`` every later stage uses.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    StringConstraints,
    Tag,
    model_validator,
)

from openral_cfg.description.models import Finite

UPSTREAM_SCHEMA_VERSION = "0.2"

# Names in the upstream format are free text (MJCF joint names such as "1" or
# "vx300s_left/waist" are legal there); the conversion checks the ones that become ROS
# names. The bound keeps a pasted blob out of messages and plans.
Name = Annotated[str, StringConstraints(min_length=1, max_length=256)]
Vec3 = tuple[Finite, Finite, Finite]
Vec6 = tuple[Finite, Finite, Finite, Finite, Finite, Finite]
Pair = tuple[Finite, Finite]
# Upstream's asset reference grammar: a scheme it can resolve, or the ROS parameter.
AssetRef = Annotated[
    str,
    StringConstraints(
        pattern=r"^((rd|file|gym_aloha|openarm|menagerie):.+|ros2://robot_description)$",
        max_length=512,
    ),
]
# "module:Attr" entry points, unchecked upstream (so only bounded here). Never imported
# by openral-cfg: recorded, not executed.
EntryPoint = Annotated[str, StringConstraints(min_length=1, max_length=256)]
# Upstream's ControlMode has 13 members; the spelling rule is what is checked here.
ControlMode = Annotated[str, StringConstraints(pattern=r"^[a-z][a-z0-9_]*$", max_length=64)]
Text = Annotated[str, StringConstraints(min_length=1, max_length=128)]


class Strict(BaseModel):
    # defer_build: a format-1 lint or plan never pays for building these validators.
    model_config = ConfigDict(extra="forbid", frozen=True, defer_build=True)


UpstreamEmbodiment = Literal[
    "humanoid", "manipulator", "bimanual", "quadruped", "mobile_base", "mobile_manipulator",
    "drone",
]
UpstreamJointType = Literal["revolute", "prismatic", "continuous", "fixed", "floating", "planar"]
UpstreamRole = Literal["arm", "base", "gripper", "torso", "leg", "head", "neck", "wheel", "unknown"]
ActuatorKind = Literal["dc", "bldc", "stepper", "servo", "tendon", "hydraulic", "pneumatic"]
UpstreamModality = Literal[
    "rgb", "depth", "stereo", "ir", "point_cloud", "lidar_2d", "imu", "force_torque",
    "joint_state", "tactile_vision", "tactile_array", "audio", "gps", "battery",
]


class UJoint(Strict):
    name: Name = Field(description=(
        "Joint name, unique in joints[] (free text upstream; a carried joint must be a ROS "
        "name)."))
    joint_type: UpstreamJointType = Field(description=(
        "revolute, continuous or prismatic (moving), fixed; floating and planar are refused "
        "(OR211)."))
    parent_link: Name = Field(description="Link this joint hangs off.")
    child_link: Name = Field(description="Link this joint moves.")
    axis_xyz: Vec3 = Field((0.0, 0.0, 1.0), description=(
        "Axis of rotation or translation in the joint frame."))
    origin_xyz: Vec3 = Field((0.0, 0.0, 0.0), description=(
        "Position of the joint frame in parent_link's frame, metres (URDF <origin xyz>)."))
    origin_rpy: Vec3 = Field((0.0, 0.0, 0.0), description=(
        "Orientation of the joint frame relative to parent_link: roll, pitch, yaw in radians "
        "about the fixed x, y, z axes."))
    position_limits: Pair | None = Field(None, description=(
        "[lower, upper], radians (revolute) or metres (prismatic)."))
    velocity_limit: Finite | None = Field(None, description=(
        "Top speed, rad/s or m/s; the kernel allows safety.max_joint_speed_factor of it."))
    effort_limit: Finite | None = Field(None, description="Top effort, N·m or N.")
    has_position_sensor: bool = Field(True, description=(
        "The joint reports its position. Recorded; openral-cfg does not use it."))
    has_velocity_sensor: bool = Field(True, description=(
        "The joint reports its velocity. Recorded; openral-cfg does not use it."))
    has_torque_sensor: bool = Field(False, description=(
        "The joint reports its torque. Recorded; openral-cfg does not use it."))
    backlash_estimate: Finite | None = Field(None, description=(
        "Estimated backlash, radians or metres. Recorded; openral-cfg does not use it."))
    actuator_kind: ActuatorKind | None = Field(None, description=(
        "What drives the joint. Recorded; openral-cfg does not use it."))
    sim_joint_name: Name | None = Field(None, description=(
        "The MJCF joint of upstream's simulator HAL. Not carried: without an MJCF there is no "
        "simulator here."))
    role: UpstreamRole = Field("unknown", description=(
        "Which part of the robot the joint belongs to (leg, neck, wheel and unknown become "
        "other)."))


class UIntrinsics(Strict):
    width: int = Field(description="Image width, pixels.")
    height: int = Field(description="Image height, pixels.")
    fx: Finite = Field(description="Focal length along image x, pixels.")
    fy: Finite = Field(description="Focal length along image y, pixels.")
    cx: Finite = Field(description="Principal point x, pixels from the left edge.")
    cy: Finite = Field(description="Principal point y, pixels from the top edge.")
    distortion_model: Literal["plumb_bob", "equidistant", "none"] = Field("plumb_bob", description=(
        "Lens distortion model (sensor_msgs/CameraInfo). Recorded; openral-cfg does not use it."))
    distortion_coeffs: tuple[Finite, ...] = Field((), description=(
        "Distortion coefficients of distortion_model. Recorded; openral-cfg does not use it."))


class UCameraSimPlacement(Strict):
    parent_body: Name | None = Field(None, description=(
        "MJCF body the camera is mounted on; none: fixed in the world."))
    pos: Vec3 = Field(description=(
        "Camera position, metres, in parent_body's frame (or the world's)."))
    target: Vec3 = Field(description="Point the camera looks at, metres, in the same frame as pos.")
    up: Vec3 = Field((0.0, 0.0, 1.0), description=(
        "Up direction of the image, in the same frame as pos."))
    fovy_deg: Finite | None = Field(None, description=(
        "Vertical field of view, degrees; none: derived from the intrinsics."))


class USensorMetadata(Strict):
    """Upstream types ``metadata`` as an open dict; the one key its tools read is typed
    here, so ``mjfc_camera`` is an error rather than a camera that silently vanishes."""

    mjcf_camera: Name | None = Field(None, description=(
        "The MJCF camera a depth sensor (or an RGB camera without sim_camera_name) renders from."))


class USensor(Strict):
    name: Name = Field(description="Sensor name, unique in sensors[].")
    modality: UpstreamModality = Field(description=(
        "What the sensor measures; only rgb, depth and lidar_2d are carried into plans."))
    frame_id: Name = Field(description=(
        "Frame stamped on the sensor's messages: a link, or a camera's *_optical_frame (z "
        "forward, x right, y down)."))
    rate_hz: Finite = Field(description="Publishing rate, Hz.")
    parent_frame: Name | None = Field(None, description=(
        "Link an *_optical_frame frame_id is attached to."))
    static_transform_xyz_rpy: Vec6 | None = Field(None, description=(
        "Pose of frame_id in parent_frame: x, y, z in metres, roll, pitch, yaw in radians."))
    intrinsics: UIntrinsics | None = Field(None, description=(
        "Pinhole intrinsics (rgb, depth, stereo cameras)."))
    encoding: Annotated[str, StringConstraints(max_length=64)] | None = Field(None, description=(
        "Image encoding (sensor_msgs/Image), e.g. rgb8 or 32FC1; one the sim bridge does not "
        "know is not carried."))
    fov_h_deg: Finite | None = Field(None, description=(
        "Horizontal field of view, degrees; lint checks it against the intrinsics (OR331)."))
    fov_v_deg: Finite | None = Field(None, description=(
        "Vertical field of view, degrees; lint checks it against the intrinsics (OR331)."))
    sim_camera_name: Name | None = Field(None, description=(
        "The MJCF camera an RGB camera renders from."))
    sim_placement: UCameraSimPlacement | None = Field(None, description=(
        "Where upstream's simulator places a camera the MJCF lacks. Recorded; openral-cfg does "
        "not use it."))
    n_channels: int | None = Field(None, description=(
        "Number of channels (a lidar's beams, an audio device's channels). Recorded; openral-cfg "
        "does not use it."))
    range_min_m: Finite | None = Field(None, description=(
        "Nearest valid reading, metres (depth, lidar)."))
    range_max_m: Finite | None = Field(None, description=(
        "Farthest valid reading, metres (depth, lidar)."))
    accel_noise_density: Finite | None = Field(None, description=(
        "IMU accelerometer noise density, (m/s²)/√Hz. Recorded; openral-cfg does not use it."))
    gyro_noise_density: Finite | None = Field(None, description=(
        "IMU gyroscope noise density, (rad/s)/√Hz. Recorded; openral-cfg does not use it."))
    n_axes: int | None = Field(None, description=(
        "Number of axes (IMU, force-torque). Recorded; openral-cfg does not use it."))
    tactile_grid: tuple[int, int] | None = Field(None, description=(
        "[rows, columns] of a tactile array. Recorded; openral-cfg does not use it."))
    vla_feature_key: Text | None = Field(None, description=(
        "Key of this sensor in a VLA policy's observation. Recorded; openral-cfg does not use "
        "it."))
    ros2_topic: Text | None = Field(None, description=(
        "ROS 2 topic the real driver publishes on. Recorded; openral-cfg does not use it."))
    ros2_msg_type: Text | None = Field(None, description=(
        "ROS 2 message type of ros2_topic, e.g. sensor_msgs/msg/Image. Recorded; openral-cfg "
        "does not use it."))
    qos_profile: Literal["sensor_data", "reliable", "transient_local", "parameters"] = Field(
        "sensor_data", description=(
            "ROS 2 QoS profile of the driver's topic. Recorded; openral-cfg does not use it."))
    catalog_id: (
        Annotated[str, StringConstraints(pattern=r"^[a-z0-9][a-z0-9_-]*/[a-z0-9][a-z0-9_.-]*$")]
        | None
    ) = Field(None, description=(
        "vendor/model id in upstream's sensor catalog. Recorded; openral-cfg does not use it."))
    vendor: Text | None = Field(None, description=(
        "Sensor vendor. Recorded; openral-cfg does not use it."))
    model: Text | None = Field(None, description=(
        "Sensor model. Recorded; openral-cfg does not use it."))
    driver_pkg: Text | None = Field(None, description=(
        "ROS 2 driver package. Recorded; openral-cfg does not use it."))
    metadata: USensorMetadata = Field(USensorMetadata(), description=(
        "Typed metadata; only mjcf_camera (upstream's free-form keys are errors here)."))

    @property
    def mjcf_camera(self) -> str | None:
        """The MJCF camera this sensor renders from: depth sensors name it in
        ``metadata.mjcf_camera``; RGB cameras by ``sim_camera_name`` (or metadata)."""
        return self.metadata.mjcf_camera or self.sim_camera_name


class USensorBundle(Strict):
    bundle_name: Name = Field(description="Name of the bundle.")
    sensors: tuple[Name, ...] = Field(description="Names of the sensors in the bundle.")
    sync: Literal["hardware", "approximate", "none"] = Field("approximate", description=(
        "How the bundle's sensors are synchronised. Recorded; openral-cfg does not use it."))
    sync_tolerance_ms: Finite = Field(30.0, description=(
        "Largest stamp difference within one synchronised set, milliseconds. Recorded; "
        "openral-cfg does not use it."))


class UEndEffector(Strict):
    name: Name = Field(description="End effector name.")
    kind: Literal["parallel_gripper", "suction", "dexterous_hand", "tool", "none"] = Field(
        description=(
        "What kind of end effector it is."))
    hand: Literal["left", "right", "na"] = Field("na", description=(
        "Which hand of a bimanual robot, or na."))
    n_dof: int = Field(1, description="Degrees of freedom of the end effector.")
    max_grip_force_n: Finite | None = Field(None, description=(
        "Largest grip force, N. Recorded; openral-cfg does not use it."))
    max_payload_kg: Finite | None = Field(None, description=(
        "Largest payload, kg. Recorded; openral-cfg does not use it."))
    workspace_radius_m: Finite | None = Field(None, description=(
        "Reach from the arm's base, metres. Recorded; openral-cfg does not use it."))
    tactile_sensors: tuple[Name, ...] = Field((), description=(
        "Names of its tactile sensors in sensors[]."))
    actuated: bool = Field(True, description="Whether the end effector is driven.")
    # Not upstream fields: upstream drops them (OR330). Kept typed so a value of the
    # wrong type is still an error, and so the warning can say what was dropped.
    parent_link: Name | None = Field(None, description=(
        "Not an upstream field: upstream drops it (OR210)."))
    grasp_force_n: Finite | None = Field(None, description=(
        "Not an upstream field: upstream drops it (OR210); max_grip_force_n is the one it reads."))


class UCapabilities(Strict):
    locomotion: tuple[Literal["bipedal", "quadruped", "wheeled", "tracked", "none"], ...] = Field(
        ("none",), description="How the robot moves its base; [none] for a fixed robot.")
    can_lift_kg: Finite = Field(0.0, description=(
        "Heaviest object the robot lifts, kg. Recorded; openral-cfg does not use it."))
    has_dexterous_hands: bool = Field(False, description="The robot has dexterous hands.")
    has_tactile: bool = Field(False, description="The robot has tactile sensing.")
    has_force_control: bool = Field(False, description=(
        "The robot supports force control. Recorded; openral-cfg does not use it."))
    has_vision: bool = Field(True, description=(
        "The robot has cameras; lint checks it against sensors[] (OR332)."))
    has_lidar: bool = Field(False, description=(
        "The robot has a lidar; lint checks it against sensors[] (OR332)."))
    has_vision_slam: bool = Field(False, description=(
        "The robot runs visual SLAM. Recorded; openral-cfg does not use it."))
    has_audio: bool = Field(False, description=(
        "The robot has microphones. Recorded; openral-cfg does not use it."))
    bimanual: bool = Field(False, description=(
        "The robot has two arms; lint checks it against the arm chains in joints[] (OR332)."))
    supported_control_modes: tuple[ControlMode, ...] = Field((), description=(
        "Control modes the HAL offers (snake_case names). Recorded; openral-cfg does not use it."))
    supported_vla_embodiments: tuple[Text, ...] = Field((), description=(
        "VLA policy embodiments the robot can run. Recorded; openral-cfg does not use it."))
    embodiment_tags: tuple[Text, ...] = Field((), description=(
        "Free tags for the embodiment. Recorded; openral-cfg does not use it."))
    has_humanoid_balance: bool | None = Field(None, description=(
        "Not an upstream field: upstream drops it (OR210)."))


class USafety(Strict):
    workspace_box_min_xyz: Vec3 | None = Field(None, description=(
        "Lower corner of the allowed end-effector workspace, metres, in base_frame. Recorded; "
        "openral-cfg does not use it."))
    workspace_box_max_xyz: Vec3 | None = Field(None, description=(
        "Upper corner of the allowed end-effector workspace, metres, in base_frame. Recorded; "
        "openral-cfg does not use it."))
    # Upstream types zones as bare dicts and no file uses one; their shape is not known
    # well enough to check, so only the empty list is accepted rather than guessed at.
    no_go_zones: tuple[()] = Field((), description=(
        "Forbidden zones; only the empty list is accepted (no file uses one, and their shape is "
        "not known)."))
    max_ee_speed_m_s: Finite = Field(0.5, description=(
        "Top end-effector speed, m/s. Recorded; openral-cfg does not use it."))
    max_ee_accel_m_s2: Finite = Field(1.0, description=(
        "Top end-effector acceleration, m/s². Recorded; openral-cfg does not use it."))
    max_joint_speed_factor: Finite = Field(0.7, description=(
        "Fraction of each joint's velocity_limit the kernel lets a command reach; upstream's "
        "default 0.7 applies when absent (openral-cfg's own default is 0.5)."))
    max_force_n: Finite = Field(50.0, description=(
        "Largest contact force, N. Recorded; openral-cfg does not use it."))
    max_torque_nm: Finite = Field(10.0, description=(
        "Largest joint torque, N·m. Recorded; openral-cfg does not use it."))
    deadman_required: bool = Field(True, description=(
        "A dead-man switch must be held to move. Recorded; openral-cfg does not use it."))
    e_stop_topic: Text = Field("/safety/e_stop", description=(
        "ROS 2 topic of the emergency stop. Recorded; openral-cfg does not use it."))
    e_stop_qos: Literal["reliable"] = Field("reliable", description=(
        "QoS of e_stop_topic: reliable only."))
    contact_force_threshold_n: Finite = Field(30.0, description=(
        "Contact force that counts as a collision, N. Recorded; openral-cfg does not use it."))
    cycle_time_violation_threshold_ms: Finite = Field(5.0, description=(
        "Control cycle overrun that counts as a fault, milliseconds. Recorded; openral-cfg does "
        "not use it."))
    human_in_loop_required: tuple[Text, ...] = Field((), description=(
        "Actions that need a person's confirmation. Recorded; openral-cfg does not use it."))
    max_cartesian_step_m: Finite | None = Field(None, description=(
        "Largest end-effector step per command, metres. Recorded; openral-cfg does not use it."))
    max_cartesian_step_rad: Finite | None = Field(None, description=(
        "Largest end-effector rotation per command, radians. Recorded; openral-cfg does not use "
        "it."))
    max_ee_angular_speed_rad_s: Finite | None = Field(None, description=(
        "Top end-effector angular speed, rad/s. Recorded; openral-cfg does not use it."))
    max_base_linear_speed_m_s: Finite | None = Field(None, description=(
        "Top base speed, m/s. Recorded; openral-cfg does not use it."))
    max_base_angular_speed_rad_s: Finite | None = Field(None, description=(
        "Top base turn rate, rad/s. Recorded; openral-cfg does not use it."))


class UObservationSpec(Strict):
    state_key: Text = Field("observation.state", description=(
        "Key of the state vector in a policy's observation. Recorded; openral-cfg does not use "
        "it."))
    state_shape: tuple[int, ...] = Field((), description=(
        "Shape of the state vector. Recorded; openral-cfg does not use it."))
    state_representation: (
        Literal[
            "joint_positions", "eef_pos_axisangle", "eef_pos_euler", "eef_pos_quat",
            "eef_pos_axisangle_gripper",
        ]
        | None
    ) = Field(None, description=(
        "What the state vector holds. Recorded; openral-cfg does not use it."))
    image_flip_180: bool = Field(False, description=(
        "Images are rotated 180° before a policy sees them. Recorded; openral-cfg does not use "
        "it."))


class UActionSpec(Strict):
    dim: int = Field(description=(
        "Length of a policy's action vector. Recorded; openral-cfg does not use it."))
    representation: (
        Literal[
            "joint_positions", "joint_velocities", "delta_ee_6d_plus_gripper", "delta_ee_6d",
            "delta_ee_3d_plus_gripper", "cartesian_pose",
        ]
        | None
    ) = Field(None, description=(
        "What the action vector holds. Recorded; openral-cfg does not use it."))
    control_freq_hz: Finite | None = Field(None, description=(
        "Rate actions are applied at, Hz. Recorded; openral-cfg does not use it."))
    chunk_size: int | None = Field(None, description=(
        "Actions per policy inference. Recorded; openral-cfg does not use it."))


class USimGripper(Strict):
    joint: Name = Field(description="Gripper joint in joints[] (each at most once).")
    ctrl_range: Pair = Field(description=(
        "[low, high] of the gripper actuator's control; lint checks the joint's position_limits "
        "against it (OR335)."))
    qpos_addrs: tuple[int, ...] = Field(description=(
        "MJCF qpos addresses the gripper's opening is read from. Recorded; openral-cfg does not "
        "use it."))
    qpos_scale: Finite = Field(description=(
        "Scale from summed qpos to the gripper's opening. Recorded; openral-cfg does not use it."))
    read_mode: Literal["sum_over_scale", "affine_low_high", "passthrough"] = Field(
        "sum_over_scale", description=(
        "How the opening is computed from qpos. Recorded; openral-cfg does not use it."))
    write_mode: Literal["normalised", "passthrough"] = Field("normalised", description=(
        "How a command maps onto ctrl_range. Recorded; openral-cfg does not use it."))
    actuator_index: int | None = Field(None, description=(
        "MJCF actuator index of the gripper. Recorded; openral-cfg does not use it."))
    mirror_actuator_index: int | None = Field(None, description=(
        "MJCF actuator index of a mirrored finger. Recorded; openral-cfg does not use it."))


class USim(Strict):
    """HAL plumbing. It names no MJCF (that is ``assets.mjcf``) and no base body."""

    floating_base: bool = Field(False, description=(
        "The MJCF root has a free joint. Recorded; openral-cfg does not use it."))
    joint_qpos_addr: dict[Name, int] | None = Field(None, description=(
        "MJCF qpos address by joint name. Recorded; openral-cfg does not use it."))
    joint_qvel_addr: dict[Name, int] | None = Field(None, description=(
        "MJCF qvel address by joint name. Recorded; openral-cfg does not use it."))
    actuator_index: dict[Name, int] | None = Field(None, description=(
        "MJCF actuator index by joint name. Recorded; openral-cfg does not use it."))
    grippers: tuple[USimGripper, ...] = Field((), description=(
        "Gripper plumbing of upstream's simulator HAL."))
    settle_steps_default: Annotated[int, Field(ge=1)] = Field(1, description=(
        "Physics steps to settle after a reset (at least 1). Recorded; openral-cfg does not use "
        "it."))
    keyframe_index: int | None = Field(None, description=(
        "MJCF keyframe to reset to. Recorded; openral-cfg does not use it."))
    seed_ctrl_from_qpos: bool = Field(False, description=(
        "Initial actuator controls are taken from qpos. Recorded; openral-cfg does not use it."))


class UUrdfAsset(Strict):
    ref: AssetRef = Field(description=(
        "The URDF: file:<path inside the robot's folder> (checked against joints[], OR340), rd:, "
        "menagerie:, gym_aloha:, openarm: (offline: not resolved) or ros2://robot_description."))
    root_frame: Name | None = Field(None, description=(
        "URDF link at the root of joints[]; joined to base_frame by base_to_root_xyz_rpy (a "
        "fixed joint)."))
    base_to_root_xyz_rpy: Vec6 | None = Field(None, description=(
        "Pose of root_frame in base_frame: x, y, z in metres, roll, pitch, yaw in radians; none "
        "is identity."))


class UAssets(Strict):
    urdf: UUrdfAsset | None = Field(None, description="The robot's URDF.")
    mjcf: AssetRef | None = Field(None, description=(
        "The robot's MJCF reference (same schemes as urdf.ref); upstream's sim HAL loads it. Not "
        "simulated here: the plan is for hardware."))
    srdf: AssetRef | None = Field(None, description=(
        "The robot's SRDF (same schemes); its disable_collisions are checked against "
        "allowed_collision_pairs (OR341)."))


class UHalParameters(Strict):
    defaults: dict[str, Any] = Field(default_factory=dict, description=(
        "Free-form HAL parameters (open by upstream's design). Recorded; openral-cfg does not "
        "use it."))


class UHal(Strict):
    sim: EntryPoint | None = Field(None, description=(
        "module:Attr entry point of the simulator HAL; never imported by openral-cfg."))
    real: EntryPoint | None = Field(None, description=(
        "module:Attr entry point of the hardware HAL; never imported by openral-cfg."))
    parameters: UHalParameters = Field(UHalParameters(), description=(
        "Parameters passed to the HAL. Recorded; openral-cfg does not use it."))


class UCapsule(Strict):
    """Upstream capsules are centred: the segment runs from -length/2 to +length/2."""

    shape: Literal["capsule"] = Field("capsule", description=(
        "The shape kind; a shape with length_m is a capsule when absent."))
    radius_m: Annotated[float, Field(gt=0, allow_inf_nan=False)] = Field(description=(
        "Capsule radius, metres."))
    length_m: Annotated[float, Field(ge=0, allow_inf_nan=False)] = Field(description=(
        "Distance between the hemisphere centres along the shape's z, metres, centred on the "
        "origin (from -length/2 to +length/2)."))


class USphere(Strict):
    shape: Literal["sphere"] = Field("sphere", description=(
        "The shape kind; a shape without length_m is a sphere when absent."))
    radius_m: Annotated[float, Field(gt=0, allow_inf_nan=False)] = Field(description=(
        "Sphere radius, metres."))


def _shape_kind(value: Any) -> str | None:
    """Upstream's shape union is a smart (undiscriminated) union and ``shape`` has a
    default, so ``{radius_m, length_m}`` is a capsule and ``{radius_m}`` a sphere. Picking
    the branch the same way keeps that, with one model's errors instead of both."""
    if isinstance(value, dict):
        tag = value.get("shape")
        if tag is not None:
            return tag if isinstance(tag, str) else None
        return "capsule" if "length_m" in value else "sphere"
    return getattr(value, "shape", None)


class UCollisionGeometry(Strict):
    link_name: Name = Field(description="Link the shape moves with.")
    shape: Annotated[
        Annotated[UCapsule, Tag("capsule")] | Annotated[USphere, Tag("sphere")],
        Discriminator(_shape_kind),
    ] = Field(description="A capsule {radius_m, length_m} or a sphere {radius_m}.")
    origin_xyz_rpy: Vec6 = Field((0.0,) * 6, description=(
        "Pose of the shape in the link's frame: x, y, z in metres, roll, pitch, yaw in radians."))


class UTopCamera(Strict):
    pos: Vec3 = Field(description=(
        "Camera position, metres, world frame. Recorded; openral-cfg does not use it."))
    target: Vec3 = Field(description=(
        "Point the camera looks at, metres, world frame. Recorded; openral-cfg does not use it."))
    fovy: Annotated[float, Field(gt=0, lt=180, allow_inf_nan=False)] = Field(description=(
        "Vertical field of view, degrees (0 to 180). Recorded; openral-cfg does not use it."))


class USceneComposition(Strict):
    composer: Text = Field(description=(
        "Name of the scene composer upstream runs. Recorded; openral-cfg does not use it."))
    # A composer's keyword arguments; no file uses them and only the two bags in the
    # module docstring stay open, so only an empty mapping is accepted.
    params: Annotated[dict[str, Any], Field(max_length=0)] = Field(
        default_factory=dict, description=(
        "The composer's keyword arguments; only an empty mapping is accepted."))


class USceneDefaults(Strict):
    top_camera: UTopCamera | None = Field(None, description=(
        "A camera above the scene. Recorded; openral-cfg does not use it."))
    composition: USceneComposition | None = Field(None, description=(
        "How upstream composes the scene. Recorded; openral-cfg does not use it."))


class UCompute(Strict):
    compute_tops: Finite | None = Field(None, description=(
        "Compute, tera-operations per second. Recorded; openral-cfg does not use it."))
    system_memory_gb: Finite | None = Field(None, description=(
        "System memory, GB. Recorded; openral-cfg does not use it."))
    num_gpus: int = Field(1, description="Number of GPUs. Recorded; openral-cfg does not use it.")
    gpu_vram_gb: Finite | None = Field(None, description=(
        "Memory per GPU, GB. Recorded; openral-cfg does not use it."))
    cuda_compute_capability: Text | None = Field(None, description=(
        "CUDA compute capability, e.g. 8.7. Recorded; openral-cfg does not use it."))
    cuda_toolkit_version: Text | None = Field(None, description=(
        "CUDA toolkit version. Recorded; openral-cfg does not use it."))
    tensorrt_version: Text | None = Field(None, description=(
        "TensorRT version. Recorded; openral-cfg does not use it."))
    gpu_supported_runtimes: tuple[Text, ...] = Field((), description=(
        "Inference runtimes the GPU runs. Recorded; openral-cfg does not use it."))
    gpu_supported_dtypes: tuple[Text, ...] = Field((), description=(
        "Data types the GPU runs. Recorded; openral-cfg does not use it."))
    nvmm_available: bool | None = Field(None, description=(
        "NVIDIA multimedia memory is available. Recorded; openral-cfg does not use it."))
    endpoint: Text | None = Field(None, description=(
        "Address of a remote compute endpoint. Recorded; openral-cfg does not use it."))
    network_latency_ms: Finite | None = Field(None, description=(
        "Round trip to the endpoint, milliseconds. Recorded; openral-cfg does not use it."))


class UpstreamRobot(Strict):
    schema_version: Literal["0.2"] = Field("0.2", description=(
        "The string \"0.2\" (upstream's default when absent); format 1 is the integer 1."))
    name: Name = Field(description="Robot name; by convention its folder's name (OR337).")
    embodiment_kind: UpstreamEmbodiment = Field(description="What kind of robot this is.")
    assets: UAssets = Field(UAssets(), description="The robot's URDF, MJCF and SRDF references.")
    base_frame: Name = Field("base_link", description="The robot's root link (REP-105 base_link).")
    odom_frame: Name = Field("odom", description="Odometry frame, parent of base_frame (REP-105).")
    map_frame: Name = Field("map", description="World-fixed frame, parent of odom_frame (REP-105).")
    joints: tuple[UJoint, ...] = Field(description="The kinematic tree, one entry per joint.")
    end_effectors: tuple[UEndEffector, ...] = Field((), description="Grippers, hands and tools.")
    sensors: tuple[USensor, ...] = Field((), description="Cameras, lidars and other sensors.")
    sensor_bundles: tuple[USensorBundle, ...] = Field((), description=(
        "Groups of sensors read together. Recorded; openral-cfg does not use it."))
    capabilities: UCapabilities = Field(description=(
        "What the robot can do; lint checks it against sensors[] and joints[] (OR332)."))
    safety: USafety = Field(description=(
        "Safety envelope; openral-cfg's kernel takes max_joint_speed_factor from it."))
    ros2_namespace: Annotated[str, StringConstraints(max_length=256)] = Field("", description=(
        "ROS 2 namespace of the robot's nodes. Recorded; openral-cfg does not use it."))
    middleware: Literal["fastdds", "cyclonedds", "zenoh"] = Field("cyclonedds", description=(
        "ROS 2 middleware of the real robot. Recorded; openral-cfg does not use it."))
    onboard_compute: dict[str, Any] = Field(default_factory=dict, description=(
        "Free-form description of the onboard computer (open by upstream's design). Recorded; "
        "openral-cfg does not use it."))
    sdk_kind: Literal["open", "closed_with_api", "closed"] = Field("open", description=(
        "Whether the robot's SDK is open. Recorded; openral-cfg does not use it."))
    hal: UHal = Field(UHal(), description="Entry points of upstream's hardware abstraction layer.")
    observation_spec: UObservationSpec | None = Field(None, description=(
        "A policy's observation layout. Recorded; openral-cfg does not use it."))
    action_spec: UActionSpec | None = Field(None, description=(
        "A policy's action layout. Recorded; openral-cfg does not use it."))
    sim: USim | None = Field(None, description=(
        "Upstream's simulator HAL plumbing; it names no MJCF (that is assets.mjcf)."))
    scene_defaults: USceneDefaults | None = Field(None, description=(
        "Defaults for upstream's scene composer. Recorded; openral-cfg does not use it."))
    base_joints: tuple[Name, ...] | None = Field(None, description=(
        "[forward, side, yaw] joints of a planar base (at least 3, all in joints[])."))
    footprint_radius: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = Field(
        None, description=(
        "Radius of the base's footprint, metres; at least footprint_polygon's circumscribed "
        "radius (OR336)."))
    base_kinematics: Literal["differential", "holonomic", "omni", "ackermann"] | None = Field(
        None, description=(
        "How the base drives; lint checks base_joints against it (OR333, OR334)."))
    collision_geometry: tuple[UCollisionGeometry, ...] = Field((), description=(
        "Capsules and spheres on links, for the kernel's self-collision and voxel checks."))
    allowed_collision_pairs: tuple[tuple[Name, Name], ...] = Field((), description=(
        "[link_a, link_b] pairs the self-collision check skips."))
    footprint_polygon: tuple[Pair, ...] | None = Field(None, description=(
        "Base outline, [x, y] vertices in metres in base_frame (at least 3)."))
    compute_edge: UCompute | None = Field(None, description=(
        "An edge computer the robot may use. Recorded; openral-cfg does not use it."))
    compute_local: UCompute | None = Field(None, description=(
        "The local computer. Recorded; openral-cfg does not use it."))
    compute_cloud: UCompute | None = Field(None, description=(
        "A cloud endpoint. Recorded; openral-cfg does not use it."))

    @model_validator(mode="after")
    def _upstream_checks(self) -> UpstreamRobot:
        # The model validators upstream itself runs; a file upstream rejects is rejected.
        if self.footprint_polygon is not None and len(self.footprint_polygon) < 3:
            raise ValueError("footprint_polygon needs at least 3 vertices")
        names = {j.name for j in self.joints}
        if self.base_joints is not None:
            if len(self.base_joints) < 3:
                raise ValueError("base_joints lists [forward, side, yaw]: at least 3 joints")
            missing = [n for n in self.base_joints if n not in names]
            if missing:
                raise ValueError(f"base_joints names joints not in joints: {missing}")
        if self.sim is not None:
            seen: set[str] = set()
            for g in self.sim.grippers:
                if g.joint not in names:
                    raise ValueError(f"sim.grippers joint '{g.joint}' is not in joints")
                if g.joint in seen:
                    raise ValueError(f"sim.grippers lists joint '{g.joint}' twice")
                seen.add(g.joint)
        return self


# Keys real files use that upstream's models lack and silently drop: (path pattern, what
# upstream does). "*" stands for a list index. Everything else unknown stays OR201.
DROPPED_KEYS: dict[tuple[str, ...], str] = {
    ("end_effectors", "*", "parent_link"): "upstream drops it; the end effector's link is "
    "not recorded anywhere",
    ("end_effectors", "*", "grasp_force_n"): "upstream drops it; max_grip_force_n (default "
    "none) is the field it reads",
    ("capabilities", "has_humanoid_balance"): "upstream drops it; no capability of that "
    "name exists there",
}
