"""world_state: lifts 2-D detections against the voxel map into tracked 3-D objects."""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated

from pydantic import Field

from openral_cfg import topics as T
from openral_cfg.contracts.params import Params, Rate, Topic
from openral_cfg.description.models import (
    CollisionGeometry,
    Intrinsics,
    JointSpec,
    RosName,
    has_capsules,
)
from openral_cfg.kinds import object_detector
from openral_cfg.kinds.spec import KindSpec, Ports


class LiftCamera(Params):
    sensor_id: RosName
    frame_id: RosName
    intrinsics: Intrinsics

class ArmOccluder(Params):
    """The robot's own collision model (the kernel's capsules) and the joint states that
    pose it: what the arm hides from the detection camera is not missing there."""

    joints: tuple[JointSpec, ...]
    collision_geometry: tuple[CollisionGeometry, ...]
    joint_states_topic: Topic = T.JOINT_STATES
    # A track whose image box the arm, in front of it, covers this much is hidden: no
    # miss. Half: a detector wants most of an object's pixels; less covered, it is seen.
    hidden_share: Annotated[float, Field(gt=0, le=1)] = 0.5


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
    # A track is an object only once it has been seen this often: one frame's false
    # detection (a ghost) stays in memory, where a second sighting can confirm it, and is
    # never reported, recalled or grabbed.
    report_after_observations: Annotated[int, Field(ge=1, le=100)] = 2
    # The depth camera's cloud, for each object's own geometry (perception/geometry.py),
    # and the angle one of its pixels spans (1 / fx): a pixel's footprint at a range.
    cloud_topic: Topic | None = None
    cloud_pixel_rad: Annotated[float, Field(gt=0, le=0.1)] | None = None
    # The grab task's declaration of the track it holds (a --grab plan): that track is
    # reported held and is not evicted while the hand hides it from the camera.
    held_topic: Topic | None = None
    # The arm, so a track it hides from the camera is not counted missing (None: no
    # occlusion reasoning; every in-view track without a box is a miss).
    arm: ArmOccluder | None = None


if TYPE_CHECKING:
    from openral_cfg.kinds.spec import NodeInputs


def build(inputs: NodeInputs) -> WorldStateParams:
    d = inputs.description
    cloud = inputs.cloud_source
    geometry = cloud is not None and cloud.intrinsics is not None
    return WorldStateParams(
        cloud_topic=T.points_topic(cloud.name) if geometry and cloud else None,
        cloud_pixel_rad=round(1.0 / cloud.intrinsics.fx, 9)
        if geometry and cloud and cloud.intrinsics else None,
        held_topic=T.HELD if inputs.options.grab is not None else None,
        arm=ArmOccluder(joints=d.joints, collision_geometry=d.collision_geometry)
        if has_capsules(d.collision_geometry) else None,
        map_frame=d.map_frame,
        base_frame=d.base_frame,
        cameras=tuple(
            LiftCamera(sensor_id=s.name, frame_id=s.frame_id, intrinsics=s.intrinsics)
            for s in inputs.cameras.liftable
            if s.intrinsics is not None
        ),
    )


def ports(p: WorldStateParams) -> Ports:
    cloud: tuple[T.Port, ...] = (
        ((p.cloud_topic, T.POINT_CLOUD2_MSG),) if p.cloud_topic is not None else ())
    held: tuple[T.Port, ...] = (
        ((p.held_topic, T.GRASP_DECLARATION_MSG),) if p.held_topic is not None else ())
    arm: tuple[T.Port, ...] = (
        ((p.arm.joint_states_topic, T.JOINT_STATE_MSG),) if p.arm is not None else ())
    return ((p.objects_topic, T.WORLD_OBJECTS_MSG),), (
        (p.detections_topic, T.DETECTION2D_ARRAY_MSG), (p.voxels_topic, T.VOXEL_GRID_MSG),
        *cloud, *held, *arm, *T.TF_IN)


KIND = KindSpec(
    name="world_state", params=WorldStateParams, presence=object_detector.presence,
    requires=object_detector.requires, added_by=object_detector.KIND.added_by,
    build=build, ports=ports,
    runtime="openral_cfg.components.world_state:WorldState",
    pipelined=True,
)
