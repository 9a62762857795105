"""voxel_bridge: lowers the octree into the dense base-frame voxel grid."""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated

from pydantic import Field

from openral_cfg import topics as T
from openral_cfg.contracts.params import Params, Rate, Topic
from openral_cfg.description.models import (
    Finite,
    RosName,
)
from openral_cfg.kinds import octomap_server
from openral_cfg.kinds.spec import KindSpec, Ports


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


if TYPE_CHECKING:
    from openral_cfg.kinds.spec import NodeInputs


def build(inputs: NodeInputs) -> VoxelBridgeParams:
    d = inputs.description
    return VoxelBridgeParams(
        base_frame=d.base_frame,
        map_frame=d.map_frame,
        # The bridge's budget is the kernel's: the kernel must never receive more cells
        # than it promised to check within its deadline.
        max_cells=inputs.posture.world_voxel_max_cells,
    )


def ports(p: VoxelBridgeParams) -> Ports:
    return ((p.voxels_topic, T.VOXEL_GRID_MSG),), ((p.octree_topic, T.OCTOMAP_MSG), *T.TF_IN)


KIND = KindSpec(
    name="voxel_bridge", params=VoxelBridgeParams, presence=octomap_server.presence,
    requires=octomap_server.requires, added_by=octomap_server.KIND.added_by,
    build=build, ports=ports,
    runtime="openral_cfg.components.voxel_bridge:VoxelBridge",
    pipelined=True,
)
