"""world_state: lifts 2-D detections against the voxel map into tracked 3-D objects."""

from __future__ import annotations

from typing import TYPE_CHECKING

from openral_cfg import topics as T
from openral_cfg.compiler.params import LiftCamera, WorldStateParams
from openral_cfg.kinds import object_detector
from openral_cfg.kinds.spec import KindSpec, Ports

if TYPE_CHECKING:
    from openral_cfg.compiler.graph import NodeInputs


def build(inputs: NodeInputs) -> WorldStateParams:
    d = inputs.description
    return WorldStateParams(
        map_frame=d.map_frame,
        base_frame=d.base_frame,
        cameras=tuple(
            LiftCamera(sensor_id=s.name, frame_id=s.frame_id, intrinsics=s.intrinsics)
            for s in inputs.cameras.liftable
            if s.intrinsics is not None
        ),
    )


def ports(p: WorldStateParams) -> Ports:
    return ((p.objects_topic, T.WORLD_OBJECTS_MSG),), (
        (p.detections_topic, T.DETECTION2D_ARRAY_MSG), (p.voxels_topic, T.VOXEL_GRID_MSG),
        *T.TF_IN)


KIND = KindSpec(
    name="world_state", params=WorldStateParams, present=object_detector.present,
    build=build, ports=ports,
    runtime="openral_cfg.runtime.components.world_state:WorldState",
)
