"""Typed in-process messages. Every message carries `stamp` (sim time, seconds).

Arrays are numpy; frames are ROS names. Index orders are documented where they matter.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from openral_cfg import topics as T


@dataclass(frozen=True)
class JointState:
    stamp: float
    names: tuple[str, ...]  # robot.yaml joint names
    positions: np.ndarray  # (n,)
    velocities: np.ndarray  # (n,)


@dataclass(frozen=True)
class JointCommand:
    stamp: float
    names: tuple[str, ...]
    positions: np.ndarray  # (n,) position targets
    source: str  # component name that produced it


@dataclass(frozen=True)
class TransformStamped:
    stamp: float
    parent: str
    child: str
    matrix: np.ndarray  # (4, 4) T_parent_from_child


@dataclass(frozen=True)
class TFMessage:
    stamp: float
    transforms: tuple[TransformStamped, ...]


@dataclass(frozen=True)
class Image:
    stamp: float
    sensor: str
    frame_id: str
    data: np.ndarray  # (h, w, 3) uint8 RGB
    fx: float
    fy: float
    cx: float
    cy: float


@dataclass(frozen=True)
class DepthImage:
    stamp: float
    sensor: str
    frame_id: str
    data: np.ndarray  # (h, w) float32 metres along the optical z axis; 0 = no return
    fx: float
    fy: float
    cx: float
    cy: float


@dataclass(frozen=True)
class Segmentation:
    """Sim-only: per-pixel object label ids for the detector; never leaves the sim side."""

    stamp: float
    sensor: str
    ids: np.ndarray  # (h, w) int32, 0 = background, k = labels[k]
    labels: dict[int, str]


@dataclass(frozen=True)
class PointCloud:
    stamp: float
    sensor: str
    frame_id: str  # the optical frame
    points: np.ndarray  # (n, 3) float32, finite, in frame_id


@dataclass(frozen=True)
class OctreeHandle:
    """A snapshot of the octree's occupied leaves at ``stamp`` (consumers never walk the
    tree: pyoctomap has no bulk export, a walk is a per-leaf Python loop), and the tree
    itself for the wire encoder only: ``runtime/wire.py`` serialises it (OctoMap binary,
    ``octomap_msgs/Octomap``) synchronously at publish time, so what is recorded is the
    tree as of this message. Consumers read the snapshot only."""

    stamp: float
    frame_id: str
    resolution: float
    tree: object = field(compare=False, repr=False)
    occupied_centres: np.ndarray  # (k, 3) leaf centres in frame_id
    occupied_sizes: np.ndarray  # (k,) leaf edge lengths (> resolution for pruned leaves)


@dataclass(frozen=True)
class VoxelGrid:
    """Dense occupancy in `frame_id`. Cell (i, j, k) spans origin + (i, j, k)·resolution
    to origin + (i+1, j+1, k+1)·resolution; `occupancy` is uint8 (1 = occupied) of shape
    `size` = (nx, ny, nz), C order (k fastest). status != "ok" means no usable cells."""

    stamp: float
    frame_id: str
    origin: np.ndarray  # (3,) min corner
    resolution: float
    size: tuple[int, int, int]
    occupancy: np.ndarray  # (nx, ny, nz) uint8
    status: Literal["ok", "over_capacity", "empty"] = "ok"
    detail: str = ""


@dataclass(frozen=True)
class OccupancyGrid:
    """A map-frame 2-D grid (nav_msgs/OccupancyGrid): cell (i, j) spans
    origin + (i, j)·resolution to origin + (i+1, j+1)·resolution; ``cells`` is int8 of
    shape (nx, ny): -1 unknown, 0 free, 100 occupied (perception/projected_map.py). On
    the wire ``data`` is row-major with x fastest (index i + j·width), width = nx."""

    stamp: float
    frame_id: str
    origin: np.ndarray  # (2,) min corner (x, y); the grid is axis-aligned, z = 0
    resolution: float
    cells: np.ndarray  # (nx, ny) int8


@dataclass(frozen=True)
class Detection2D:
    label: str
    confidence: float
    bbox_xyxy: tuple[float, float, float, float]  # pixels in the detector's image
    sensor_id: str
    stamp: float
    image_width: int
    image_height: int


@dataclass(frozen=True)
class Detections:
    stamp: float
    sensor_id: str
    detections: tuple[Detection2D, ...]


@dataclass(frozen=True)
class DetectedObject:
    track_id: int
    label: str
    xyz: tuple[float, float, float]  # centre, map frame
    extent: tuple[float, float, float]
    confidence: float
    frame_id: str
    observations: int
    last_seen: float
    # The object's own box from the depth cloud (perception/geometry.py), None until
    # measured: centre, (along its axis, across, height), the axis's yaw. ``extent`` above
    # stays the voxel box the kernel's grasp exclusion and the planner's clearance take.
    geometry_centre: tuple[float, float, float] | None = None
    geometry_size: tuple[float, float, float] | None = None
    geometry_yaw: float | None = None
    # The grab task declared it holds this track (topics.HELD): in the hand, not lost.
    held: bool = False


@dataclass(frozen=True)
class SkippedDetection:
    label: str
    sensor_id: str
    stamp: float
    reason: Literal[
        "stale_voxels", "no_voxels", "tf_missing", "too_few_voxels", "unknown_sensor_id"
    ]
    detail: str = ""


@dataclass(frozen=True)
class WorldObjects:
    stamp: float
    objects: tuple[DetectedObject, ...]
    skipped: tuple[SkippedDetection, ...] = ()


@dataclass(frozen=True)
class KernelStatus:
    stamp: float
    state: Literal["ok", "rejected", "estop", "refused"]
    kind: Literal["envelope", "self", "world", "stale", "no_grid", "over_capacity", "nan", "tf", ""]
    detail: str = ""
    links: tuple[str, ...] = ()
    cell: tuple[int, int, int] | None = None
    min_distance_m: float | None = None
    step: int = 0
    extra: dict[str, float] = field(default_factory=dict)
    # The typed reason (runtime.kernel_core.Reason value); ``kind`` is its coarser,
    # report-facing class (nan / envelope / self / world / no_grid / stale / ...).
    reason: str = ""


@dataclass(frozen=True)
class GraspDeclaration:
    """The task controller says it is grasping world_state track ``track_id`` (labelled
    ``label``); ``active=False`` withdraws it. The kernel takes the object's box from its
    own copy of world_state's tracks, never from this message."""

    stamp: float
    track_id: int
    label: str
    active: bool
    source: str


# The ROS 2 type each class travels as (runtime/wire.py converts; a typed port checks a
# published message against its topic's declared type with this table, without loading
# the message library).
WIRE_TYPE: dict[type, str] = {
    JointState: T.JOINT_STATE_MSG,
    JointCommand: T.JOINT_TRAJECTORY_MSG,
    TFMessage: T.TF_MSG,
    Image: T.IMAGE_MSG,
    DepthImage: T.IMAGE_MSG,
    PointCloud: T.POINT_CLOUD2_MSG,
    Segmentation: T.SEGMENTATION_MSG,
    OctreeHandle: T.OCTOMAP_MSG,
    VoxelGrid: T.VOXEL_GRID_MSG,
    OccupancyGrid: T.OCCUPANCY_GRID_MSG,
    Detections: T.DETECTION2D_ARRAY_MSG,
    WorldObjects: T.WORLD_OBJECTS_MSG,
    KernelStatus: T.DIAGNOSTIC_ARRAY_MSG,
    GraspDeclaration: T.GRASP_DECLARATION_MSG,
}
