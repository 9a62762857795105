"""Object lift: 2-D detection boxes + occupied world voxels -> 3-D object centres.

Pure and vectorised; no bus, no TF buffer, no MuJoCo. One call lifts every box of one
camera at one stamp, so the voxels are projected ONCE and shared by all boxes.

Pipeline (see docs/perception.md for the reasoning and the numbers):

1. Project and cull in one mask. Voxel centres (base frame) go to the optical frame
   with T_cam_from_base (float32); one mask drops voxels behind the camera
   (z <= near) and voxels whose bounding sphere misses the frustum of the rectangle
   around all boxes, and one gather keeps the rest. Plain (n, 3) input is read once,
   chunk by chunk, and only the voxels in front of the camera are gathered.
2. Cull. Only voxels whose projected footprint touches some box can matter for any box,
   as a visible surface or as an occluder; a summed-area table of the union of boxes
   answers that with four gathers per voxel.
3. Z-buffer. A voxel is a cube that covers several pixels at close range, so each
   surviving voxel is splatted over its whole projected footprint into a coarse depth
   buffer (``block_px`` pixels per cell). Splatting the footprint rather than the
   centre pixel is what stops a counter or wall from showing through the gaps between
   an object's voxels. A footprint rectangle is the union of four (possibly
   overlapping) power-of-two rectangles, so the splat is four ``np.minimum.at`` writes
   per voxel into a pyramid of power-of-two levels, which is then pushed down to the
   cell level (min is idempotent, so overlaps are harmless): the exact per-cell minimum
   without enumerating (voxel, cell) pairs (see _zbuffer).
4. Visibility. A voxel is visible when, in at least one cell of its footprint, it lies
   within ``visibility_tol_voxels`` voxels of the nearest depth there, i.e. when the
   MAX of the buffer over its footprint is at least its depth minus the tolerance: a
   2-D sparse table of the buffer answers that with the same four gathers.
5. Per box. The object's front depth is a low quantile of the z-buffer over the inner
   part of the box (the corners of a box show the counter or wall around the object).
   The object's size across the ray is the box's smaller metric side at that depth
   (corrected for the ray's off-axis angle): upright objects are about as deep as they
   are wide. The object's voxels are the visible voxels touching the inner 60 % of the
   box whose depth lies in [front - tol, front + size + tol]. Background behind the
   object is outside that band, hidden surfaces are not visible, and the counter the
   object stands on shows around its outline (near the box's edges), so none of them
   pulls the estimate back.
6. Centre. Voxels only show the object's front half, so their mean depth is biased
   towards the camera. The centre lies ``front_bias_gain * size / 2`` further along the
   ray. The gain 0.6 sits between the centroid of a sphere's visible cap (r/2 in front
   of its centre, gain 0.5) and of an upright cylinder's front half (2r/pi, gain 0.64).
   Laterally the 2-D box is far more precise than 5 cm voxels, so the centre is placed
   on the ray through the box centre at that depth.
7. Extent: a camera-aligned block as wide and high as the box at the centre depth and
   ``size`` deep, as its map-axis-aligned bounds (the box outlines the object to a
   pixel, the voxels only to 5 cm).

Input: ``centers_base`` is any (n, 3) float array (read once per call in chunks that
are cast to float32 in a reused buffer; only the voxels in front of the camera are
kept) or, the fast path, a ``VoxelSet``: the same centres grouped into blocks of 8³ cells, made once
per grid (``voxel_set_from_grid``, a reshape, no sort). A lift then tests each block's
bounding sphere against the near plane and the boxes' frustum first, so voxels behind
the camera or out of view are never touched one by one. world_state keeps one VoxelSet
per VoxelGrid. Both inputs give bit-identical float32 optical coordinates, hence the
same lifts.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from openral_cfg.geometry import Pinhole, invert_transform

# Rows per chunk of the plain-input depth pass: the float64 chunk (768 kB) and its
# float32 copy stay in a core's 2 MB L2 cache while they are read several times.
_CHUNK = 32768
# Up to this many voxels the optical rows and frustum planes are computed as whole
# (3, k) / (2, 2, k) arrays (fewer numpy calls); beyond it row by row into reused
# buffers, whose smaller working set measured faster than the saved calls (a plain
# input's ~53,000 survivors: (3, k) temporaries of 1.9 MB against a 1 MB L2 per core).
_WIDE = 1 << 15


@dataclass(frozen=True)
class BoxQuery:
    """One detection box in pixels of an image of ``image_size`` = (width, height),
    [x0, y0, x1, y1) with x1/y1 exclusive (the detector's convention)."""

    label: str
    bbox_xyxy: tuple[float, float, float, float]
    image_size: tuple[int, int]


@dataclass(frozen=True)
class LiftResult:
    label: str
    center_map: np.ndarray  # (3,) float64
    extent: np.ndarray  # (3,) map-axis-aligned size, metres
    n_voxels: int
    front_depth_m: float


@dataclass(frozen=True)
class LiftSkip:
    label: str
    reason: Literal["too_few_voxels"]
    detail: str


@dataclass(frozen=True)
class LiftConfig:
    block_px: int = 4  # z-buffer cell size: a 5 cm voxel at 2 m still spans ~1.3 cells
    near_m: float = 0.05  # voxels closer than this are treated as behind the camera
    max_footprint_cells: int = 24  # cap per axis: only voxels < ~0.2 m away hit it
    visibility_tol_voxels: float = 1.0
    inner_fraction: float = 0.5  # the inner part of a box used for the front depth
    member_fraction: float = 0.6  # the part of a box member voxels must touch (step 5)
    front_quantile: float = 0.1
    front_bias_gain: float = 0.6  # see step 6 of the module doc
    min_voxels: int = 2


@dataclass(frozen=True)
class _Projected:
    """Culled voxels in camera terms; every array has one entry per kept voxel."""

    index: np.ndarray  # (k,) index into the caller's voxels (VoxelSet: into its rows)
    depth: np.ndarray  # (k,) float32 optical z of the centre
    cell_x0: np.ndarray  # (k,) intp footprint in z-buffer cells, inclusive
    cell_x1: np.ndarray
    cell_y0: np.ndarray
    cell_y1: np.ndarray


@dataclass(frozen=True)
class VoxelSet:
    """Occupied voxel centres grouped into cubic blocks of ``block_cells``³ cells, made
    once per grid (world_state does, per VoxelGrid) and shared by every lift until the
    next grid. A lift first tests each block's bounding sphere against the near plane
    and the boxes' frustum (one sphere per block, ~4,000 for the bench's 262,144
    voxels), so voxels behind the camera or outside the view are never touched one by
    one."""

    rows: np.ndarray  # (3, n) float32 centres, block by block
    starts: np.ndarray  # (b + 1,) int64: block i holds rows[:, starts[i]:starts[i + 1]]
    block_centres: np.ndarray  # (3, b) float32
    block_radius: float  # bounding sphere of a block's voxel cubes

    @property
    def size(self) -> int:
        return int(self.rows.shape[1])

    def candidates(self, t_cam_from_base: np.ndarray, camera: Pinhole,
                   boxes_px: np.ndarray, near: float) -> np.ndarray:
        """Indices (into rows) of the voxels of every block that may be in view."""
        if self.starts.size <= 1:
            return np.zeros(0, dtype=np.int64)
        r = t_cam_from_base[:3, :3].astype(np.float32)
        t = t_cam_from_base[:3, 3].astype(np.float32)
        # Elementwise, not r @ centres: a big map's block count would reach OpenBLAS's
        # threading threshold (see _plain_rows for why that hurts here).
        cam = _optical(self.block_centres, r, t)
        ahead = cam[2] > np.float32(near - self.block_radius)
        keep = np.flatnonzero(ahead & _frustum_mask(cam, self.block_radius, camera, boxes_px))
        lo, hi = self.starts[keep], self.starts[keep + 1]
        lengths = hi - lo
        # Concatenated aranges lo..hi of the kept blocks, without a Python loop.
        offsets = np.repeat(lo - np.cumsum(lengths) + lengths, lengths)
        return offsets + np.arange(int(lengths.sum()), dtype=np.int64)


def _voxel_set(centres: np.ndarray, block_ids: np.ndarray, n_blocks: int,
               block_centres: np.ndarray, block_edge: float, resolution: float) -> VoxelSet:
    counts = np.bincount(block_ids, minlength=n_blocks)
    starts = np.zeros(n_blocks + 1, dtype=np.int64)
    np.cumsum(counts, out=starts[1:])
    used = np.flatnonzero(counts)  # drop empty blocks: their spheres would only cost
    starts = np.append(starts[used], starts[-1])
    radius = 0.5 * math.sqrt(3.0) * (block_edge + resolution)
    return VoxelSet(np.ascontiguousarray(centres.T, dtype=np.float32), starts,
                    np.ascontiguousarray(block_centres[used].T, dtype=np.float32), radius)


def voxel_set_from_grid(occupancy: np.ndarray, origin: np.ndarray, resolution: float,
                        block_cells: int = 8) -> VoxelSet:
    """From a dense (nx, ny, nz) grid, block-ordered by a reshape (no sort): pad to
    whole blocks, view as (bx, b, by, b, bz, b), move the block axes first, np.nonzero."""
    b = block_cells
    n = np.array(occupancy.shape)
    nb = -(-n // b)
    padded = np.zeros(tuple(nb * b), dtype=bool)
    padded[: n[0], : n[1], : n[2]] = occupancy > 0
    blocks = padded.reshape(nb[0], b, nb[1], b, nb[2], b).transpose(0, 2, 4, 1, 3, 5)
    bi, bj, bk, i, j, k = np.nonzero(blocks)
    ijk = np.stack([bi * b + i, bj * b + j, bk * b + k], axis=1)
    centres = (ijk + 0.5) * resolution + np.asarray(origin, dtype=np.float64)
    ids = (bi * nb[1] + bj) * nb[2] + bk
    grid = np.stack(np.meshgrid(np.arange(nb[0]), np.arange(nb[1]), np.arange(nb[2]),
                                indexing="ij"), -1).reshape(-1, 3)
    block_centres = (grid + 0.5) * b * resolution + np.asarray(origin, dtype=np.float64)
    return _voxel_set(centres, ids, int(nb.prod()), block_centres, b * resolution, resolution)


def voxel_set_from_points(centres: np.ndarray, resolution: float, block_cells: int = 8
                          ) -> VoxelSet:
    """From arbitrary (n, 3) centres (one sort by block key)."""
    c = np.asarray(centres, dtype=np.float64).reshape(-1, 3)
    if c.shape[0] == 0:
        return VoxelSet(np.zeros((3, 0), np.float32), np.zeros(1, np.int64),
                        np.zeros((3, 0), np.float32), 0.0)
    edge = block_cells * resolution
    key = np.floor(c / edge).astype(np.int64) + (1 << 20)
    packed = (key[:, 0] << 42) | (key[:, 1] << 21) | key[:, 2]  # 1-D keys: a fast unique
    uniq, inverse = np.unique(packed, return_inverse=True)
    order = np.argsort(inverse, kind="stable")
    n_blocks = int(uniq.size)
    mask = (1 << 21) - 1
    cube = np.stack([uniq >> 42, (uniq >> 21) & mask, uniq & mask], axis=1) - (1 << 20)
    block_centres = (cube + 0.5) * edge
    return _voxel_set(c[order], inverse[order], n_blocks, block_centres, edge, resolution)


def scale_box(box: BoxQuery, camera: Pinhole) -> np.ndarray:
    """The box in the lift camera's pixels; a detector that ran on a resized image
    reports boxes in that image's pixels."""
    sx = camera.width / float(box.image_size[0])
    sy = camera.height / float(box.image_size[1])
    x0, y0, x1, y1 = box.bbox_xyxy
    return np.array([x0 * sx, y0 * sy, x1 * sx, y1 * sy], dtype=np.float64)


def _scale_boxes(boxes: Sequence[BoxQuery], camera: Pinhole) -> np.ndarray:
    """(m, 4) scale_box of every box, as two small arrays instead of m tiny ones."""
    xyxy = np.array([b.bbox_xyxy for b in boxes], dtype=np.float64)
    size = np.array([b.image_size for b in boxes], dtype=np.float64)
    scale = np.array([camera.width, camera.height], dtype=np.float64) / size
    # (m, 2, 2) corners times (m, 1, 2) scales: the same products as np.tile, one call.
    return (xyxy.reshape(-1, 2, 2) * scale[:, None, :]).reshape(-1, 4)


def _plain_rows(centers_base: np.ndarray, t_cam_from_base: np.ndarray, near: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the (n, 3) voxels in front of the camera and their (3, k) float32
    base-frame rows, the layout a VoxelSet stores (same values, so both inputs give
    identical lifts).

    In chunks of _CHUNK rows: each is cast into one reused (3, chunk) float32 buffer
    (a transposing copy that stays in the L2 cache), its depth row computed there, and
    only the voxels in front gathered; in a large map most voxels are behind any one
    camera. No BLAS: (n, 3) @ (3,) runs multi-threaded in OpenBLAS and stalls for
    milliseconds whenever the other core of this 2-core machine is busy; and no
    full-length temporaries."""
    r = t_cam_from_base[:3, :3].astype(np.float32)
    t = t_cam_from_base[:3, 3].astype(np.float32)
    n = centers_base.shape[0]
    width = min(n, _CHUNK)
    buf = np.empty((3, width), dtype=np.float32)
    depth = np.empty(width, dtype=np.float32)
    tmp = np.empty(width, dtype=np.float32)
    ahead_mask = np.empty(width, dtype=bool)
    # fl(s + t_z) > near exactly when s > s_star (rounding is monotone), so the last
    # add of _optical's depth row is folded into the threshold: one pass fewer.
    s_star = _sum_threshold(t[2], np.float32(near))
    found: list[np.ndarray] = []
    rows: list[np.ndarray] = []
    for start in range(0, n, _CHUNK):  # n / 32768 chunks, not voxels
        stop = min(start + _CHUNK, n)
        m = stop - start
        chunk, z, scratch, mask = buf[:, :m], depth[:m], tmp[:m], ahead_mask[:m]
        chunk[...] = centers_base[start:stop].T  # cast and transpose in one copy
        # _optical's order of operations, row by row: a (3, chunk) product would be one
        # more L2-sized buffer and measured no faster.
        np.multiply(chunk[0], r[2, 0], out=z)
        np.multiply(chunk[1], r[2, 1], out=scratch)
        z += scratch
        np.multiply(chunk[2], r[2, 2], out=scratch)
        z += scratch  # z + t[2] is the optical depth
        np.greater(z, s_star, out=mask)
        ahead = np.nonzero(mask)[0]  # np.flatnonzero adds a ravel and a call per chunk
        rows.append(np.take(chunk, ahead, axis=1))
        ahead += start
        found.append(ahead)
    return np.concatenate(found), np.concatenate(rows, axis=1)


def _sum_threshold(t: np.float32, near: np.float32) -> np.float32:
    """The largest float32 s with fl32(s + t) <= near: for every float32 s (inf and NaN
    included), s > result exactly when fl32(s + t) > near."""
    with np.errstate(over="ignore", invalid="ignore"):
        s = near - t
        while s + t > near:
            s = np.nextafter(s, -np.inf, dtype=np.float32)
        while np.nextafter(s, np.inf, dtype=np.float32) + t <= near:
            s = np.nextafter(s, np.inf, dtype=np.float32)
    return np.float32(s)


def _optical(rows: np.ndarray, r: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(3, k) R @ rows + t in float32, in one fixed order of operations, row i =
    ((r[i,0]·x + r[i,1]·y) + r[i,2]·z) + t[i], so a voxel gets the same coordinates
    whichever input layout and subset it came in; (3, k) operations, not 18 row ones."""
    if rows.shape[1] > _WIDE:
        out = np.empty(rows.shape, dtype=np.float32)
        tmp = np.empty(rows.shape[1], dtype=np.float32)
        for i in range(3):
            np.multiply(rows[0], r[i, 0], out=out[i])
            np.multiply(rows[1], r[i, 1], out=tmp)
            out[i] += tmp
            np.multiply(rows[2], r[i, 2], out=tmp)
            out[i] += tmp
            out[i] += t[i]
        return out
    out = rows[0] * r[:, 0, None]
    wide_tmp = rows[1] * r[:, 1, None]
    out += wide_tmp
    np.multiply(rows[2], r[:, 2, None], out=wide_tmp)
    out += wide_tmp
    out += t[:, None]
    return out


def _frustum_mask(cam: np.ndarray, radius: float, camera: Pinhole,
                  boxes_px: np.ndarray, keep: np.ndarray | None = None) -> np.ndarray:
    """Which spheres of ``radius`` (voxels, or blocks of them) reach the frustum of the
    rectangle around all boxes: four planes through the optical centre, evaluated as a
    few (2, 2, k) operations (same float32 operations per plane as one at a time), and-ed
    into ``keep`` when given."""
    z = cam[2]
    rad = np.float32(radius)
    lo_x, lo_y = boxes_px[:, :2].min(axis=0).tolist()
    hi_x, hi_y = boxes_px[:, 2:].max(axis=0).tolist()
    # Plane row = a·z, for [[x low, x high], [y low, y high]]; signed distance
    # (row - a·z)/hypot(1, a), inward positive: on the low side row - a·z >= -r·hypot,
    # on the high side <= +r·hypot.
    slopes = [[(lo_x - camera.cx) / camera.fx, (hi_x - camera.cx) / camera.fx],
              [(lo_y - camera.cy) / camera.fy, (hi_y - camera.cy) / camera.fy]]
    a = np.array(slopes, dtype=np.float32)
    bound = np.array([[rad * np.float32(math.hypot(1.0, s)) for s in row] for row in slopes],
                     dtype=np.float32)
    if z.size > _WIDE:  # plane by plane, reused (k,) buffers
        first = keep is None  # then the first plane's test is written into keep itself
        keep = np.empty(z.shape, dtype=bool) if keep is None else keep
        dist1 = np.empty_like(z)
        inside1 = np.empty(z.shape, dtype=bool)
        for i in range(2):
            for j in range(2):
                np.multiply(z, a[i, j], out=dist1)
                np.subtract(cam[i], dist1, out=dist1)
                target = keep if first else inside1
                if j == 0:
                    np.greater_equal(dist1, -bound[i, j], out=target)
                else:
                    np.less_equal(dist1, bound[i, j], out=target)
                if not first:
                    keep &= inside1
                first = False
        return keep
    dist = np.multiply(z, a[:, :, None])  # (2, 2, k) fl(a·z)
    np.subtract(cam[:2, None, :], dist, out=dist)
    inside = np.empty(dist.shape, dtype=bool)
    np.greater_equal(dist[:, 0], -bound[:, 0, None], out=inside[:, 0])
    np.less_equal(dist[:, 1], bound[:, 1, None], out=inside[:, 1])
    planes = np.logical_and.reduce(inside.reshape(4, -1), axis=0)
    if keep is None:
        return planes
    keep &= planes
    return keep


def _project(
    centers_base: np.ndarray | VoxelSet,
    resolution: float,
    camera: Pinhole,
    t_cam_from_base: np.ndarray,
    boxes_px: np.ndarray,
    cfg: LiftConfig,
) -> _Projected:
    near = max(cfg.near_m, 0.5 * resolution)
    r = t_cam_from_base[:3, :3].astype(np.float32)
    t = t_cam_from_base[:3, 3].astype(np.float32)
    if isinstance(centers_base, VoxelSet):
        idx = centers_base.candidates(t_cam_from_base, camera, boxes_px, near)
        rows = np.take(centers_base.rows, idx, axis=1)  # ~5x faster than rows[:, idx]
    else:
        idx, rows = _plain_rows(centers_base, t_cam_from_base, near)
    cam = _optical(rows, r, t)
    # The plain input's depth pass kept only z > near, with the very same float32
    # operations (so the same z): only a VoxelSet's candidates need the near test.
    ahead = cam[2] > np.float32(near) if isinstance(centers_base, VoxelSet) else None
    # Depth and frustum in one mask, then ONE gather of what survives both.
    sel = np.nonzero(_frustum_mask(cam, 0.5 * math.sqrt(3.0) * resolution, camera,
                                   boxes_px, ahead))[0]
    idx = np.take(idx, sel)
    x, y, z = (np.take(row, sel) for row in cam)
    inv_z = np.float32(1.0) / z
    # u = fx·x/z + cx and v likewise, in place on the fresh gathers (same rounding as
    # fx * x * inv_z + cx evaluated left to right).
    u = np.multiply(x, np.float32(camera.fx), out=x)
    u *= inv_z
    u += np.float32(camera.cx)
    v = np.multiply(y, np.float32(camera.fy), out=y)
    v *= inv_z
    v += np.float32(camera.cy)
    # Half-size of the cube's image, measured at its front face so it never under-covers.
    half = np.float32(0.5 * resolution) / np.maximum(z - np.float32(0.5 * resolution),
                                                     np.float32(cfg.near_m))
    hu = half * np.float32(camera.fx)
    hv = half * np.float32(camera.fy)
    ncx = -(-camera.width // cfg.block_px)
    ncy = -(-camera.height // cfg.block_px)
    # Footprint edges in cells, [x0, x1, y0, y1] = floor((u -+ hu) / b), floor((v -+ hv)
    # / b), kept as whole float32 numbers until the final gather (a floored float is an
    # exact integer, so the image test and the clip give what they give on the ints):
    # one divide and one floor over all four rows, and an integer cast only for the
    # summed-area table's indices and for the voxels that survive.
    cells = np.empty((4, z.size), dtype=np.float32)
    np.subtract(u, hu, out=cells[0])
    np.add(u, hu, out=cells[1])  # u - (-hu): negation is exact, so the same rounding
    np.subtract(v, hv, out=cells[2])
    np.add(v, hv, out=cells[3])
    cells /= np.float32(cfg.block_px)
    np.floor(cells, out=cells)
    in_image = cells[1] >= 0
    in_image &= cells[0] < ncx
    in_image &= cells[3] >= 0
    in_image &= cells[2] < ncy
    np.clip(cells[:2], 0, ncx - 1, out=cells[:2])
    np.clip(cells[2:], 0, ncy - 1, out=cells[2:])
    in_image &= _touches_boxes(cells, boxes_px, cfg.block_px, ncx, ncy)
    k = np.nonzero(in_image)[0]
    kept = np.take(cells, k, axis=1).astype(np.intp)  # intp: every later use is an index
    return _Projected(np.take(idx, k), np.take(z, k), kept[0], kept[1], kept[2], kept[3])


def _box_cells_all(rects: np.ndarray, block: int, ncx: int, ncy: int) -> np.ndarray:
    """(m, 4) int64 [x0, y0, x1, y1]: the inclusive cell range each exclusive pixel
    rectangle covers, clipped to the buffer (at least one cell), all rectangles at once."""
    lo = np.floor(rects[:, :2] / block).astype(np.int64)
    hi = np.ceil(rects[:, 2:] / block).astype(np.int64) - 1
    top = np.array([ncx - 1, ncy - 1])
    lo = np.minimum(np.maximum(lo, 0), top)
    hi = np.minimum(np.maximum(hi, lo), top)
    return np.concatenate([lo, hi], axis=1)


def _touches_boxes(cells: np.ndarray, boxes_px: np.ndarray, block: int, ncx: int,
                   ncy: int) -> np.ndarray:
    """Does each footprint rectangle (rows of ``cells``: clipped float32 [x0, x1, y0, y1]
    in cells, inclusive) overlap the union of boxes? Summed-area table, its four
    corners' flat indices built in floats (exact integers below 2^24 in float32, else
    float64) and cast once, then one gather."""
    mask = np.zeros((ncy, ncx), dtype=np.int32)
    for x0, y0, x1, y1 in _box_cells_all(boxes_px, block, ncx, ncy).tolist():
        mask[y0 : y1 + 1, x0 : x1 + 1] = 1  # one slice per box (M boxes), not per voxel
    sat = np.zeros((ncy + 1, ncx + 1), dtype=np.int32)
    sat[1:, 1:] = mask.cumsum(0).cumsum(1)
    exact = np.float32 if (ncx + 1) * (ncy + 1) < 1 << 24 else np.float64
    stride = exact(ncx + 1)
    top = np.multiply(cells[2], stride, dtype=exact)
    bottom = np.multiply(cells[3], stride, dtype=exact)
    bottom += stride
    right = np.add(cells[1], exact(1), dtype=exact)
    corners = np.empty((4, cells.shape[1]), dtype=exact)
    np.add(bottom, right, out=corners[0])
    np.add(top, right, out=corners[1])
    np.add(bottom, cells[0], out=corners[2], dtype=exact)
    np.add(top, cells[0], out=corners[3], dtype=exact)
    # Flat indices and np.take: 1-D gathers are several times faster than sat[i, j].
    v = np.take(sat.ravel(), corners.astype(np.intp))
    total = v[0] - v[1]
    total -= v[2]
    total += v[3]
    return total > 0


def _zbuffer(p: _Projected, ncx: int, ncy: int, cfg: LiftConfig, tol: float
             ) -> tuple[np.ndarray, np.ndarray]:
    """Coarse z-buffer over the voxels' footprints, and which voxels are visible.

    A footprint of w x h cells (each capped at ``max_footprint_cells``) is covered by the
    four 2^kx x 2^ky rectangles at its corners, kx = floor(log2 w), ky = floor(log2 h).
    Splat: ``np.minimum.at`` writes each voxel's depth at its four corner anchors in a
    pyramid S[kx, ky] (S[kx, ky][y, x] = the min over depths covering the 2^kx x 2^ky
    rectangle anchored there), then each level is pushed into the two half-size
    rectangles it consists of, down to S[0, 0], the per-cell minimum. Four writes per
    voxel instead of one per footprint cell, and no per-voxel enumeration of cells.

    Visibility: a voxel is visible if ANY cell of its footprint holds a minimum within
    ``tol`` of its depth, i.e. if depth <= max(footprint) + tol (rounding is monotone,
    so this is the per-cell test exactly). The max over the footprint is the max of a
    2-D sparse table of the buffer at the same four anchors."""
    k = p.depth.size
    if k == 0:
        return np.full((ncy, ncx), np.inf, dtype=np.float32), np.zeros(0, dtype=bool)
    cap = cfg.max_footprint_cells
    w = np.minimum(p.cell_x1 - p.cell_x0 + 1, cap)
    h = np.minimum(p.cell_y1 - p.cell_y0 + 1, cap)
    # frexp gives w = m·2^e with m in [0.5, 1): floor(log2 w) = e - 1, exact for ints.
    kx = np.frexp(w)[1] - 1
    ky = np.frexp(h)[1] - 1
    nkx, nky = int(kx.max()) + 1, int(ky.max()) + 1
    plane = ncy * ncx
    corner = (kx * nky + ky) * plane + p.cell_y0 * ncx + p.cell_x0
    dx = w - np.left_shift(1, kx)  # offset of the far anchors (0 for a power of two)
    dy = (h - np.left_shift(1, ky)) * ncx
    anchors = np.concatenate([corner, corner + dx, corner + dy, corner + dx + dy])
    levels = np.full((nkx, nky, ncy, ncx), np.inf, dtype=np.float32)
    np.minimum.at(levels.reshape(-1), anchors, np.tile(p.depth, 4))
    for lx in range(nkx - 1, 0, -1):  # log2(footprint) levels, not voxels
        s = 1 << (lx - 1)
        np.minimum(levels[lx - 1], levels[lx], out=levels[lx - 1])
        np.minimum(levels[lx - 1, :, :, s:], levels[lx, :, :, :-s],
                   out=levels[lx - 1, :, :, s:])
    column = levels[0]
    for ly in range(nky - 1, 0, -1):
        s = 1 << (ly - 1)
        np.minimum(column[ly - 1], column[ly], out=column[ly - 1])
        np.minimum(column[ly - 1, s:], column[ly, :-s], out=column[ly - 1, s:])
    zbuf = column[0].copy()
    # Sparse table of maxima, same layout: M[kx, ky][y, x] = max over the rectangle.
    # Entries whose rectangle leaves the buffer are never read (anchors stay inside).
    table = np.full((nkx, nky, ncy, ncx), -np.inf, dtype=np.float32)
    table[0, 0] = zbuf
    for lx in range(1, nkx):
        s = 1 << (lx - 1)
        np.maximum(table[lx - 1, 0, :, :-s], table[lx - 1, 0, :, s:],
                   out=table[lx, 0, :, :-s])
    for ly in range(1, nky):
        s = 1 << (ly - 1)
        np.maximum(table[:, ly - 1, :-s], table[:, ly - 1, s:], out=table[:, ly, :-s])
    best = np.take(table.reshape(-1), anchors).reshape(4, k).max(axis=0)
    best += np.float32(tol)
    return zbuf, p.depth <= best


def lift_boxes(
    centers_base: np.ndarray | VoxelSet,
    resolution: float,
    camera: Pinhole,
    t_cam_from_base: np.ndarray,
    t_map_from_base: np.ndarray,
    boxes: Sequence[BoxQuery],
    cfg: LiftConfig | None = None,
) -> list[LiftResult | LiftSkip]:
    """Lift every box of one camera at one stamp; one result or skip per box, in order.

    ``centers_base``: (n, 3) occupied voxel centres in the base frame, or a VoxelSet of
    them (made once per grid; the fast path); ``resolution``: the voxel edge. The
    transforms must be the ones at the detection's stamp."""
    cfg = cfg or LiftConfig()
    if not boxes:
        return []
    boxes_px = _scale_boxes(boxes, camera)
    centers = centers_base if isinstance(centers_base, VoxelSet) else \
        np.asarray(centers_base).reshape(-1, 3)
    if (centers.size if isinstance(centers, VoxelSet) else centers.shape[0]) == 0:
        return [LiftSkip(b.label, "too_few_voxels", "no occupied voxels") for b in boxes]
    p = _project(centers, resolution, camera, t_cam_from_base, boxes_px, cfg)
    ncx = -(-camera.width // cfg.block_px)
    ncy = -(-camera.height // cfg.block_px)
    tol = cfg.visibility_tol_voxels * resolution
    zbuf, visible = _zbuffer(p, ncx, ncy, cfg, tol)
    vis = np.flatnonzero(visible)
    t_map_from_cam = t_map_from_base @ invert_transform(t_cam_from_base)
    fronts = _front_depths(boxes_px, zbuf, cfg)
    return _lift_all(boxes, boxes_px, fronts, p, vis, camera, resolution, t_map_from_cam,
                     cfg, tol, zbuf.shape)


def _front_depths(boxes_px: np.ndarray, zbuf: np.ndarray, cfg: LiftConfig) -> np.ndarray:
    """Per box, a low quantile of the z-buffer over the inner part of the box (its
    corners show the surroundings, not the object); the whole box if the inner part is
    empty; NaN if nothing is visible in the box at all.

    All inner rectangles at once: their cells gathered into one (m, cells) array padded
    with inf, sorted per row (inf sorts last, so the first ``count`` entries of a row
    are its finite cells and the quantile is a plain index). The rare box whose inner
    part is empty falls back to its whole box, one at a time."""
    ncy, ncx = zbuf.shape
    centre = (boxes_px[:, :2] + boxes_px[:, 2:]) / 2.0
    size = boxes_px[:, 2:] - boxes_px[:, :2]  # (m, 2) [x1 - x0, y1 - y0]
    half = np.maximum(size * cfg.inner_fraction / 2.0, cfg.block_px / 2.0)
    inner = np.concatenate([centre - half, centre + half], axis=1)
    fronts = _low_quantiles(_box_cells_all(inner, cfg.block_px, ncx, ncy), zbuf, cfg)
    for i in np.flatnonzero(np.isnan(fronts)):  # only boxes with an empty inner part
        whole = _box_cells_all(boxes_px[i : i + 1], cfg.block_px, ncx, ncy)
        fronts[i] = _low_quantiles(whole, zbuf, cfg)[0]
    return fronts


def _low_quantiles(cells: np.ndarray, zbuf: np.ndarray, cfg: LiftConfig) -> np.ndarray:
    """``front_quantile`` of the finite buffer cells in each inclusive cell rectangle
    (m, 4) [x0, y0, x1, y1]; NaN where none is finite. The same element as the
    per-rectangle np.partition at int(q * (count - 1))."""
    ncx = zbuf.shape[1]
    x0, y0, x1, y1 = (cells[:, i, None, None] for i in range(4))
    wide = int((cells[:, 2] - cells[:, 0]).max()) + 1
    high = int((cells[:, 3] - cells[:, 1]).max()) + 1
    ys = y0 + np.arange(high)[None, :, None]
    xs = x0 + np.arange(wide)[None, None, :]
    inside = (ys <= y1) & (xs <= x1)
    flat = np.minimum(ys, y1) * ncx + np.minimum(xs, x1)  # clamped: always a real cell
    vals = np.where(inside, np.take(zbuf.reshape(-1), flat), np.float32(np.inf))
    vals = np.sort(vals.reshape(cells.shape[0], -1), axis=1)
    count = np.isfinite(vals).sum(axis=1)
    q = (cfg.front_quantile * (count - 1)).astype(np.int64)  # int(): truncation, as before
    pick = vals[np.arange(vals.shape[0]), np.maximum(q, 0)]
    return np.where(count > 0, pick.astype(np.float64), np.nan)


def _lift_all(boxes: Sequence[BoxQuery], boxes_px: np.ndarray, fronts: np.ndarray,
              p: _Projected, vis: np.ndarray, camera: Pinhole, resolution: float,
              t_map_from_cam: np.ndarray, cfg: LiftConfig, tol: float,
              shape: tuple[int, int]) -> list[LiftResult | LiftSkip]:
    """All boxes at once: (m boxes) x (visible voxels) masks instead of a loop of small
    numpy calls per box."""
    ncy, ncx = shape
    # Members must touch the box shrunk to member_fraction of its size: the support
    # surface and background show around an object's outline, i.e. near the box's edges.
    centre = (boxes_px[:, :2] + boxes_px[:, 2:]) / 2.0
    half = (boxes_px[:, 2:] - boxes_px[:, :2]) * (cfg.member_fraction / 2.0)
    shrunk = np.concatenate([centre - half, centre + half], axis=1)
    cells = _box_cells_all(shrunk, cfg.block_px, ncx, ncy)
    bx0, by0, bx1, by1 = (cells[:, i, None] for i in range(4))
    ok_front = np.isfinite(fronts)
    front = np.where(ok_front, fronts, 0.0)
    cxm = (boxes_px[:, 0] + boxes_px[:, 2]) / 2.0
    cym = (boxes_px[:, 1] + boxes_px[:, 3]) / 2.0
    # Cosine between the box's central ray and the optical axis: off-axis, a pixel spans
    # less metric width perpendicular to the ray than Δu·z/fx.
    cos_t = 1.0 / np.sqrt(1.0 + ((cxm - camera.cx) / camera.fx) ** 2
                          + ((cym - camera.cy) / camera.fy) ** 2)
    # The object's size across the ray, from the box's smaller side: upright objects
    # (cups, cans, fruit) are about as deep as they are wide, and for a long object
    # lying down (a banana) the short side is the better guess of its depth.
    scale = front * cos_t
    size = np.maximum(np.minimum((boxes_px[:, 2] - boxes_px[:, 0]) * scale / camera.fx,
                                 (boxes_px[:, 3] - boxes_px[:, 1]) * scale / camera.fy),
                      resolution)
    d = p.depth[vis].astype(np.float64)[None, :]
    member = ((p.cell_x1[vis] >= bx0) & (p.cell_x0[vis] <= bx1)
              & (p.cell_y1[vis] >= by0) & (p.cell_y0[vis] <= by1)
              & (d >= (front - tol)[:, None]) & (d <= (front + size + tol)[:, None]))
    counts = member.sum(axis=1)
    mean_z = (member * d).sum(axis=1) / np.maximum(counts, 1)
    # Push from the visible front half towards the centre, along the ray (hence cos_t
    # in optical z).
    depth_c = mean_z + cfg.front_bias_gain * size / 2.0 * cos_t
    centre_cam = np.stack([(cxm - camera.cx) / camera.fx * depth_c,
                           (cym - camera.cy) / camera.fy * depth_c, depth_c], axis=1)
    rot, trans = t_map_from_cam[:3, :3], t_map_from_cam[:3, 3]
    centre_map = centre_cam @ rot.T + trans
    extent = _extents(boxes_px, depth_c, size, camera, rot)
    out: list[LiftResult | LiftSkip] = []
    # Python scalars once (tolist), not a numpy scalar per box and field.
    for i, (box, seen, count, front_i) in enumerate(
            zip(boxes, ok_front.tolist(), counts.tolist(), fronts.tolist(), strict=True)):
        if not seen:
            out.append(LiftSkip(box.label, "too_few_voxels", "no voxel is visible in the box"))
            continue
        if count < cfg.min_voxels:
            out.append(LiftSkip(box.label, "too_few_voxels",
                                f"{count} visible voxel(s) in the box, need {cfg.min_voxels}"))
            continue
        out.append(LiftResult(box.label, centre_map[i], extent[i], count, front_i))
    return out


def _extents(boxes_px: np.ndarray, depth_c: np.ndarray, size: np.ndarray,
             camera: Pinhole, rot_map_from_cam: np.ndarray) -> np.ndarray:
    """(m, 3) map-axis-aligned extents: a camera-aligned block as wide and high as the
    box at the centre depth and ``size`` deep, rotated into map. The box measures an
    object's outline to a pixel; its voxels only to 5 cm."""
    half = np.stack([(boxes_px[:, 2] - boxes_px[:, 0]) * depth_c / camera.fx,
                     (boxes_px[:, 3] - boxes_px[:, 1]) * depth_c / camera.fy, size], axis=1) / 2
    # |R| @ half is the half-size of the rotated block's axis-aligned bounds.
    return 2.0 * half @ np.abs(rot_map_from_cam).T
