"""The plan's capsule-to-voxel clearance, compiled (numba).

Why compiled: with the kernel's voxel check on, planning the mug's grab asks the
clearance of some 3000 configurations, and ``model.collision``'s numpy rules spend most
of each call on per-capsule array calls over a dozen cells (issue 17 part 8). These are
the same two rules, for the planner only; the safety kernel keeps calling
``model.collision`` itself, and the tests hold the two to the same numbers:

- ``grid_clearance`` is ``capsules_vs_grid``: dist(segment, cell centre) − radius − the
  cell's half diagonal, over the occupied cells whose centres lie in the capsule's AABB
  grown by radius + margin + half diagonal, kept when below the margin;
- ``cells_clearance`` is ``capsules_vs_cells``: the exact distance from the segment to
  the occupied cell's cube (or the box up to the cell's height) − radius, over the cells
  the first rule's bounding sphere touches, kept when below the margin.

Each returns the least clearance kept, or inf (``capsules_vs_*`` returning None).
Products are loops: numba's ``@`` calls BLAS through SciPy, which is not a dependency.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from openral_cfg.task.ik_descent import JIT_OPTIONS

_EPS = 1e-24  # model.collision's: a segment shorter than 1e-12 m is a point


@njit(**JIT_OPTIONS)
def _index_bounds(start: np.ndarray, end: np.ndarray, reach: float, origin: np.ndarray,
                  resolution: float, shape: tuple[int, int, int]) -> np.ndarray:
    """``collision._centre_index_bounds`` for one capsule: [lo0, lo1, lo2, hi0, hi1, hi2]."""
    out = np.empty(6, dtype=np.int64)
    inv = 1.0 / resolution
    for a in range(3):
        lo_f = (min(start[a], end[a]) - reach - origin[a]) * inv - 0.5
        hi_f = (max(start[a], end[a]) + reach - origin[a]) * inv - 0.5
        out[a] = max(math.ceil(lo_f), 0)
        out[3 + a] = min(math.floor(hi_f), shape[a] - 1) + 1
    return out


@njit(**JIT_OPTIONS)
def _point_segment_sq(px: float, py: float, pz: float, start: np.ndarray, d: np.ndarray,
                      dd: float) -> float:
    rx, ry, rz = px - start[0], py - start[1], pz - start[2]
    if dd > _EPS:
        t = (rx * d[0] + ry * d[1] + rz * d[2]) * (1.0 / dd)
        t = min(1.0, max(0.0, t))
        rx, ry, rz = rx - t * d[0], ry - t * d[1], rz - t * d[2]
    return rx * rx + ry * ry + rz * rz


@njit(**JIT_OPTIONS)
def _segment_box_sq(start: np.ndarray, d: np.ndarray, lo: np.ndarray,
                    hi: np.ndarray) -> float:
    """``collision.segment_box_distance_sq`` for one box: the piecewise quadratic along
    the segment, minimised in closed form between consecutive crossings of the box's six
    planes."""
    breaks = np.empty(8)
    breaks[0], breaks[7] = 0.0, 1.0
    for a in range(3):
        if abs(d[a]) > 1e-15:
            inv = 1.0 / d[a]
            breaks[1 + a] = min(1.0, max(0.0, (lo[a] - start[a]) * inv))
            breaks[4 + a] = min(1.0, max(0.0, (hi[a] - start[a]) * inv))
        else:
            breaks[1 + a] = breaks[4 + a] = 0.0
    breaks.sort()
    best = math.inf
    for k in range(7):
        a0, b0 = breaks[k], breaks[k + 1]
        qa = qb = qc = 0.0
        for ax in range(3):
            mid = start[ax] + 0.5 * (a0 + b0) * d[ax]
            if mid < lo[ax]:
                plane = lo[ax]
            elif mid > hi[ax]:
                plane = hi[ax]
            else:
                continue
            off = start[ax] - plane
            qa += d[ax] * d[ax]
            qb += 2.0 * d[ax] * off
            qc += off * off
        t = min(b0, max(a0, -qb / (2.0 * qa))) if qa > 0.0 else a0
        best = min(best, max((qa * t + qb) * t + qc, 0.0))
    return best


@njit(**JIT_OPTIONS)
def _least(start: np.ndarray, end: np.ndarray, radius: np.ndarray, occupancy: np.ndarray,
           origin: np.ndarray, resolution: float, margin: float, cubes: bool,
           heights: np.ndarray) -> float:
    """Both rules: to the cells' centres less the half diagonal, or (``cubes``) to the
    cells' boxes (up to ``heights``) among those the first rule's sphere touches."""
    half_diag = 0.5 * math.sqrt(3.0) * resolution
    shape = occupancy.shape
    lo = np.empty(3)
    hi = np.empty(3)
    best = math.inf
    for g in range(radius.shape[0]):
        reach = radius[g] + margin + half_diag
        b = _index_bounds(start[g], end[g], reach, origin, resolution, shape)
        d = end[g] - start[g]
        dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
        least = math.inf
        for i in range(b[0], b[3]):
            for j in range(b[1], b[4]):
                for k in range(b[2], b[5]):
                    if occupancy[i, j, k] == 0:
                        continue
                    sq = _point_segment_sq(origin[0] + (i + 0.5) * resolution,
                                           origin[1] + (j + 0.5) * resolution,
                                           origin[2] + (k + 0.5) * resolution, start[g], d,
                                           dd)
                    if not cubes:
                        least = min(least, sq)
                        continue
                    if sq >= reach * reach:
                        continue
                    lo[0] = origin[0] + i * resolution
                    lo[1] = origin[1] + j * resolution
                    lo[2] = origin[2] + k * resolution
                    hi[0], hi[1] = lo[0] + resolution, lo[1] + resolution
                    hi[2] = lo[2] + heights[i, j, k]
                    least = min(least, _segment_box_sq(start[g], d, lo, hi))
        clearance = math.sqrt(least) - radius[g] - (0.0 if cubes else half_diag)
        if clearance < margin:
            best = min(best, clearance)
    return best


@njit(**JIT_OPTIONS)
def grid_clearance(start: np.ndarray, end: np.ndarray, radius: np.ndarray,
                   occupancy: np.ndarray, origin: np.ndarray, resolution: float,
                   margin: float) -> float:
    """``capsules_vs_grid``'s clearance (inf for None); ``start``/``end`` (G, 3) in the
    grid's frame."""
    return _least(start, end, radius, occupancy, origin, resolution, margin, False,
                  np.zeros((1, 1, 1)))  # (the heights are the cubes' rule's only)


@njit(**JIT_OPTIONS)
def cells_clearance(start: np.ndarray, end: np.ndarray, radius: np.ndarray,
                    occupancy: np.ndarray, origin: np.ndarray, resolution: float,
                    margin: float, heights: np.ndarray) -> float:
    """``capsules_vs_cells``' clearance (inf for None): each cell is the box from its
    floor up to ``heights`` (the occupancy's shape; ``resolution`` everywhere: the whole
    cubes, ``capsules_vs_cells`` without heights)."""
    return _least(start, end, radius, occupancy, origin, resolution, margin, True, heights)
