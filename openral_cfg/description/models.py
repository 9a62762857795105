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
    name: RosName
    joint_type: JointType
    parent_link: RosName
    child_link: RosName
    origin_xyz: Vec3 = (0.0, 0.0, 0.0)
    origin_rpy: Vec3 = (0.0, 0.0, 0.0)
    axis_xyz: Vec3 = (0.0, 0.0, 1.0)
    position_limits: tuple[Finite, Finite] | None = None
    velocity_limit: PositiveFinite | None = None
    effort_limit: PositiveFinite | None = None
    role: JointRole = "other"
    sim_joint_name: RosName | None = None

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
    # 4096 bounds what one simulated frame may cost (a 16k² render takes gigabytes).
    width: Annotated[int, Field(gt=0, le=4096)]
    height: Annotated[int, Field(gt=0, le=4096)]
    fx: PositiveFinite
    fy: PositiveFinite
    cx: PositiveFinite
    cy: PositiveFinite


class SensorMetadata(Frozen):
    mjcf_camera: RosName | None = None


Modality = Literal["rgb", "depth", "lidar_2d"]
Encoding = Literal["rgb8", "bgr8", "mono8", "32FC1", "16UC1"]


class SensorSpec(Frozen):
    name: RosName
    modality: Modality
    frame_id: RosName
    parent_frame: RosName | None = None
    rate_hz: PositiveFinite
    intrinsics: Intrinsics | None = None
    encoding: Encoding | None = None
    range_min_m: PositiveFinite | None = None
    range_max_m: PositiveFinite | None = None
    metadata: SensorMetadata = SensorMetadata()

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

    shape: Literal["capsule"]
    radius_m: PositiveFinite
    length_m: Annotated[float, Field(ge=0, allow_inf_nan=False)]


class SphereShape(Frozen):
    shape: Literal["sphere"]
    radius_m: PositiveFinite


class CollisionGeometry(Frozen):
    link_name: RosName
    shape: Annotated[CapsuleShape | SphereShape, Field(discriminator="shape")]
    origin_xyz_rpy: tuple[Finite, Finite, Finite, Finite, Finite, Finite] = (0.0,) * 6


def has_capsules(geometry: Iterable[CollisionGeometry]) -> bool:
    """Whether the voxel check has anything to test (spheres alone are not enough: the
    kernel's world check is capsule-vs-voxel)."""
    return any(g.shape.shape == "capsule" for g in geometry)


class SafetySpec(Frozen):
    """Kernel parameters. Ranges here are the floors the compiler also enforces on
    overrides: none of them can be loosened below a conservative kernel."""

    max_joint_speed_factor: Annotated[float, Field(gt=0, le=1, allow_inf_nan=False)] = 0.5
    world_voxel_margin_m: Annotated[float, Field(ge=0, le=0.5, allow_inf_nan=False)] = 0.02
    world_voxel_max_cells: Annotated[int, Field(gt=0, le=16_777_216)] = 262_144
    world_voxel_deadline_s: Annotated[float, Field(gt=0, le=5.0, allow_inf_nan=False)] = 1.0


class SimSpec(Frozen):
    mjcf: Annotated[str, StringConstraints(min_length=1, max_length=256)]
    base_body: RosName
    home_joint_positions: dict[RosName, Finite] = Field(default_factory=dict)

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
    schema_version: Literal[1]
    name: RosName
    embodiment_kind: EmbodimentKind
    base_frame: RosName = "base_link"
    odom_frame: RosName = "odom"
    map_frame: RosName = "map"
    joints: tuple[JointSpec, ...] = ()
    sensors: tuple[SensorSpec, ...] = ()
    collision_geometry: tuple[CollisionGeometry, ...] = ()
    allowed_collision_pairs: tuple[tuple[RosName, RosName], ...] = ()
    safety: SafetySpec = SafetySpec()
    sim: SimSpec | None = None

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
    name: str
    fovy_deg: float
    body: str


class MjcfFacts(Frozen):
    """What later stages need to know of a robot's MJCF, extracted once (with MuJoCo) so
    the compiler never imports MuJoCo. ``path`` is relative to the robots dir."""

    path: str
    cameras: tuple[MjcfCamera, ...] = ()
    joints: tuple[str, ...] = ()
    bodies: tuple[str, ...] = ()

    def camera(self, name: str) -> MjcfCamera | None:
        return next((c for c in self.cameras if c.name == name), None)
