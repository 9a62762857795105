"""The octree projected to the floor: a map-frame 2-D grid of seen space (issue 17, part 2).

Each cell of the grid (the octree's resolution, on the octree's own lattice: cell
boundaries at multiples of the resolution) is one of

- ``OCCUPIED`` (100): an occupied leaf overlaps the cell's column in the obstacle band,
  some finest cell of the column whose centre lies in ``[z_min, z_max]``;
- ``FREE`` (0): no occupied leaf in the band, and free leaves cover the whole low part of
  the column, every finest cell whose centre lies in ``[z_min, free_z_max]`` (what a
  base hits is at floor level; a cell of that slab never seen leaves the column unknown);
- ``UNKNOWN`` (-1): anything else (never seen, or seen only in part).

That is nav_msgs/OccupancyGrid's convention (-1 / 0 / 100), the way the real ROS
octomap_server publishes ``projected_map``. The leaves are pyoctomap's: pruned leaves are
larger cubes and cover every cell they span. Leaves partition space, so counting the low
slab's cells each free leaf covers, per column, counts each cell at most once.
"""

from __future__ import annotations

import numpy as np

UNKNOWN = -1
FREE = 0
OCCUPIED = 100


def project_leaves(centres: np.ndarray, sizes: np.ndarray, occupied: np.ndarray,
                   resolution: float, z_min: float, z_max: float, free_z_max: float,
                   lo_xy: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(nx, ny) int8 grid over ``lo_xy + [0, shape) * resolution`` (lo_xy on the lattice)
    from leaves (centres (k, 3), edges (k,), occupied (k,) bool)."""
    nx, ny = shape
    res = resolution
    occ_grid = np.zeros((nx, ny), dtype=bool)
    free_count = np.zeros((nx, ny), dtype=np.int32)
    # The finest cells' centres in the band and in its low slab (on the lattice).
    k_lo = int(np.ceil(z_min / res - 0.5))
    k_hi = int(np.floor(z_max / res - 0.5))
    k_free = int(np.floor(free_z_max / res - 0.5))
    n_low = max(k_free - k_lo + 1, 0)
    if centres.shape[0] == 0 or n_low == 0:
        return np.full((nx, ny), UNKNOWN, dtype=np.int8)
    half = sizes / 2.0
    # Finest z indices a leaf covers: [floor((cz - h)/res + eps), ceil((cz + h)/res - eps) - 1].
    kz0 = np.floor((centres[:, 2] - half) / res + 1e-6).astype(np.int64)
    kz1 = np.ceil((centres[:, 2] + half) / res - 1e-6).astype(np.int64) - 1
    in_band = (kz1 >= k_lo) & (kz0 <= k_hi)
    low = np.clip(np.minimum(kz1, k_free) - np.maximum(kz0, k_lo) + 1, 0, None)
    # The xy cells a leaf covers, in grid indices (clipped to the grid).
    i0 = np.floor((centres[:, 0] - half - lo_xy[0]) / res + 1e-6).astype(np.int64)
    i1 = np.ceil((centres[:, 0] + half - lo_xy[0]) / res - 1e-6).astype(np.int64)
    j0 = np.floor((centres[:, 1] - half - lo_xy[1]) / res + 1e-6).astype(np.int64)
    j1 = np.ceil((centres[:, 1] + half - lo_xy[1]) / res - 1e-6).astype(np.int64)
    i0, i1 = np.clip(i0, 0, nx), np.clip(i1, 0, nx)
    j0, j1 = np.clip(j0, 0, ny), np.clip(j1, 0, ny)
    keep = (i1 > i0) & (j1 > j0)
    fine = (i1 - i0 == 1) & (j1 - j0 == 1)
    # Finest leaves (most of them) in one scatter each; pruned leaves one slice each.
    sel = keep & fine & occupied & in_band
    occ_grid[i0[sel], j0[sel]] = True
    sel = keep & fine & ~occupied & (low > 0)
    np.add.at(free_count, (i0[sel], j0[sel]), low[sel].astype(np.int32))
    for n in np.flatnonzero(keep & ~fine & ((occupied & in_band) | (~occupied & (low > 0)))):
        if occupied[n]:
            occ_grid[i0[n]:i1[n], j0[n]:j1[n]] = True
        else:
            free_count[i0[n]:i1[n], j0[n]:j1[n]] += int(low[n])
    out = np.full((nx, ny), UNKNOWN, dtype=np.int8)
    out[free_count >= n_low] = FREE
    out[occ_grid] = OCCUPIED
    return out


def band_leaves(tree: object, lo: np.ndarray, hi: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every leaf (occupied or free) touching the map-frame box [lo, hi]: centres, edges,
    occupied flags (pyoctomap's C++ bbx iterator, one Python step per leaf)."""
    coords: list[list[float]] = []
    sizes: list[float] = []
    occ: list[bool] = []
    t = tree
    for leaf in t.begin_leafs_bbx(np.asarray(lo, dtype=np.float64),  # type: ignore[attr-defined]
                                  np.asarray(hi, dtype=np.float64)):
        coords.append(leaf.getCoordinate())
        sizes.append(leaf.getSize())
        occ.append(t.isNodeOccupied(leaf))  # type: ignore[attr-defined]
    if not coords:
        return np.zeros((0, 3)), np.zeros(0), np.zeros(0, dtype=bool)
    return (np.asarray(coords, dtype=np.float64), np.asarray(sizes, dtype=np.float64),
            np.asarray(occ, dtype=bool))


def project_tree(tree: object, resolution: float, z_min: float, z_max: float,
                 free_z_max: float, lo_xy: np.ndarray | None = None,
                 hi_xy: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(origin_xy, grid) of the tree's known extent (or [lo_xy, hi_xy]), the band only."""
    if lo_xy is None or hi_xy is None:
        mn = np.asarray(tree.getMetricMin(), dtype=float)  # type: ignore[attr-defined]
        mx = np.asarray(tree.getMetricMax(), dtype=float)  # type: ignore[attr-defined]
        lo_xy, hi_xy = mn[:2], mx[:2]
    lo = np.floor(np.asarray(lo_xy, dtype=float) / resolution + 1e-9) * resolution
    hi = np.ceil(np.asarray(hi_xy, dtype=float) / resolution - 1e-9) * resolution
    shape = tuple(int(v) for v in np.maximum(np.rint((hi - lo) / resolution), 1))
    # The bbx iterator's box: the band's z range, just inside the grid's xy edges.
    eps = resolution * 1e-3
    box_lo = np.array([lo[0] + eps, lo[1] + eps, z_min])
    box_hi = np.array([hi[0] - eps, hi[1] - eps, z_max])
    c, s, o = band_leaves(tree, box_lo, box_hi)
    grid = project_leaves(c, s, o, resolution, z_min, z_max, free_z_max, lo,
                          (shape[0], shape[1]))
    return lo, grid
