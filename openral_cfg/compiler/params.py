"""Typed parameter models, one per component kind.

These are the contract between compile and run: the compiler fills them (from the
description, the options and ``--set`` overrides, each validated here), the runtime
component of the same kind reads only its own node's params. Overridable scalars are
the top-level fields of each model; nested tuples are derived and not overridable.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

from openral_cfg import topics as T
from openral_cfg.description.models import (
    CollisionGeometry,
    Finite,
    Intrinsics,
    JointSpec,
    PositiveFinite,
    RosName,
)
from openral_cfg.resources import DEFAULT_SCENE

Topic = Annotated[str, Field(pattern=r"^(/[A-Za-z][A-Za-z0-9_]*)+$", max_length=256)]
Rate = Annotated[float, Field(gt=0, le=1000, allow_inf_nan=False)]
Probability = Annotated[float, Field(gt=0, lt=1, allow_inf_nan=False)]

KernelCheck = Literal["envelope", "self_collision", "world_voxel"]
BASELINE_CHECKS: tuple[KernelCheck, ...] = ("envelope", "self_collision")


class Params(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Pose2D(Params):
    """Planar pose of the robot root in the scene's world frame."""

    xyz: tuple[Finite, Finite, Finite] = (0.0, 0.0, 0.0)
    yaw_deg: Finite = 0.0


class SimJoint(Params):
    name: RosName
    sim_joint_name: RosName
    role: str


class MujocoSimParams(Params):
    rate_hz: Rate = 50.0  # control rate: one step() advances physics by 1/rate_hz
    physics_dt: Annotated[float, Field(gt=0, le=0.01)] = 0.002
    # Relative to the robots dir, e.g. "panda_mobile/panda_mobile.xml"; never absolute or
    # climbing out of it (a plan file is user-editable, its hash is no signature).
    robot_mjcf: Annotated[
        str, Field(pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.\-]*(/[A-Za-z0-9_][A-Za-z0-9_.\-]*)*\.xml$",
                   max_length=256)
    ]
    scene: RosName | None = DEFAULT_SCENE
    base_body: RosName
    base_frame: RosName
    odom_frame: RosName
    map_frame: RosName
    joints: tuple[SimJoint, ...]
    home_joint_positions: dict[str, float] = Field(default_factory=dict)
    start: RosName | None = None  # a named start pose of the scene (None: its default)
    # The only topic whose commands reach the actuators; the plan shows it explicitly.
    command_topic: Topic = T.KERNEL_COMMAND
    joint_states_topic: Topic = T.JOINT_STATES


class BridgeCamera(Params):
    sensor: RosName
    modality: Literal["rgb", "depth"]
    mjcf_camera: RosName
    frame_id: RosName
    intrinsics: Intrinsics
    rate_hz: Rate
    range_min_m: PositiveFinite | None = None
    range_max_m: PositiveFinite | None = None
    image_topic: Topic | None = None  # rgb
    depth_topic: Topic | None = None  # depth
    points_topic: Topic | None = None  # depth
    segmentation_topic: Topic | None = None  # rgb, sim only, when the detector needs it
    # The segmentation pass stands in for the detector's inference, so it runs at the
    # detector's rate (on frames of this camera), not at the camera's.
    segmentation_rate_hz: Rate | None = None


class TfBroadcast(Params):
    parent: RosName
    child: RosName
    sensor: RosName
    mjcf_camera: RosName


class SimSensorBridgeParams(Params):
    rate_hz: Rate = 50.0  # tick rate; each camera renders at its own rate_hz
    base_frame: RosName
    base_body: RosName
    render_scale: Annotated[float, Field(gt=0, le=4)] = 1.0
    shadows: bool = False
    # Offscreen multisampling (MSAA). Off by default: on a CPU renderer 4x MSAA triples the
    # cost of an RGB frame, and blended edge pixels would corrupt segmentation ids.
    msaa_samples: Annotated[int, Field(ge=0, le=16)] = 0
    cameras: tuple[BridgeCamera, ...]
    tf_broadcasts: tuple[TfBroadcast, ...]


class OctomapServerParams(Params):
    # Which program builds the map in a ROS 2 launch: the project's own node, or the real
    # octomap_server package's octomap_server_node (docs/ros2.md). The in-process run
    # always uses the project's own (the same OctoMap library underneath).
    implementation: Literal["openral", "ros2"] = "openral"
    rate_hz: Rate = 5.0
    resolution: Annotated[float, Field(ge=0.01, le=0.5)] = 0.05
    max_range_m: Annotated[float, Field(gt=0, le=20)] = 4.0
    occupancy_threshold: Probability = 0.6
    prob_hit: Probability = 0.7
    prob_miss: Probability = 0.4
    clamping_min: Probability = 0.12
    clamping_max: Probability = 0.97
    speckle_filter: bool = True
    # OctoMap's computeDiscreteUpdate: endpoints are merged per cell before ray casting,
    # one ray per occupied cell instead of per pixel (same map at this resolution).
    discretize: bool = True
    map_frame: RosName
    sensor_frame: RosName
    cloud_topic: Topic
    octree_topic: Topic = T.OCTREE


class VoxelBridgeParams(Params):
    rate_hz: Rate = 5.0
    base_frame: RosName
    map_frame: RosName
    # Box in base_frame coordinates covering the workspace in front of the robot.
    box_min_base: tuple[Finite, Finite, Finite] = (-0.4, -1.2, -0.1)
    box_max_base: tuple[Finite, Finite, Finite] = (1.6, 1.2, 2.0)
    max_cells: Annotated[int, Field(gt=0)] = 262_144
    octree_topic: Topic = T.OCTREE
    voxels_topic: Topic = T.WORLD_VOXELS


class ObjectDetectorParams(Params):
    rate_hz: Rate = 5.0
    sensor_id: RosName
    image_topic: Topic
    segmentation_topic: Topic
    detections_topic: Topic = T.DETECTIONS
    min_visible_pixels: Annotated[int, Field(ge=1)] = 150
    box_jitter_px: Annotated[float, Field(ge=0, le=50)] = 0.0
    drop_probability: Annotated[float, Field(ge=0, lt=1)] = 0.0
    false_positive_rate: Annotated[float, Field(ge=0, le=5)] = 0.0


class LiftCamera(Params):
    sensor_id: RosName
    frame_id: RosName
    intrinsics: Intrinsics


class WorldStateParams(Params):
    rate_hz: Rate = 5.0
    map_frame: RosName
    base_frame: RosName
    cameras: tuple[LiftCamera, ...]  # intrinsics resolved by sensor_id
    detections_topic: Topic = T.DETECTIONS
    voxels_topic: Topic = T.WORLD_VOXELS
    objects_topic: Topic = T.WORLD_OBJECTS
    min_voxels: Annotated[int, Field(ge=1)] = 2
    voxel_staleness_s: Annotated[float, Field(gt=0, le=10)] = 1.0
    merge_distance_m: Annotated[float, Field(gt=0, le=1)] = 0.08
    evict_after_ticks: Annotated[int, Field(ge=1)] = 25


class KernelPosture(Params):
    """What the safety kernel checks. Decided by compiler.posture.decide_posture only."""

    checks: tuple[KernelCheck, ...]
    world_voxel_enabled: bool
    max_joint_speed_factor: Annotated[float, Field(gt=0, le=1, allow_inf_nan=False)]
    world_voxel_margin_m: Annotated[float, Field(ge=0, le=0.5, allow_inf_nan=False)]
    world_voxel_max_cells: Annotated[int, Field(gt=0)]
    world_voxel_deadline_s: Annotated[float, Field(gt=0, le=5.0, allow_inf_nan=False)]
    # Grasp exclusion (HZ-012): while the controller declares a grasp of one world_state
    # track, that track's box (+1 voxel) is left out of the world-voxel check for
    # ``grasp_links`` only. Decided by decide_posture alone; never without world_voxel.
    grasp_exclusion: bool = False
    grasp_links: tuple[RosName, ...] = ()
    # The exclusion box also reaches this far above the object: the space it is lifted into
    # (a held object hides from the detector, so world_state's track cannot follow it).
    grasp_lift_allowance_m: Annotated[float, Field(ge=0, le=0.3)] = 0.0


class SafetyKernelParams(Params):
    rate_hz: Rate = 50.0
    posture: KernelPosture
    base_frame: RosName
    # A grid in base_frame describes the base as it was at the grid's stamp; the kernel
    # moves it to the base's pose now through this frame.
    map_frame: RosName = "map"
    joints: tuple[JointSpec, ...]
    collision_geometry: tuple[CollisionGeometry, ...]
    allowed_collision_pairs: tuple[tuple[RosName, RosName], ...]
    joint_states_topic: Topic = T.JOINT_STATES
    command_in_topic: Topic = T.TASK_COMMAND
    command_out_topic: Topic = T.KERNEL_COMMAND
    status_topic: Topic = T.KERNEL_STATUS
    voxels_topic: Topic | None = None  # set iff posture.world_voxel_enabled
    # Set iff posture.grasp_exclusion: the controller's declaration and the world state's
    # tracks it is verified against.
    grasp_topic: Topic | None = None
    objects_topic: Topic | None = None
    # A declaration is accepted only for a track seen this recently; it then lasts at most
    # grasp_max_duration_s (the hand hides the object it holds, so the track goes stale).
    grasp_track_max_age_s: Annotated[float, Field(gt=0, le=5.0)] = 2.0
    grasp_max_duration_s: Annotated[float, Field(gt=0, le=60.0)] = 30.0


class ScriptedTarget(Params):
    t: Annotated[float, Field(ge=0)]
    positions: dict[RosName, Finite]


class GrabSpec(Params):
    """What the grab task needs, derived at compile time (``--grab LABEL``)."""

    label: RosName
    base_frame: RosName
    map_frame: RosName
    joints: tuple[JointSpec, ...]
    collision_geometry: tuple[CollisionGeometry, ...]
    hand_links: tuple[RosName, ...]
    tcp_link: RosName
    tcp_offset_xyz: tuple[Finite, Finite, Finite]
    gripper_max_opening_m: PositiveFinite
    # The kernel's speed factor times a safety fraction: the task is slower by construction.
    speed_fraction: Annotated[float, Field(gt=0, le=1)]
    # The kernel's voxel margin plus a cushion: the task plans clear of what the kernel stops.
    voxel_clearance_m: Annotated[float, Field(ge=0, le=0.5)]
    kernel_margin_m: Annotated[float, Field(ge=0, le=0.5)]  # the kernel's world_voxel margin
    grasp_lift_allowance_m: Annotated[float, Field(ge=0, le=0.3)] = 0.0  # the kernel's, if any
    objects_topic: Topic
    voxels_topic: Topic
    grasp_topic: Topic | None = None  # set iff the kernel has the grasp exclusion


class TaskControllerParams(Params):
    rate_hz: Rate = 50.0
    home_joint_positions: dict[str, float]
    script: tuple[ScriptedTarget, ...] = ()
    joint_states_topic: Topic = T.JOINT_STATES
    command_topic: Topic = T.TASK_COMMAND
    grab: GrabSpec | None = None
    # Grab tuning (overridable with --set task_controller.<name>=...).
    finger_half_length_m: Annotated[float, Field(gt=0, le=0.2)] = 0.027
    # The hand's underside above the pad centre: what must stay clear of an object's top.
    hand_underside_m: Annotated[float, Field(ge=0, le=0.3)] = 0.0254
    footprint_front_m: Annotated[float, Field(gt=0, le=3)] = 0.30
    footprint_back_m: Annotated[float, Field(gt=0, le=3)] = 0.31
    footprint_half_width_m: Annotated[float, Field(gt=0, le=3)] = 0.46
    # At least half a 5 cm cell's diagonal: a cell whose centre is outside the grown
    # rectangle cannot touch the footprint itself.
    footprint_margin_m: Annotated[float, Field(ge=0.0354, le=0.5)] = 0.0354
    recall_timeout_s: Annotated[float, Field(gt=0, le=120)] = 12.0
    hold_s: Annotated[float, Field(gt=0, le=60)] = 1.5
    lift_m: Annotated[float, Field(gt=0, le=0.3)] = 0.10


# The kinds, their order and PARAMS_BY_KIND are declared by openral_cfg/kinds (one module
# per kind); these names are re-exported for the code that imported them from here.
def __getattr__(name: str) -> object:
    if name in ("ComponentKind", "PARAMS_BY_KIND", "KIND_NAMES"):
        from openral_cfg import kinds

        return getattr(kinds, name)
    raise AttributeError(name)
