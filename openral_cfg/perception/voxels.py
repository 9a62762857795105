"""Octree -> dense grid lowering helpers (pyoctomap in, numpy out).

pyoctomap 1.2.2 has no bulk export of occupied leaves: ``extractPointCloud`` walks every
leaf in Python and also expands free space, and ``getLabels`` searches point by point.
The cheapest path it offers is its C++ leaf iterator restricted to a bounding box
(``begin_leafs_bbx``), with ``isNodeOccupied(iterator)``; that walk (~0.4 µs per leaf)
is the only per-leaf step here. Everything after it (expanding pruned leaves, the
transform into the grid frame, binning) is vectorised.
"""

from __future__ import annotations

import numpy as np
import pyoctomap


def occupied_leaves(tree: pyoctomap.OcTree, bbx_min: np.ndarray | None = None,
                    bbx_max: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Centres (k, 3) and edge lengths (k,) of the occupied leaves, of the whole tree or
    of those touching a map-frame box.

    A leaf pruned to a larger cube (all eight children equal) is one entry with a larger
    edge; ``expand_leaves`` turns it back into finest cells."""
    coords: list[list[float]] = []
    sizes: list[float] = []
    if bbx_min is None or bbx_max is None:
        leaves = tree.begin_leafs()
    else:
        lo = np.asarray(bbx_min, dtype=np.float64)
        hi = np.asarray(bbx_max, dtype=np.float64)
        leaves = tree.begin_leafs_bbx(lo, hi)
    for leaf in leaves:  # pyoctomap's C++ iterator; see module doc
        if tree.isNodeOccupied(leaf):
            coords.append(leaf.getCoordinate())
            sizes.append(leaf.getSize())
    if not coords:
        return np.zeros((0, 3)), np.zeros(0)
    return np.asarray(coords, dtype=np.float64), np.asarray(sizes, dtype=np.float64)


def leaves_in_box(centres: np.ndarray, sizes: np.ndarray, lo: np.ndarray, hi: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The leaves (cubes) that overlap the axis-aligned box [lo, hi]."""
    half = sizes[:, None] / 2.0
    keep = np.all((centres + half >= lo) & (centres - half <= hi), axis=1)
    return centres[keep], sizes[keep]


def expand_leaves(centres: np.ndarray, sizes: np.ndarray, resolution: float) -> np.ndarray:
    """Finest-cell centres covered by the leaves: a leaf of edge n·resolution becomes n³
    cells, so a pruned block fills every cell it covers. One broadcast per distinct n."""
    if centres.shape[0] == 0:
        return np.zeros((0, 3))
    n_side = np.maximum(np.rint(sizes / resolution).astype(np.int64), 1)
    out = []
    for n in np.unique(n_side):
        sel = centres[n_side == n]
        if n == 1:
            out.append(sel)
            continue
        steps = (np.arange(n) - (n - 1) / 2.0) * resolution
        offsets = np.stack(np.meshgrid(steps, steps, steps, indexing="ij"), -1).reshape(-1, 3)
        out.append((sel[:, None, :] + offsets[None, :, :]).reshape(-1, 3))
    return np.concatenate(out)


def bin_points(points: np.ndarray, origin: np.ndarray, resolution: float,
               size: tuple[int, int, int]) -> np.ndarray:
    """(nx, ny, nz) uint8 grid, 1 where at least one point falls in the cell; points
    outside the grid are ignored."""
    grid = np.zeros(size, dtype=np.uint8)
    if points.shape[0] == 0:
        return grid
    ijk = np.floor((points - origin) / resolution).astype(np.int64)
    inside = np.all((ijk >= 0) & (ijk < np.asarray(size)), axis=1)
    i, j, k = ijk[inside].T
    grid[i, j, k] = 1
    return grid


def grid_size(box_min: np.ndarray, box_max: np.ndarray, resolution: float) -> tuple[int, int, int]:
    """Cells per axis covering [box_min, box_max]; a partial cell at the top counts."""
    n = np.ceil((np.asarray(box_max) - np.asarray(box_min)) / resolution - 1e-9).astype(int)
    nx, ny, nz = (int(max(v, 1)) for v in n)
    return nx, ny, nz


def grid_centres(occupancy: np.ndarray, origin: np.ndarray, resolution: float) -> np.ndarray:
    """(n, 3) centres of the occupied cells, in the grid's frame (C order of the cells)."""
    ijk = np.argwhere(occupancy > 0)
    return (ijk + 0.5) * resolution + np.asarray(origin, dtype=np.float64)


def box_corners(box_min: np.ndarray, box_max: np.ndarray) -> np.ndarray:
    """(8, 3) corners of an axis-aligned box."""
    lo, hi = np.asarray(box_min, float), np.asarray(box_max, float)
    sel = np.array(np.meshgrid([0, 1], [0, 1], [0, 1], indexing="ij")).reshape(3, 8).T
    return np.where(sel == 1, hi, lo)
