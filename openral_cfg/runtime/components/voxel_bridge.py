"""voxel_bridge: lowers the live octree into the dense VoxelGrid the lifter and kernel read.

The grid is expressed in ``base_frame`` (the robot's base_link): the box
``box_min_base``..``box_max_base`` is fixed to the robot, so the kernel checks the space
around the arm and the lifter gets the workspace in front of it, wherever the base is.
Its resolution is the octree's. Cell (i, j, k) spans origin + (i, j, k)·res .. +res
(messages.VoxelGrid). The stamp is the octree's stamp, and the map->base transform is
looked up AT that stamp: the octree is a map-frame model as of its last cloud.

Lowering: the box's corners go to the map frame, the octree's occupied leaves inside
that map-frame bounding box are taken from the handle's snapshot, pruned leaves are
expanded so a large block fills every cell it covers, the centres go map -> base and
are binned. When base is rotated relative to map (yaw not a multiple of 90 degrees) the
two lattices do not line up and one centre per map cell could leave holes in the base
grid, so each map cell is then sampled at its 8 half-offsets (±res/4) instead.

Capacity: nx·ny·nz > max_cells publishes a grid with status "over_capacity" and no
cells, never a silently truncated one (the kernel fails closed on it). No octree yet or
no TF at its stamp publishes nothing (the consumers see the grid go stale).
"""

from __future__ import annotations

import numpy as np

from openral_cfg.compiler.params import VoxelBridgeParams
from openral_cfg.geometry import invert_transform, transform_points
from openral_cfg.runtime.component import Component
from openral_cfg.runtime.messages import OctreeHandle, VoxelGrid
from openral_cfg.runtime.tf import TfError
from openral_cfg.runtime.voxels import (
    bin_points,
    box_corners,
    expand_leaves,
    grid_size,
    leaves_in_box,
)

_HALF_OFFSETS = np.array(
    [(i, j, k) for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], dtype=np.float64
) / 4.0


def _lattice_aligned(rotation: np.ndarray) -> bool:
    """True when the rotation maps axes onto axes (a signed permutation)."""
    return bool(np.all(np.isclose(np.abs(rotation), np.rint(np.abs(rotation)), atol=1e-6)))


def lower(handle: OctreeHandle, t_base_from_map: np.ndarray,
          box_min: np.ndarray, box_max: np.ndarray) -> np.ndarray:
    """Occupancy (nx, ny, nz) uint8 of the box (base frame) from the octree's occupied
    leaves (map frame)."""
    resolution = float(handle.resolution)
    size = grid_size(box_min, box_max, resolution)
    t_map_from_base = invert_transform(t_base_from_map)
    corners = transform_points(t_map_from_base, box_corners(box_min, box_max))
    centres, sizes = leaves_in_box(handle.occupied_centres, handle.occupied_sizes,
                                   corners.min(axis=0), corners.max(axis=0))
    cells = expand_leaves(centres, sizes, resolution)
    if not _lattice_aligned(t_base_from_map[:3, :3]):
        cells = (cells[:, None, :] + _HALF_OFFSETS[None] * resolution).reshape(-1, 3)
    pts = transform_points(t_base_from_map, cells) if cells.shape[0] else cells
    return bin_points(pts, np.asarray(box_min, float), resolution, size)


class VoxelBridge(Component[VoxelBridgeParams]):
    params_model = VoxelBridgeParams

    def start(self) -> None:
        self._octrees = self.ports.subscribe(self.params.octree_topic)
        self._tf = self.ports.tf_listener()
        self._voxels = self.ports.publisher(self.params.voxels_topic)
        self._handle: OctreeHandle | None = None
        self._last: OctreeHandle | None = None
        self.published = 0
        self.tf_missing = 0

    def step(self, t: float) -> None:
        for handle in self._octrees.drain():  # only the newest snapshot matters
            self._handle = handle
        handle = self._handle
        if handle is None or handle is self._last:
            return  # nothing new since the last grid: republishing would fake freshness
        grid = self.make_grid(handle)
        if grid is not None:
            self._last = handle
            self.published += 1
            self._voxels.publish(grid)

    def make_grid(self, handle: OctreeHandle) -> VoxelGrid | None:
        p = self.params
        box_min = np.asarray(p.box_min_base, dtype=np.float64)
        box_max = np.asarray(p.box_max_base, dtype=np.float64)
        res = float(handle.resolution)
        size = grid_size(box_min, box_max, res)
        n_cells = size[0] * size[1] * size[2]
        if n_cells > p.max_cells:
            return VoxelGrid(
                stamp=handle.stamp, frame_id=p.base_frame, origin=box_min, resolution=res,
                size=size, occupancy=np.zeros((0, 0, 0), dtype=np.uint8),
                status="over_capacity",
                detail=f"{size[0]}x{size[1]}x{size[2]} = {n_cells} cells > max_cells "
                f"{p.max_cells}; shrink the box or coarsen the octree",
            )
        try:
            t_base_from_map = self._tf.lookup(p.base_frame, handle.frame_id, handle.stamp)
        except TfError:
            self.tf_missing += 1
            return None
        occ = lower(handle, t_base_from_map, box_min, box_max)
        status = "ok" if occ.any() else "empty"
        return VoxelGrid(stamp=handle.stamp, frame_id=p.base_frame, origin=box_min,
                         resolution=res, size=size, occupancy=occ, status=status)
