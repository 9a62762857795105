"""How high the content of each occupied voxel reaches, from the depth points that made it.

An occupied 5 cm cell says only that something is in its cube. Where a surface lies just
above a cell boundary (the kitchen's counters at 0.90 m, on the 5 cm lattice), the
occupied layer's cubes reach 5 cm above the real top, and a planner that keeps its
clearance to the cubes keeps the arm 5 cm further from the counter than it need be.

OctoMap marks a cell occupied only from the points that fell into it. ``PointTops`` keeps,
for every cell of the map's lattice, the highest of all the points the depth camera ever
put in it: so a cell lowered to that height (plus a margin) still holds everything the
map knows to be in it, from every view. What no view saw, the map does not know either.
A cell for which no point is kept keeps its whole cube. The safety kernel never reads
this: it keeps its own rule on the cells.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_BIAS = 1 << 20  # lattice indices within ±2^20 cells (±52 km at 5 cm) pack into 21 bits


def _codes(keys: np.ndarray) -> np.ndarray:
    """One int64 per (n, 3) lattice index."""
    k = keys.astype(np.int64) + _BIAS
    return (k[:, 0] << 42) | (k[:, 1] << 21) | k[:, 2]


@dataclass(frozen=True)
class PointTops:
    """The highest point z (map frame) of every map-lattice cell that received one:
    ``codes`` sorted, ``tops`` beside them. Immutable: ``with_points`` returns a new one,
    so an observation may hold it as it was."""

    resolution: float
    codes: np.ndarray  # (m,) int64, sorted, unique
    tops: np.ndarray  # (m,) float

    @classmethod
    def empty(cls, resolution: float) -> PointTops:
        return cls(float(resolution), np.empty(0, np.int64), np.empty(0))

    def with_points(self, points_map: np.ndarray) -> PointTops:
        """These tops and those of ``points_map`` (n, 3), map frame."""
        pts = np.asarray(points_map, dtype=float)
        if len(pts) == 0:
            return self
        new, inverse = np.unique(_codes(np.floor(pts / self.resolution)), return_inverse=True)
        new_tops = np.full(len(new), -np.inf)
        np.maximum.at(new_tops, inverse, pts[:, 2])
        # Merged into the sorted codes: the ones already kept take the higher top, the
        # others are inserted where they sort (np.insert before the old index keeps the
        # order, the new codes being sorted too).
        at = np.searchsorted(self.codes, new)
        kept = at < len(self.codes)
        kept[kept] = self.codes[at[kept]] == new[kept]
        tops = self.tops.copy()
        tops[at[kept]] = np.maximum(tops[at[kept]], new_tops[kept])
        return PointTops(self.resolution, np.insert(self.codes, at[~kept], new[~kept]),
                         np.insert(tops, at[~kept], new_tops[~kept]))

    def cell_heights(self, occupancy: np.ndarray, origin: np.ndarray, resolution: float,
                     map_from_grid: np.ndarray, margin_m: float) -> np.ndarray:
        """(nx, ny, nz): how far above its floor each cell of a grid (its frame's z axis
        vertical, as the voxel bridge's base-frame grid) holds anything, at most
        ``resolution``. An occupied cell goes up to the highest kept point of the map
        cells its cube's bounding box in the map frame overlaps (every map cell the cube
        overlaps, and at a turned grid some beside it) plus ``margin_m``; one none of
        whose map cells has a kept point stays whole."""
        heights = np.full(occupancy.shape, float(resolution))
        cells = np.argwhere(occupancy)
        if len(cells) == 0 or len(self.codes) == 0 or abs(map_from_grid[2, 2] - 1.0) > 1e-9:
            return heights  # (a grid whose z is not the map's: its floors are not level)
        rot = map_from_grid[:3, :3]
        centres = (origin + (cells + 0.5) * resolution) @ rot.T + map_from_grid[:3, 3]
        half = np.abs(rot) @ np.full(3, resolution / 2) - 1e-6  # touching is not overlap
        first = np.floor((centres - half) / self.resolution).astype(np.int64)
        last = np.floor((centres + half) / self.resolution).astype(np.int64)
        span = int((last - first).max()) + 1
        offsets = np.stack(np.meshgrid(*[np.arange(span)] * 3, indexing="ij"), -1).reshape(-1, 3)
        keys = first[:, None, :] + offsets[None]  # (n, span^3, 3)
        valid = np.all(keys <= last[:, None, :], axis=2)
        codes = _codes(keys.reshape(-1, 3))
        at = np.clip(np.searchsorted(self.codes, codes), 0, len(self.codes) - 1)
        found = (self.codes[at] == codes).reshape(valid.shape) & valid
        top = np.where(found, self.tops[at].reshape(valid.shape), -np.inf).max(axis=1)
        floor_z = centres[:, 2] - resolution / 2
        known = np.isfinite(top)
        h = np.clip(top - floor_z + margin_m, 0.0, resolution)
        heights[tuple(cells[known].T)] = h[known]
        return heights
