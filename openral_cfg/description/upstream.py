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
    name: Name
    joint_type: UpstreamJointType
    parent_link: Name
    child_link: Name
    axis_xyz: Vec3 = (0.0, 0.0, 1.0)
    origin_xyz: Vec3 = (0.0, 0.0, 0.0)
    origin_rpy: Vec3 = (0.0, 0.0, 0.0)
    position_limits: Pair | None = None
    velocity_limit: Finite | None = None
    effort_limit: Finite | None = None
    has_position_sensor: bool = True
    has_velocity_sensor: bool = True
    has_torque_sensor: bool = False
    backlash_estimate: Finite | None = None
    actuator_kind: ActuatorKind | None = None
    sim_joint_name: Name | None = None
    role: UpstreamRole = "unknown"


class UIntrinsics(Strict):
    width: int
    height: int
    fx: Finite
    fy: Finite
    cx: Finite
    cy: Finite
    distortion_model: Literal["plumb_bob", "equidistant", "none"] = "plumb_bob"
    distortion_coeffs: tuple[Finite, ...] = ()


class UCameraSimPlacement(Strict):
    parent_body: Name | None = None  # None: fixed in the world
    pos: Vec3
    target: Vec3
    up: Vec3 = (0.0, 0.0, 1.0)
    fovy_deg: Finite | None = None  # None: derived from the intrinsics


class USensorMetadata(Strict):
    """Upstream types ``metadata`` as an open dict; the one key its tools read is typed
    here, so ``mjfc_camera`` is an error rather than a camera that silently vanishes."""

    mjcf_camera: Name | None = None


class USensor(Strict):
    name: Name
    modality: UpstreamModality
    frame_id: Name
    rate_hz: Finite
    parent_frame: Name | None = None
    static_transform_xyz_rpy: Vec6 | None = None
    intrinsics: UIntrinsics | None = None
    encoding: Annotated[str, StringConstraints(max_length=64)] | None = None
    fov_h_deg: Finite | None = None
    fov_v_deg: Finite | None = None
    sim_camera_name: Name | None = None
    sim_placement: UCameraSimPlacement | None = None
    n_channels: int | None = None
    range_min_m: Finite | None = None
    range_max_m: Finite | None = None
    accel_noise_density: Finite | None = None
    gyro_noise_density: Finite | None = None
    n_axes: int | None = None
    tactile_grid: tuple[int, int] | None = None
    vla_feature_key: Text | None = None
    ros2_topic: Text | None = None
    ros2_msg_type: Text | None = None
    qos_profile: Literal["sensor_data", "reliable", "transient_local", "parameters"] = (
        "sensor_data"
    )
    catalog_id: (
        Annotated[str, StringConstraints(pattern=r"^[a-z0-9][a-z0-9_-]*/[a-z0-9][a-z0-9_.-]*$")]
        | None
    ) = None
    vendor: Text | None = None
    model: Text | None = None
    driver_pkg: Text | None = None
    metadata: USensorMetadata = USensorMetadata()

    @property
    def mjcf_camera(self) -> str | None:
        """The MJCF camera this sensor renders from: depth sensors name it in
        ``metadata.mjcf_camera``; RGB cameras by ``sim_camera_name`` (or metadata)."""
        return self.metadata.mjcf_camera or self.sim_camera_name


class USensorBundle(Strict):
    bundle_name: Name
    sensors: tuple[Name, ...]
    sync: Literal["hardware", "approximate", "none"] = "approximate"
    sync_tolerance_ms: Finite = 30.0


class UEndEffector(Strict):
    name: Name
    kind: Literal["parallel_gripper", "suction", "dexterous_hand", "tool", "none"]
    hand: Literal["left", "right", "na"] = "na"
    n_dof: int = 1
    max_grip_force_n: Finite | None = None
    max_payload_kg: Finite | None = None
    workspace_radius_m: Finite | None = None
    tactile_sensors: tuple[Name, ...] = ()
    actuated: bool = True
    # Not upstream fields: upstream drops them (OR330). Kept typed so a value of the
    # wrong type is still an error, and so the warning can say what was dropped.
    parent_link: Name | None = None
    grasp_force_n: Finite | None = None


class UCapabilities(Strict):
    locomotion: tuple[Literal["bipedal", "quadruped", "wheeled", "tracked", "none"], ...] = (
        "none",
    )
    can_lift_kg: Finite = 0.0
    has_dexterous_hands: bool = False
    has_tactile: bool = False
    has_force_control: bool = False
    has_vision: bool = True
    has_lidar: bool = False
    has_vision_slam: bool = False
    has_audio: bool = False
    bimanual: bool = False
    supported_control_modes: tuple[ControlMode, ...] = ()
    supported_vla_embodiments: tuple[Text, ...] = ()
    embodiment_tags: tuple[Text, ...] = ()
    has_humanoid_balance: bool | None = None  # not upstream: dropped there (OR330)


class USafety(Strict):
    workspace_box_min_xyz: Vec3 | None = None
    workspace_box_max_xyz: Vec3 | None = None
    # Upstream types zones as bare dicts and no file uses one; their shape is not known
    # well enough to check, so only the empty list is accepted rather than guessed at.
    no_go_zones: tuple[()] = ()
    max_ee_speed_m_s: Finite = 0.5
    max_ee_accel_m_s2: Finite = 1.0
    max_joint_speed_factor: Finite = 0.7  # upstream's default (openral-cfg's own: 0.5)
    max_force_n: Finite = 50.0
    max_torque_nm: Finite = 10.0
    deadman_required: bool = True
    e_stop_topic: Text = "/safety/e_stop"
    e_stop_qos: Literal["reliable"] = "reliable"
    contact_force_threshold_n: Finite = 30.0
    cycle_time_violation_threshold_ms: Finite = 5.0
    human_in_loop_required: tuple[Text, ...] = ()
    max_cartesian_step_m: Finite | None = None
    max_cartesian_step_rad: Finite | None = None
    max_ee_angular_speed_rad_s: Finite | None = None
    max_base_linear_speed_m_s: Finite | None = None
    max_base_angular_speed_rad_s: Finite | None = None


class UObservationSpec(Strict):
    state_key: Text = "observation.state"
    state_shape: tuple[int, ...] = ()
    state_representation: (
        Literal[
            "joint_positions", "eef_pos_axisangle", "eef_pos_euler", "eef_pos_quat",
            "eef_pos_axisangle_gripper",
        ]
        | None
    ) = None
    image_flip_180: bool = False


class UActionSpec(Strict):
    dim: int
    representation: (
        Literal[
            "joint_positions", "joint_velocities", "delta_ee_6d_plus_gripper", "delta_ee_6d",
            "delta_ee_3d_plus_gripper", "cartesian_pose",
        ]
        | None
    ) = None
    control_freq_hz: Finite | None = None
    chunk_size: int | None = None


class USimGripper(Strict):
    joint: Name
    ctrl_range: Pair
    qpos_addrs: tuple[int, ...]
    qpos_scale: Finite
    read_mode: Literal["sum_over_scale", "affine_low_high", "passthrough"] = "sum_over_scale"
    write_mode: Literal["normalised", "passthrough"] = "normalised"
    actuator_index: int | None = None
    mirror_actuator_index: int | None = None


class USim(Strict):
    """HAL plumbing. It names no MJCF (that is ``assets.mjcf``) and no base body."""

    floating_base: bool = False
    joint_qpos_addr: dict[Name, int] | None = None
    joint_qvel_addr: dict[Name, int] | None = None
    actuator_index: dict[Name, int] | None = None
    grippers: tuple[USimGripper, ...] = ()
    settle_steps_default: Annotated[int, Field(ge=1)] = 1
    keyframe_index: int | None = None
    seed_ctrl_from_qpos: bool = False


class UUrdfAsset(Strict):
    ref: AssetRef
    root_frame: Name | None = None
    base_to_root_xyz_rpy: Vec6 | None = None


class UAssets(Strict):
    urdf: UUrdfAsset | None = None
    mjcf: AssetRef | None = None
    srdf: AssetRef | None = None


class UHalParameters(Strict):
    defaults: dict[str, Any] = Field(default_factory=dict)  # free-form by upstream's design


class UHal(Strict):
    sim: EntryPoint | None = None
    real: EntryPoint | None = None
    parameters: UHalParameters = UHalParameters()


class UCapsule(Strict):
    """Upstream capsules are centred: the segment runs from -length/2 to +length/2."""

    shape: Literal["capsule"] = "capsule"
    radius_m: Annotated[float, Field(gt=0, allow_inf_nan=False)]
    length_m: Annotated[float, Field(ge=0, allow_inf_nan=False)]


class USphere(Strict):
    shape: Literal["sphere"] = "sphere"
    radius_m: Annotated[float, Field(gt=0, allow_inf_nan=False)]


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
    link_name: Name
    shape: Annotated[
        Annotated[UCapsule, Tag("capsule")] | Annotated[USphere, Tag("sphere")],
        Discriminator(_shape_kind),
    ]
    origin_xyz_rpy: Vec6 = (0.0,) * 6


class UTopCamera(Strict):
    pos: Vec3
    target: Vec3
    fovy: Annotated[float, Field(gt=0, lt=180, allow_inf_nan=False)]


class USceneComposition(Strict):
    composer: Text
    # A composer's keyword arguments; no file uses them and only the two bags in the
    # module docstring stay open, so only an empty mapping is accepted.
    params: Annotated[dict[str, Any], Field(max_length=0)] = Field(default_factory=dict)


class USceneDefaults(Strict):
    top_camera: UTopCamera | None = None
    composition: USceneComposition | None = None


class UCompute(Strict):
    compute_tops: Finite | None = None
    system_memory_gb: Finite | None = None
    num_gpus: int = 1
    gpu_vram_gb: Finite | None = None
    cuda_compute_capability: Text | None = None
    cuda_toolkit_version: Text | None = None
    tensorrt_version: Text | None = None
    gpu_supported_runtimes: tuple[Text, ...] = ()
    gpu_supported_dtypes: tuple[Text, ...] = ()
    nvmm_available: bool | None = None
    endpoint: Text | None = None
    network_latency_ms: Finite | None = None


class UpstreamRobot(Strict):
    schema_version: Literal["0.2"] = "0.2"
    name: Name
    embodiment_kind: UpstreamEmbodiment
    assets: UAssets = UAssets()
    base_frame: Name = "base_link"
    odom_frame: Name = "odom"
    map_frame: Name = "map"
    joints: tuple[UJoint, ...]
    end_effectors: tuple[UEndEffector, ...] = ()
    sensors: tuple[USensor, ...] = ()
    sensor_bundles: tuple[USensorBundle, ...] = ()
    capabilities: UCapabilities
    safety: USafety
    ros2_namespace: Annotated[str, StringConstraints(max_length=256)] = ""
    middleware: Literal["fastdds", "cyclonedds", "zenoh"] = "cyclonedds"
    onboard_compute: dict[str, Any] = Field(default_factory=dict)  # free-form by design
    sdk_kind: Literal["open", "closed_with_api", "closed"] = "open"
    hal: UHal = UHal()
    observation_spec: UObservationSpec | None = None
    action_spec: UActionSpec | None = None
    sim: USim | None = None
    scene_defaults: USceneDefaults | None = None
    base_joints: tuple[Name, ...] | None = None
    footprint_radius: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = None
    base_kinematics: Literal["differential", "holonomic", "omni", "ackermann"] | None = None
    collision_geometry: tuple[UCollisionGeometry, ...] = ()
    allowed_collision_pairs: tuple[tuple[Name, Name], ...] = ()
    footprint_polygon: tuple[Pair, ...] | None = None
    compute_edge: UCompute | None = None
    compute_local: UCompute | None = None
    compute_cloud: UCompute | None = None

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
