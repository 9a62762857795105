"""voxel_bridge: lowers the live octree into the dense VoxelGrid the lifter and kernel read.

The grid is expressed in ``base_frame`` (the robot's base_link): the box
``box_min_base``..``box_max_base`` is fixed to the robot, so the kernel checks the space
around the arm and the lifter gets the workspace in front of it, wherever the base is.
Its resolution is the octree's. Cell (i, j, k) spans origin + (i, j, k)·res .. +res
(messages.VoxelGrid). The stamp is the octree's stamp, and the map->base transform is
looked up AT that stamp: the octree is a map-frame model as of its last cloud.

Lowering: the box's corners go to the map frame, the octree's occupied leaves inside
that map-frame bounding box are taken from the handle's snapshot, pruned leaves are
expanded so a large block fills every cell it covers, and every base cell that an
occupied map cube overlaps is marked (the cube's bounding box in base; an overlap thinner
than 0.1 mm does not count, so a shared face is not an overlap). The kernel's voxel check
treats a marked cell as occupied out to its own corners, so a map cube reaching past the
cells marked for it eats into the check's margin: binning only the cube's centre, as the
bridge did before, let it reach up to half a cell past them. When base's rotation
relative to map is a signed permutation (yaw a multiple of 90 degrees, to 1 mrad) the
grid's origin moves down onto the map lattice (by less than a cell; the box grows by at
most one cell per axis), so each map cube is exactly one base cell. At any other yaw each
cube marks the up to 3 x 3 x 2 cells its rotated bounding box touches.

Capacity: nx·ny·nz > max_cells publishes a grid with status "over_capacity" and no
cells, never a silently truncated one (the kernel fails closed on it). No octree yet or
no TF at its stamp publishes nothing (the consumers see the grid go stale).
"""

from __future__ import annotations

import numpy as np

from openral_cfg.contracts.messages import OctreeHandle, VoxelGrid
from openral_cfg.geometry import invert_transform, transform_points
from openral_cfg.kinds.voxel_bridge import VoxelBridgeParams
from openral_cfg.perception.voxels import box_corners, expand_leaves, grid_size, leaves_in_box
from openral_cfg.runtime.component import Component
from openral_cfg.runtime.tf import TfError


def _lattice_aligned(rotation: np.ndarray) -> bool:
    """True when the rotation maps axes onto axes (a signed permutation) to within 1 mrad.
    It only picks the grid's origin; what is marked stays conservative either way."""
    return bool(np.all(np.isclose(np.abs(rotation), np.rint(np.abs(rotation)), atol=1e-3)))


def grid_origin(t_base_from_map: np.ndarray, box_min: np.ndarray, resolution: float
                ) -> np.ndarray:
    """Where the grid starts (base frame): ``box_min``, or just below it on the map's
    lattice when the two lattices can line up (see the module docstring)."""
    box_min = np.asarray(box_min, dtype=np.float64)
    if not _lattice_aligned(t_base_from_map[:3, :3]):
        return box_min
    # Map cell faces sit at k·res in map, so at t + m·res along each base axis.
    t = t_base_from_map[:3, 3]
    return t + np.floor((box_min - t) / resolution + 1e-9) * resolution


# Overlaps thinner than this are not counted: a cube that shares a face with a cell (or
# that a base yaw of a few microradians tilts 20 micrometres into it) does not occupy it.
# What may stick out of the marked cells is this thin, so the kernel's margin is met to
# within sqrt(3) x 0.1 mm (the bridge before binned centres: up to half a cell).
_TOUCH_EPS = 1e-4


def mark_cubes(centres: np.ndarray, half: np.ndarray, origin: np.ndarray, resolution: float,
               size: tuple[int, int, int]) -> np.ndarray:
    """(nx, ny, nz) uint8: 1 in every cell that an axis-aligned box ``centre ± half``
    (base frame) overlaps; boxes outside the grid are ignored."""
    grid = np.zeros(size, dtype=np.uint8)
    if centres.shape[0] == 0:
        return grid
    rel = (centres - origin) / resolution
    eps = _TOUCH_EPS / resolution  # in cells
    lo = np.floor(rel - half / resolution + eps).astype(np.int64)
    hi = np.floor(rel + half / resolution - eps).astype(np.int64)
    span = int((hi - lo).max()) + 1
    dims = np.asarray(size)
    for off in np.ndindex(span, span, span):
        ijk = lo + np.asarray(off)
        keep = np.all((ijk <= hi) & (ijk >= 0) & (ijk < dims), axis=1)
        i, j, k = ijk[keep].T
        grid[i, j, k] = 1
    return grid


def lower(handle: OctreeHandle, t_base_from_map: np.ndarray,
          box_min: np.ndarray, box_max: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(occupancy (nx, ny, nz) uint8, origin) of the box (base frame) from the octree's
    occupied leaves (map frame): every cell an occupied map cube overlaps."""
    resolution = float(handle.resolution)
    origin = grid_origin(t_base_from_map, box_min, resolution)
    size = grid_size(origin, box_max, resolution)
    t_map_from_base = invert_transform(t_base_from_map)
    corners = transform_points(t_map_from_base, box_corners(origin, box_max))
    centres, sizes = leaves_in_box(handle.occupied_centres, handle.occupied_sizes,
                                   corners.min(axis=0), corners.max(axis=0))
    cells = expand_leaves(centres, sizes, resolution)
    pts = transform_points(t_base_from_map, cells) if cells.shape[0] else cells
    # A map cube's half extent along each base axis (|R| maps the cube's half sides).
    half = np.abs(t_base_from_map[:3, :3]) @ np.full(3, resolution / 2)
    return mark_cubes(pts, half, origin, resolution, size), origin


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
        # The capacity is judged on the largest grid this box can become (one more cell
        # per axis once the origin moves to the map lattice), before any TF lookup.
        size = tuple(n + 1 for n in grid_size(box_min, box_max, res))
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
        occ, origin = lower(handle, t_base_from_map, box_min, box_max)
        status = "ok" if occ.any() else "empty"
        return VoxelGrid(stamp=handle.stamp, frame_id=p.base_frame, origin=origin,
                         resolution=res, size=occ.shape, occupancy=occ, status=status)
