"""Distances for the safety kernel and the planner: segment-segment, capsule-capsule,
capsule-vs-voxels.

Everything is vectorised over leading axes; no Python loop runs per cell or per pair.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_EPS = 1e-24  # squared length below which a segment is a point (1e-12 m: far below noise)
_PARALLEL = 1e-12  # relative: sin² of the angle below which two segments count as parallel


def segment_distance(
    p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray
) -> np.ndarray:
    """Shortest distance between segments [p1, q1] and [p2, q2], broadcasting over the
    leading axes of (..., 3) inputs. Degenerate (zero-length) segments are points.

    Closed form of the clamped least-squares problem (Ericson, RTCD §5.1.9), with the
    branches turned into masks so a whole batch is one pass."""
    d1 = q1 - p1
    d2 = q2 - p2
    r = p1 - p2
    a = np.einsum("...i,...i->...", d1, d1)
    e = np.einsum("...i,...i->...", d2, d2)
    f = np.einsum("...i,...i->...", d2, r)
    c = np.einsum("...i,...i->...", d1, r)
    b = np.einsum("...i,...i->...", d1, d2)
    a_ok = a > _EPS
    e_ok = e > _EPS
    a_safe = np.where(a_ok, a, 1.0)
    e_safe = np.where(e_ok, e, 1.0)
    denom = a * e - b * b
    # Non-parallel: the unclamped minimiser on the first segment; parallel: any s (take 0).
    general = denom > _PARALLEL * a_safe * e_safe
    s = np.where(general, np.clip((b * f - c * e) / np.where(general, denom, 1.0), 0.0, 1.0), 0.0)
    t = (b * s + f) / e_safe
    # t outside [0, 1]: clamp it and re-solve s for that end of the second segment.
    s = np.where(t < 0.0, np.clip(-c / a_safe, 0.0, 1.0), s)
    s = np.where(t > 1.0, np.clip((b - c) / a_safe, 0.0, 1.0), s)
    t = np.clip(t, 0.0, 1.0)
    # Degenerate cases: second segment a point -> project it onto the first, and so on.
    s = np.where(e_ok, s, np.clip(-c / a_safe, 0.0, 1.0))
    t = np.where(e_ok, np.where(a_ok, t, np.clip(f / e_safe, 0.0, 1.0)), 0.0)
    s = np.where(a_ok, s, 0.0)
    diff = (p1 + d1 * s[..., None]) - (p2 + d2 * t[..., None])
    return np.sqrt(np.einsum("...i,...i->...", diff, diff))


def point_segment_distance_sq(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Squared distance of (N, 3) points to the segment [a, b]."""
    d = b - a
    dd = float(d @ d)
    rel = points - a
    t = np.clip(rel @ d / dd, 0.0, 1.0) if dd > _EPS else np.zeros(len(points))
    diff = rel - t[:, None] * d
    return np.einsum("ij,ij->i", diff, diff)


def self_collision_pairs(
    links: tuple[str, ...], allowed: tuple[tuple[str, str], ...]
) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i < j) of capsules to test: on different links and not an allowed
    (unordered) link pair. Two shapes on one link are rigidly attached and never tested."""
    allowed_set = {frozenset(p) for p in allowed}
    pi, pj = [], []
    for i in range(len(links)):
        for j in range(i + 1, len(links)):
            if links[i] != links[j] and frozenset((links[i], links[j])) not in allowed_set:
                pi.append(i)
                pj.append(j)
    return np.array(pi, dtype=np.intp), np.array(pj, dtype=np.intp)


def capsule_pair_clearance(
    start: np.ndarray, end: np.ndarray, radius: np.ndarray, pi: np.ndarray, pj: np.ndarray
) -> np.ndarray:
    """Surface-to-surface clearance (B, P) of capsule pairs; negative means overlap."""
    dist = segment_distance(start[:, pi], end[:, pi], start[:, pj], end[:, pj])
    return dist - radius[pi] - radius[pj]


@dataclass(frozen=True)
class VoxelHit:
    capsule: int
    cell: tuple[int, int, int]
    # capsules_vs_grid: dist(segment, cell centre) - radius - half diagonal;
    # capsules_vs_cells: dist(segment, cell cube) - radius
    clearance_m: float


def _centre_index_bounds(start: np.ndarray, end: np.ndarray, reach: np.ndarray,
                         origin: np.ndarray, resolution: float,
                         shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Per capsule, the index range [lo, hi) of the grid cells whose centres lie in its
    segment's AABB grown by ``reach``. Cell centre i sits at origin + (i + 0.5)·res."""
    inv = 1.0 / resolution
    lo_f = (np.minimum(start, end) - reach[:, None] - origin) * inv - 0.5
    hi_f = (np.maximum(start, end) + reach[:, None] - origin) * inv - 0.5
    lo = np.maximum(np.ceil(lo_f), 0).astype(np.intp)
    hi = np.minimum(np.floor(hi_f), np.asarray(shape) - 1).astype(np.intp) + 1
    return lo, hi


def capsules_vs_grid(
    start: np.ndarray,
    end: np.ndarray,
    radius: np.ndarray,
    occupancy: np.ndarray,
    origin: np.ndarray,
    resolution: float,
    margin: float,
) -> VoxelHit | None:
    """Closest occupied cell among those within reach of any capsule, or None.

    ``start``/``end`` (G, 3) are capsule segments in the grid's frame. A cell counts as
    touching when dist(segment, cell centre) < radius + margin + half diagonal (√3/2·res):
    the half diagonal covers every point of the cube, so the test is conservative. Only
    the cells whose centres lie in the capsule's inflated AABB are visited (a slice of the
    occupancy array, then the occupied ones among them). The returned hit is the cell with
    the least clearance among the touching ones, so ``clearance_m < margin`` holds iff
    a hit is returned."""
    half_diag = 0.5 * np.sqrt(3.0) * resolution
    reach = radius + margin + half_diag
    lo, hi = _centre_index_bounds(start, end, reach, origin, resolution, occupancy.shape)
    best: VoxelHit | None = None
    for g in range(len(radius)):
        i0, j0, k0 = lo[g]
        i1, j1, k1 = hi[g]
        if i1 <= i0 or j1 <= j0 or k1 <= k0:
            continue  # AABB outside the grid
        ii, jj, kk = np.nonzero(occupancy[i0:i1, j0:j1, k0:k1])
        if ii.size == 0:
            continue
        # Centres relative to the segment start, built per axis to avoid a stack copy.
        base = origin + (np.array((i0, j0, k0)) + 0.5) * resolution - start[g]
        rel = np.empty((ii.size, 3))
        np.multiply(ii, resolution, out=rel[:, 0])
        np.multiply(jj, resolution, out=rel[:, 1])
        np.multiply(kk, resolution, out=rel[:, 2])
        rel += base
        d = end[g] - start[g]
        dd = float(d @ d)
        if dd > _EPS:
            t = rel @ d
            t *= 1.0 / dd
            np.clip(t, 0.0, 1.0, out=t)
            rel -= t[:, None] * d
        dist_sq = np.einsum("ij,ij->i", rel, rel)
        m = int(np.argmin(dist_sq))
        if dist_sq[m] >= reach[g] * reach[g]:
            continue
        clearance = float(np.sqrt(dist_sq[m]) - radius[g] - half_diag)
        if best is None or clearance < best.clearance_m:
            cell = (int(ii[m] + i0), int(jj[m] + j0), int(kk[m] + k0))
            best = VoxelHit(g, cell, clearance)
    return best


def segment_box_distance_sq(start: np.ndarray, end: np.ndarray, lo: np.ndarray,
                            hi: np.ndarray) -> np.ndarray:
    """Exact squared distance from the segment [start, end] (3,) to each axis-aligned box
    [lo, hi] (N, 3).

    The squared distance to a box along the segment is a piecewise quadratic in the
    segment's parameter, with a break wherever the point crosses one of the box's six
    planes. Between two consecutive breaks each axis is either inside its slab (no term)
    or on one side of it (a square), so the quadratic is minimised in closed form on each
    of the seven intervals and the least of them is the answer."""
    d = end - start
    moving = np.abs(d) > 1e-15
    inv = np.where(moving, 1.0 / np.where(moving, d, 1.0), 0.0)
    crossings = np.concatenate([(lo - start) * inv, (hi - start) * inv], axis=1)
    crossings = np.where(np.tile(moving, 2), crossings, 0.0)
    n = len(lo)
    breaks = np.sort(np.concatenate(
        [np.zeros((n, 1)), np.clip(crossings, 0.0, 1.0), np.ones((n, 1))], axis=1), axis=1)
    a, b = breaks[:, :-1], breaks[:, 1:]  # (N, 7) intervals
    mid = start + 0.5 * (a + b)[..., None] * d  # (N, 7, 3)
    below = mid < lo[:, None, :]
    above = mid > hi[:, None, :]
    plane = np.where(below, lo[:, None, :], hi[:, None, :])
    active = below | above
    off = np.where(active, start - plane, 0.0)  # start minus the plane each active axis meets
    dd = np.where(active, d, 0.0)
    qa = np.einsum("nki,nki->nk", dd, dd)
    qb = 2.0 * np.einsum("nki,nki->nk", dd, off)
    qc = np.einsum("nki,nki->nk", off, off)
    t = np.clip(-qb / np.where(qa > 0.0, 2.0 * qa, 1.0), a, b)
    t = np.where(qa > 0.0, t, a)
    return np.maximum((qa * t + qb) * t + qc, 0.0).min(axis=1)


def capsules_vs_cells(
    start: np.ndarray,
    end: np.ndarray,
    radius: np.ndarray,
    occupancy: np.ndarray,
    origin: np.ndarray,
    resolution: float,
    margin: float,
    heights: np.ndarray | None = None,
) -> VoxelHit | None:
    """As ``capsules_vs_grid``, with the exact distance from each capsule's segment to the
    occupied cell's cube instead of to its centre less the half diagonal: a cell counts as
    touching when some point of its cube lies within radius + margin of the segment.
    With ``heights`` (the occupancy's shape, perception/cell_tops.PointTops.cell_heights),
    a cell is the box from its floor up to its height instead of its whole cube.

    Never less than ``capsules_vs_grid``'s clearance (the cube, and any box lowered
    inside it, lies inside the sphere of its half diagonal), more by up to
    (1 − 1/√3)·√3/2·res (1.8 cm at 5 cm) where the segment faces a whole cube's side.
    The safety kernel keeps the conservative rule; this is the rule of a planner the
    kernel does not check against voxels (the grab with the voxel check off), which runs
    it compiled (task/voxel_clearance.cells_clearance, tested equal to this one)."""
    half_diag = 0.5 * np.sqrt(3.0) * resolution
    reach = radius + margin + half_diag
    lo_i, hi_i = _centre_index_bounds(start, end, reach, origin, resolution, occupancy.shape)
    best: VoxelHit | None = None
    for g in range(len(radius)):
        i0, j0, k0 = lo_i[g]
        i1, j1, k1 = hi_i[g]
        if i1 <= i0 or j1 <= j0 or k1 <= k0:
            continue
        cells = np.argwhere(occupancy[i0:i1, j0:j1, k0:k1]) + np.array([i0, j0, k0])
        if cells.size == 0:
            continue
        centres = origin + (cells + 0.5) * resolution
        # Only the cells the bounding-sphere rule touches can touch with their cubes.
        near = point_segment_distance_sq(centres, start[g], end[g]) < reach[g] * reach[g]
        if not near.any():
            continue
        cells, lo = cells[near], origin + cells[near] * resolution
        hi = lo + resolution
        if heights is not None:
            hi[:, 2] = lo[:, 2] + heights[cells[:, 0], cells[:, 1], cells[:, 2]]
        dist_sq = segment_box_distance_sq(start[g], end[g], lo, hi)
        m = int(np.argmin(dist_sq))
        clearance = float(np.sqrt(dist_sq[m]) - radius[g])
        if clearance < margin and (best is None or clearance < best.clearance_m):
            best = VoxelHit(g, (int(cells[m][0]), int(cells[m][1]), int(cells[m][2])),
                            clearance)
    return best


def exclude_object_cells(
    occupancy: np.ndarray,
    origin: np.ndarray,
    resolution: float,
    map_from_grid: np.ndarray,
    centre_map: np.ndarray,
    extent_map: np.ndarray,
    pad_cells: int = 1,
) -> np.ndarray:
    """A copy of ``occupancy`` with the cells of one object cleared: those whose centre,
    in the map frame, lies inside the object's axis-aligned box (``centre_map`` ±
    ``extent_map``/2) grown by ``pad_cells`` voxels on every side. Every other cell is
    kept exactly; the input is never modified.

    The grasp exclusion (HZ-012) is this function and nothing else: the kernel calls it
    with the box of the world_state track the controller declared, and tests only the
    hand's capsules against the result."""
    out = occupancy.copy()
    half = np.asarray(extent_map, dtype=float) / 2 + pad_cells * resolution
    lo_m = np.asarray(centre_map, dtype=float) - half
    hi_m = np.asarray(centre_map, dtype=float) + half
    if not (np.all(np.isfinite(lo_m)) and np.all(np.isfinite(hi_m))
            and np.all(np.isfinite(map_from_grid))):
        return out  # a box (or a placement) that is not finite excludes nothing
    # The box's corners in the grid frame bound the cells to visit.
    grid_from_map = np.linalg.inv(map_from_grid)
    corners = np.array([[x, y, z] for x in (lo_m[0], hi_m[0]) for y in (lo_m[1], hi_m[1])
                        for z in (lo_m[2], hi_m[2])])
    cg = corners @ grid_from_map[:3, :3].T + grid_from_map[:3, 3]
    shape = np.asarray(occupancy.shape)
    i0 = np.clip(np.floor((cg.min(axis=0) - origin) / resolution - 0.5).astype(int), 0, shape)
    i1 = np.clip(np.ceil((cg.max(axis=0) - origin) / resolution + 0.5).astype(int) + 1, 0, shape)
    if np.any(i1 <= i0):
        return out
    sub = occupancy[i0[0]:i1[0], i0[1]:i1[1], i0[2]:i1[2]]
    ii = np.argwhere(sub > 0)
    if ii.size == 0:
        return out
    centres = origin + (ii + i0 + 0.5) * resolution
    cm = centres @ map_from_grid[:3, :3].T + map_from_grid[:3, 3]
    inside = np.all((cm >= lo_m) & (cm <= hi_m), axis=1)
    hit = ii[inside] + i0
    out[hit[:, 0], hit[:, 1], hit[:, 2]] = 0
    return out
