"""robot.yaml models: the validated, frozen robot description.

Field names follow the stack this product comes from, so a description written there
needs at most its ``sim`` block added. Every model forbids unknown keys: a typo such as
``mjcf_cam`` must be an error, never silently ignored (that silence is how an RGB camera
lost its optical frame in the first place).

``metadata`` is closed too: only ``mjcf_camera`` is allowed. Free-form metadata would be a
second, unchecked channel into the sensor bridge; a new key gets a typed field here.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Annotated, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StringConstraints,
    field_validator,
    model_validator,
)

ROS_NAME_PATTERN = r"^[A-Za-z][A-Za-z0-9_]*$"
SUPPORTED_SCHEMA_VERSIONS = (1,)
GLOBAL_FRAMES = frozenset({"world", "map", "odom"})
OPTICAL_SUFFIX = "_optical_frame"
# The reader a description came through (format 1, or upstream OpenRAL "0.2"). Plans
# record it; no stage after validation branches on it.
SourceFormat = Literal["openral-cfg/1", "openral/0.2"]

RosName = Annotated[str, StringConstraints(pattern=ROS_NAME_PATTERN, max_length=128)]
Finite = Annotated[float, Field(allow_inf_nan=False)]
PositiveFinite = Annotated[float, Field(gt=0, allow_inf_nan=False)]
Vec3 = tuple[Finite, Finite, Finite]


class Frozen(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


JointType = Literal["revolute", "prismatic", "continuous", "fixed"]
JointRole = Literal["arm", "base", "gripper", "torso", "head", "other"]


class JointSpec(Frozen):
    """One joint of the kinematic tree, as in URDF: it places child_link in parent_link."""

    name: RosName = Field(description=(
        "Joint name, unique in joints[]: the name in joint_states, the kernel's envelope "
        "and --set."))
    joint_type: JointType = Field(description=(
        "revolute: rotation within position_limits; continuous: rotation without limits; "
        "prismatic: translation within position_limits; fixed: does not move."))
    parent_link: RosName = Field(description=(
        "Link this joint hangs off; base_frame or the child_link of another joint."))
    child_link: RosName = Field(description=(
        "Link this joint moves; the child of exactly one joint."))
    origin_xyz: Vec3 = Field((0.0, 0.0, 0.0), description=(
        "Position of the joint frame in parent_link's frame, metres (URDF <origin xyz>)."))
    origin_rpy: Vec3 = Field((0.0, 0.0, 0.0), description=(
        "Orientation of the joint frame relative to parent_link: roll, pitch, yaw in "
        "radians about the fixed x, y, z axes (URDF <origin rpy>)."))
    axis_xyz: Vec3 = Field((0.0, 0.0, 1.0), description=(
        "Axis of rotation or translation in the joint frame; any non-zero length."))
    position_limits: tuple[Finite, Finite] | None = Field(None, description=(
        "[lower, upper], radians (revolute) or metres (prismatic), lower < upper. Required "
        "for revolute and prismatic joints; the kernel rejects commands outside it."))
    velocity_limit: PositiveFinite | None = Field(None, description=(
        "Top speed, rad/s (revolute, continuous) or m/s (prismatic). Required for every "
        "joint that moves; the kernel allows safety.max_joint_speed_factor of it."))
    effort_limit: PositiveFinite | None = Field(None, description=(
        "Top effort, N·m (revolute, continuous) or N (prismatic); goes into the URDF, "
        "not enforced by the kernel."))
    role: JointRole = Field("other", description=(
        "Which part of the robot the joint belongs to; the grab task drives the arm, "
        "gripper and base joints by this."))
    sim_joint_name: RosName | None = Field(None, description=(
        "The MJCF joint this joint reads and commands in simulation; none: not simulated."))

    @model_validator(mode="after")
    def _limits_fit_the_type(self) -> JointSpec:
        # The kernel's envelope check needs both bounds on every joint that moves; a joint
        # without them would be an unchecked degree of freedom.
        if self.joint_type != "fixed" and self.velocity_limit is None:
            raise ValueError(f"a {self.joint_type} joint needs velocity_limit")
        if self.joint_type in ("revolute", "prismatic") and self.position_limits is None:
            raise ValueError(f"a {self.joint_type} joint needs position_limits")
        if (
            self.position_limits is not None
            and not self.position_limits[0] < self.position_limits[1]
        ):
            raise ValueError("position_limits must be [lower, upper] with lower < upper")
        if math.sqrt(sum(a * a for a in self.axis_xyz)) < 1e-9:
            raise ValueError("axis_xyz must not be the zero vector")
        return self

    @property
    def movable(self) -> bool:
        return self.joint_type != "fixed"


class Intrinsics(Frozen):
    """Pinhole camera intrinsics, in pixels (no distortion: the simulator has none)."""

    # 4096 bounds what one simulated frame may cost (a 16k² render takes gigabytes).
    width: Annotated[int, Field(gt=0, le=4096)] = Field(
        description="Image width, pixels (at most 4096).")
    height: Annotated[int, Field(gt=0, le=4096)] = Field(
        description="Image height, pixels (at most 4096).")
    fx: PositiveFinite = Field(description="Focal length along image x, pixels.")
    fy: PositiveFinite = Field(description=(
        "Focal length along image y, pixels; lint checks it against the MJCF camera's fovy "
        "(fy = height / (2 tan(fovy/2)), within 1 %)."))
    cx: PositiveFinite = Field(description="Principal point x, pixels from the left edge.")
    cy: PositiveFinite = Field(description="Principal point y, pixels from the top edge.")


class SensorMetadata(Frozen):
    """Typed sensor metadata: only mjcf_camera exists (no free-form keys)."""

    mjcf_camera: RosName | None = Field(None, description=(
        "The MJCF <camera> this sensor renders from in simulation. Required for an RGB "
        "camera with an *_optical_frame frame_id (OR305)."))


Modality = Literal["rgb", "depth", "lidar_2d"]
Encoding = Literal["rgb8", "bgr8", "mono8", "32FC1", "16UC1"]


class SensorSpec(Frozen):
    """One sensor: a camera (rgb, depth) or a planar lidar."""

    name: RosName = Field(description=(
        "Sensor name, unique in sensors[]; its topics are derived from it."))
    modality: Modality = Field(description=(
        "rgb or depth camera (both need intrinsics), or lidar_2d; depth and lidar_2d need "
        "range_min_m and range_max_m."))
    frame_id: RosName = Field(description=(
        "Frame stamped on the sensor's messages: a link, or a camera's *_optical_frame "
        "(z forward, x right, y down, REP-103); a camera's is never world, map or odom."))
    parent_frame: RosName | None = Field(None, description=(
        "Link an *_optical_frame frame_id is attached to; must be a link of joints[]."))
    rate_hz: PositiveFinite = Field(description="Publishing rate, Hz.")
    intrinsics: Intrinsics | None = Field(None, description=(
        "Pinhole intrinsics; required for rgb and depth."))
    encoding: Encoding | None = Field(None, description=(
        "Image encoding (sensor_msgs/Image): rgb8, bgr8, mono8; depth as 32FC1 (metres) "
        "or 16UC1 (millimetres)."))
    range_min_m: PositiveFinite | None = Field(None, description=(
        "Nearest valid reading, metres; required for depth and lidar_2d."))
    range_max_m: PositiveFinite | None = Field(None, description=(
        "Farthest valid reading, metres, greater than range_min_m; required for depth and "
        "lidar_2d."))
    metadata: SensorMetadata = Field(SensorMetadata(), description=(
        "Typed metadata; only mjcf_camera."))

    @model_validator(mode="after")
    def _modality_fields(self) -> SensorSpec:
        if self.modality in ("rgb", "depth") and self.intrinsics is None:
            raise ValueError(f"a {self.modality} sensor needs intrinsics")
        if self.modality in ("depth", "lidar_2d"):
            if self.range_min_m is None or self.range_max_m is None:
                raise ValueError(f"a {self.modality} sensor needs range_min_m and range_max_m")
            if not self.range_min_m < self.range_max_m:
                raise ValueError("range_min_m must be less than range_max_m")
        return self

    @property
    def has_optical_frame(self) -> bool:
        return self.frame_id.endswith(OPTICAL_SUFFIX)


class CapsuleShape(Frozen):
    """A capsule along the link's local +z, starting at its origin, ``length_m`` between
    the two hemisphere centres."""

    shape: Literal["capsule"] = Field(description="The shape kind: capsule.")
    radius_m: PositiveFinite = Field(description="Capsule radius, metres.")
    length_m: Annotated[float, Field(ge=0, allow_inf_nan=False)] = Field(description=(
        "Distance between the two hemisphere centres along the shape's +z, metres; the "
        "capsule starts at its origin (not centred, unlike the upstream \"0.2\" format)."))


class SphereShape(Frozen):
    """A sphere centred on the shape's origin."""

    shape: Literal["sphere"] = Field(description="The shape kind: sphere.")
    radius_m: PositiveFinite = Field(description="Sphere radius, metres.")


class CollisionGeometry(Frozen):
    """A shape fixed to one link; the kernel's self-collision and voxel checks use them."""

    link_name: RosName = Field(description="Link the shape moves with.")
    shape: Annotated[CapsuleShape | SphereShape, Field(discriminator="shape")] = Field(
        description="The shape: {shape: capsule, radius_m, length_m} or {shape: sphere, "
        "radius_m}.")
    origin_xyz_rpy: tuple[Finite, Finite, Finite, Finite, Finite, Finite] = Field(
        (0.0,) * 6, description=(
            "Pose of the shape in the link's frame: x, y, z in metres, then roll, pitch, "
            "yaw in radians."))


def has_capsules(geometry: Iterable[CollisionGeometry]) -> bool:
    """Whether the voxel check has anything to test (spheres alone are not enough: the
    kernel's world check is capsule-vs-voxel)."""
    return any(g.shape.shape == "capsule" for g in geometry)


class SafetySpec(Frozen):
    """Kernel parameters. Ranges here are the floors the compiler also enforces on
    overrides: none of them can be loosened below a conservative kernel."""

    max_joint_speed_factor: Annotated[float, Field(gt=0, le=1, allow_inf_nan=False)] = Field(
        0.5, description=(
            "Fraction (0, 1] of each joint's velocity_limit the kernel lets a command "
            "reach; a faster command is rejected."))
    world_voxel_margin_m: Annotated[float, Field(ge=0, le=0.5, allow_inf_nan=False)] = Field(
        0.02, description=(
            "Clearance, metres, the kernel's voxel check keeps between every collision "
            "capsule and an occupied voxel (0 to 0.5)."))
    world_voxel_max_cells: Annotated[int, Field(gt=0, le=16_777_216)] = Field(
        262_144, description=(
            "Largest voxel grid (cells in the dense grid) the kernel checks; a bigger grid "
            "is over capacity and commands are rejected."))
    world_voxel_deadline_s: Annotated[float, Field(gt=0, le=5.0, allow_inf_nan=False)] = Field(
        1.0, description=(
            "Oldest voxel grid, seconds by its stamp, the kernel still checks against; an "
            "older one is stale and commands are rejected."))


class SimSpec(Frozen):
    """How the robot is simulated in MuJoCo."""

    mjcf: Annotated[str, StringConstraints(min_length=1, max_length=256)] = Field(
        description="The robot's MJCF (.xml), a relative path inside the robot's folder.")
    base_body: RosName = Field(description=(
        "MJCF body that is base_frame: the scene places it at its start pose."))
    home_joint_positions: dict[RosName, Finite] = Field(default_factory=dict, description=(
        "Start position of simulated joints by joint name, radians or metres; within "
        "position_limits. Joints not named start at the MJCF's default."))

    @model_validator(mode="after")
    def _mjcf_stays_in_robot_dir(self) -> SimSpec:
        parts = self.mjcf.replace("\\", "/").split("/")
        if any(not c.isprintable() for c in self.mjcf):
            raise ValueError("sim.mjcf must not contain control characters")
        if self.mjcf.startswith(("/", "\\")) or ":" in self.mjcf or ".." in parts:
            raise ValueError("sim.mjcf must be a relative path inside the robot's folder")
        if not self.mjcf.endswith(".xml"):
            raise ValueError("sim.mjcf must name an .xml MJCF file")
        return self


EmbodimentKind = Literal[
    "fixed_manipulator", "mobile_manipulator", "mobile_base", "humanoid", "quadruped", "other"
]


class RobotDescription(Frozen):
    """An openral-cfg robot.yaml (format 1)."""

    schema_version: Literal[1] = Field(description=(
        "1 for this format (the integer); the upstream OpenRAL format is the string \"0.2\"."))
    name: RosName = Field(description="Robot name; by convention its folder's name.")
    embodiment_kind: EmbodimentKind = Field(description="What kind of robot this is.")
    base_frame: RosName = Field("base_link", description=(
        "The robot's root link (REP-105 base_link); map -> odom -> base_frame."))
    odom_frame: RosName = Field("odom", description=(
        "Odometry frame, parent of base_frame (REP-105)."))
    map_frame: RosName = Field("map", description=(
        "World-fixed frame, parent of odom_frame (REP-105); the voxel map is in it."))
    joints: tuple[JointSpec, ...] = Field((), description=(
        "The kinematic tree below base_frame, one entry per joint."))
    sensors: tuple[SensorSpec, ...] = Field((), description=(
        "Cameras and lidars; the compiler derives the detection camera and the depth "
        "source for the voxel map from them."))
    collision_geometry: tuple[CollisionGeometry, ...] = Field((), description=(
        "Capsules and spheres on links, for the kernel's self-collision check; capsules "
        "also for its voxel check (--enable-octomap-kernel-check)."))
    allowed_collision_pairs: tuple[tuple[RosName, RosName], ...] = Field((), description=(
        "[link_a, link_b] pairs the self-collision check skips (links that touch by "
        "design, e.g. neighbours)."))
    safety: SafetySpec = Field(SafetySpec(), description=(
        "Safety kernel parameters; --set may tighten them, never loosen them."))
    sim: SimSpec | None = Field(None, description=(
        "How to simulate the robot in MuJoCo; without it the plan is for hardware."))

    @model_validator(mode="after")
    def _frames_are_distinct(self) -> RobotDescription:
        # map -> odom -> base_link is a chain of three different frames (REP-105); a robot
        # that names two of them alike would make TF a loop at run time.
        frames = (self.map_frame, self.odom_frame, self.base_frame)
        if len(set(frames)) != 3:
            raise ValueError("map_frame, odom_frame and base_frame must be three different "
                             f"frames, got {frames}")
        return self

    @field_validator("schema_version", mode="before")
    @classmethod
    def _version_is_an_int(cls, v: object) -> object:
        # Literal[1] alone accepts True (True == 1); the JSON Schema's const does not.
        if isinstance(v, bool):
            raise ValueError("schema_version must be the integer 1")
        return v

    @property
    def links(self) -> frozenset[str]:
        names = {self.base_frame}
        for j in self.joints:
            names.add(j.parent_link)
            names.add(j.child_link)
        return frozenset(names)

    @property
    def has_capsules(self) -> bool:
        return has_capsules(self.collision_geometry)


class MjcfCamera(Frozen):
    name: str = Field(description="The MJCF camera's name.")
    fovy_deg: float = Field(description="Its vertical field of view, degrees.")
    body: str = Field(description="The MJCF body it is attached to.")


class MjcfFacts(Frozen):
    """What later stages need to know of a robot's MJCF, extracted once (with MuJoCo) so
    the compiler never imports MuJoCo. ``path`` is relative to the robots dir."""

    path: str
    cameras: tuple[MjcfCamera, ...] = ()
    joints: tuple[str, ...] = ()
    bodies: tuple[str, ...] = ()

    def camera(self, name: str) -> MjcfCamera | None:
        return next((c for c in self.cameras if c.name == name), None)
