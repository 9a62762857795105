"""voxel_bridge: lowers the octree into the dense base-frame voxel grid."""

from __future__ import annotations

from typing import TYPE_CHECKING

from openral_cfg import topics as T
from openral_cfg.compiler.params import VoxelBridgeParams
from openral_cfg.kinds import octomap_server
from openral_cfg.kinds.spec import KindSpec, Ports

if TYPE_CHECKING:
    from openral_cfg.compiler.graph import NodeInputs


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
    name="voxel_bridge", params=VoxelBridgeParams, present=octomap_server.present,
    build=build, ports=ports,
    runtime="openral_cfg.runtime.components.voxel_bridge:VoxelBridge",
)
