"""Object lift: 2-D detection boxes + occupied world voxels -> 3-D object centres.

Pure and vectorised; no bus, no TF buffer, no MuJoCo. One call lifts every box of one
camera at one stamp, so the voxels are projected ONCE and shared by all boxes.

Pipeline (see docs/perception.md for the reasoning and the numbers):

1. Project. Voxel centres (base frame) go to the optical frame with T_cam_from_base.
   Voxels behind the camera (z <= near) or whose footprint misses the image are dropped.
2. Cull. Only voxels whose projected footprint touches some box can matter for any box,
   as a visible surface or as an occluder; a summed-area table of the union of boxes
   answers that with four gathers per voxel.
3. Z-buffer. A voxel is a cube that covers several pixels at close range, so each
   surviving voxel is splatted over its whole projected footprint into a coarse depth
   buffer (``block_px`` pixels per cell) with ``np.minimum.at``. Splatting the footprint
   rather than the centre pixel is what stops a counter or wall from showing through
   the gaps between an object's voxels. The nearest 10 % are splatted first; later
   voxels that this partial buffer already hides over their whole footprint are dropped
   unsplatted (exact: see _splat).
4. Visibility. A voxel is visible when, in at least one cell of its footprint, it lies
   within ``visibility_tol_voxels`` voxels of the nearest depth there.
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

Input: ``centers_base`` is any (n, 3) float array (the lifter makes a (3, n) float32
copy per call) or, the fast path, a ``VoxelSet``: the same centres grouped into blocks
of 8³ cells, made once per grid (``voxel_set_from_grid``, a reshape, no sort). A lift
then tests each block's bounding sphere against the near plane and the boxes' frustum
first, so voxels behind the camera or out of view are never touched one by one.
world_state keeps one VoxelSet per VoxelGrid.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from openral_cfg.geometry import invert_transform


@dataclass(frozen=True)
class PinholeCamera:
    """Intrinsics of the camera the boxes are lifted through (the plan's, by sensor_id)."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def as_array(self) -> np.ndarray:
        """[fx, fy, cx, cy, width, height], the layout of the lift dataset's npz."""
        return np.array([self.fx, self.fy, self.cx, self.cy, self.width, self.height], float)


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
    occluder_fraction: float = 0.1  # nearest share splatted first (see _splat)
    two_pass_min_voxels: int = 2000  # below this one pass is cheaper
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
    xyz: np.ndarray  # (k, 3) float32 optical-frame centres
    u: np.ndarray  # (k,) float32 pixel centre
    v: np.ndarray
    cell_x0: np.ndarray  # (k,) int32 footprint in z-buffer cells, inclusive
    cell_x1: np.ndarray
    cell_y0: np.ndarray
    cell_y1: np.ndarray


@dataclass(frozen=True)
class VoxelSet:
    """Occupied voxel centres grouped into cubic blocks of ``block_cells``³ cells, made
    once per grid (world_state does, per VoxelGrid) and shared by every lift until the
    next grid. A lift first tests each block's bounding sphere against the near plane
    and the boxes' frustum (a few hundred spheres), so voxels behind the camera or
    outside the view are never touched one by one."""

    rows: np.ndarray  # (3, n) float32 centres, block by block
    starts: np.ndarray  # (b + 1,) int64: block i holds rows[:, starts[i]:starts[i + 1]]
    block_centres: np.ndarray  # (3, b) float32
    block_radius: float  # bounding sphere of a block's voxel cubes

    @property
    def size(self) -> int:
        return int(self.rows.shape[1])

    def candidates(self, t_cam_from_base: np.ndarray, camera: PinholeCamera,
                   boxes_px: np.ndarray, near: float) -> np.ndarray:
        """Indices (into rows) of the voxels of every block that may be in view."""
        if self.starts.size <= 1:
            return np.zeros(0, dtype=np.int64)
        r = t_cam_from_base[:3, :3].astype(np.float32)
        t = t_cam_from_base[:3, 3].astype(np.float32)[:, None]
        cam = r @ self.block_centres + t  # (3, b): a few hundred blocks, BLAS-free size
        ahead = np.flatnonzero(cam[2] > np.float32(near - self.block_radius))
        keep = ahead[_frustum_keep(cam[:, ahead], self.block_radius, camera, boxes_px)]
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


def scale_box(box: BoxQuery, camera: PinholeCamera) -> np.ndarray:
    """The box in the lift camera's pixels; a detector that ran on a resized image
    reports boxes in that image's pixels."""
    sx = camera.width / float(box.image_size[0])
    sy = camera.height / float(box.image_size[1])
    x0, y0, x1, y1 = box.bbox_xyxy
    return np.array([x0 * sx, y0 * sy, x1 * sx, y1 * sy], dtype=np.float64)


def _front_rows(centers_base: np.ndarray, t_cam_from_base: np.ndarray, near: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the voxels in front of the camera and their (3, k) float32 optical
    coordinates.

    Depth first, then x and y only for the survivors: in a large map most voxels are
    behind any one camera. Row-wise multiply-adds on contiguous (3, n) rows; both matmul
    layouts are slower here ((n, 3) @ (3, 3) is too thin for BLAS, and (3, 3) @ (3, n)
    starts BLAS threads that lose badly on a loaded 2-core machine)."""
    rows = np.ascontiguousarray(centers_base.T, dtype=np.float32)
    r = t_cam_from_base[:3, :3].astype(np.float32)
    t = t_cam_from_base[:3, 3].astype(np.float32)
    z = rows[0] * r[2, 0]
    z += rows[1] * r[2, 1]
    z += rows[2] * r[2, 2]
    z += t[2]
    idx = np.flatnonzero(z > np.float32(near))
    sub = np.take(rows, idx, axis=1)  # ~5x faster than rows[:, idx] for 2-D gathers
    out = np.empty((3, idx.size), dtype=np.float32)
    for i in range(2):  # x and y rows, not a per-voxel loop
        np.multiply(sub[0], r[i, 0], out=out[i])
        out[i] += sub[1] * r[i, 1]
        out[i] += sub[2] * r[i, 2]
        out[i] += t[i]
    out[2] = z[idx]
    return idx, out


def _frustum_keep(cam: np.ndarray, radius: float, camera: PinholeCamera,
                  boxes_px: np.ndarray) -> np.ndarray:
    """Positions (into ``cam``) of spheres of ``radius`` (voxels, or blocks of them)
    that reach the frustum of the rectangle around all boxes: four planes through the
    optical centre, a few row-wise ops each, so the per-voxel footprint work only runs
    on what can matter."""
    x, y, z = cam
    rad = np.float32(radius)
    keep = np.ones(z.shape, dtype=bool)
    limits = ((x, boxes_px[:, 0].min(), boxes_px[:, 2].max(), camera.cx, camera.fx),
              (y, boxes_px[:, 1].min(), boxes_px[:, 3].max(), camera.cy, camera.fy))
    for row, lo, hi, c, f in limits:
        # Plane row = a·z; signed distance (row - a·z)/hypot(1, a), inward positive.
        for a, sign in (((lo - c) / f, 1.0), ((hi - c) / f, -1.0)):
            dist = row - np.float32(a) * z
            if sign < 0:
                np.negative(dist, out=dist)
            keep &= dist >= -rad * np.float32(math.hypot(1.0, a))
    return np.flatnonzero(keep)


def _project(
    centers_base: np.ndarray | VoxelSet,
    resolution: float,
    camera: PinholeCamera,
    t_cam_from_base: np.ndarray,
    boxes_px: np.ndarray,
    cfg: LiftConfig,
) -> _Projected:
    near = max(cfg.near_m, 0.5 * resolution)
    if isinstance(centers_base, VoxelSet):
        first = centers_base.candidates(t_cam_from_base, camera, boxes_px, near)
        idx, cam = _front_rows(np.take(centers_base.rows, first, axis=1).T, t_cam_from_base,
                               near)
        idx = first[idx]
    else:
        idx, cam = _front_rows(centers_base, t_cam_from_base, near)
    sel = _frustum_keep(cam, 0.5 * math.sqrt(3.0) * resolution, camera, boxes_px)
    idx = idx[sel]
    x, y, z = np.take(cam, sel, axis=1)
    inv_z = np.float32(1.0) / z
    u = np.float32(camera.fx) * x * inv_z + np.float32(camera.cx)
    v = np.float32(camera.fy) * y * inv_z + np.float32(camera.cy)
    # Half-size of the cube's image, measured at its front face so it never under-covers.
    half = np.float32(0.5 * resolution) / np.maximum(z - np.float32(0.5 * resolution),
                                                     np.float32(cfg.near_m))
    hu = half * np.float32(camera.fx)
    hv = half * np.float32(camera.fy)
    b = np.float32(cfg.block_px)
    ncx = -(-camera.width // cfg.block_px)
    ncy = -(-camera.height // cfg.block_px)
    cx0 = np.floor((u - hu) / b).astype(np.int32)
    cx1 = np.floor((u + hu) / b).astype(np.int32)
    cy0 = np.floor((v - hv) / b).astype(np.int32)
    cy1 = np.floor((v + hv) / b).astype(np.int32)
    in_image = (cx1 >= 0) & (cx0 < ncx) & (cy1 >= 0) & (cy0 < ncy)
    np.clip(cx0, 0, ncx - 1, out=cx0)
    np.clip(cx1, 0, ncx - 1, out=cx1)
    np.clip(cy0, 0, ncy - 1, out=cy0)
    np.clip(cy1, 0, ncy - 1, out=cy1)
    keep = in_image & _touches_boxes(cx0, cx1, cy0, cy1, boxes_px, cfg.block_px, ncx, ncy)
    k = np.flatnonzero(keep)
    xyz = np.take(np.stack([x, y, z]), k, axis=1).T
    return _Projected(idx[k], xyz, u[k], v[k], cx0[k], cx1[k], cy0[k], cy1[k])


def _box_cells(box_px: np.ndarray | tuple[float, ...], block: int, ncx: int, ncy: int
               ) -> tuple[int, int, int, int]:
    """Inclusive cell range covered by an exclusive pixel box, clipped to the buffer."""
    # Plain Python scalars: np.clip on scalars costs microseconds per call.
    x0 = min(max(math.floor(box_px[0] / block), 0), ncx - 1)
    y0 = min(max(math.floor(box_px[1] / block), 0), ncy - 1)
    x1 = min(max(math.ceil(box_px[2] / block) - 1, x0), ncx - 1)
    y1 = min(max(math.ceil(box_px[3] / block) - 1, y0), ncy - 1)
    return x0, y0, x1, y1


def _touches_boxes(cx0: np.ndarray, cx1: np.ndarray, cy0: np.ndarray, cy1: np.ndarray,
                   boxes_px: np.ndarray, block: int, ncx: int, ncy: int) -> np.ndarray:
    """Does each footprint rectangle overlap the union of boxes? Summed-area table."""
    mask = np.zeros((ncy, ncx), dtype=np.int32)
    for box in boxes_px:  # one slice per box (M boxes), not per voxel
        x0, y0, x1, y1 = _box_cells(box, block, ncx, ncy)
        mask[y0 : y1 + 1, x0 : x1 + 1] = 1
    sat = np.zeros((ncy + 1, ncx + 1), dtype=np.int32)
    sat[1:, 1:] = mask.cumsum(0).cumsum(1)
    # Flat indices and np.take: 1-D gathers are several times faster than sat[i, j].
    flat = sat.ravel()
    top = cy0 * (ncx + 1)
    bottom = (cy1 + 1) * (ncx + 1)
    right = cx1 + 1
    total = (np.take(flat, bottom + right) - np.take(flat, top + right)
             - np.take(flat, bottom + cx0) + np.take(flat, top + cx0))
    return total > 0


def _pairs(p: _Projected, sel: np.ndarray, ncx: int, max_cells: int
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every (voxel, footprint cell) pair of the voxels ``sel``, enumerated flat with
    np.repeat (no grouping by footprint size, no masks): the owner's position in
    ``sel``, the flat cell index, and each voxel's first pair (for reduceat)."""
    x0, y0 = p.cell_x0[sel], p.cell_y0[sel]
    wx = np.minimum(p.cell_x1[sel] - x0 + 1, max_cells)
    wy = np.minimum(p.cell_y1[sel] - y0 + 1, max_cells)
    counts = wx * wy
    starts = np.zeros(sel.size, dtype=np.int64)
    np.cumsum(counts[:-1], out=starts[1:])
    owner = np.repeat(np.arange(sel.size, dtype=np.int32), counts)
    local = np.arange(owner.size, dtype=np.int32) - np.repeat(starts, counts).astype(np.int32)
    w_own = wx[owner]
    oy = local // w_own
    ox = local - oy * w_own
    cells = (y0[owner] + oy) * ncx + (x0[owner] + ox)
    return owner, cells, starts


def _window_max(zbuf: np.ndarray, r: int) -> np.ndarray:
    """Max of the buffer over the (2r+1)² window around each cell; cells outside the
    image count as -inf (they are never part of a clipped footprint). Separable, as
    2(2r+1) whole-array maxima of shifted views (the loops run over window offsets)."""
    h, w = zbuf.shape
    padded = np.pad(zbuf, r, constant_values=-np.inf)
    rows = padded[0:h].copy()
    for i in range(1, 2 * r + 1):
        np.maximum(rows, padded[i : i + h], out=rows)
    out = rows[:, 0:w].copy()
    for j in range(1, 2 * r + 1):
        np.maximum(out, rows[:, j : j + w], out=out)
    return out


def _hidden(p: _Projected, rest: np.ndarray, depth: np.ndarray, zbuf: np.ndarray,
            tol: float, max_cells: int) -> np.ndarray:
    """For voxels ``rest``: deeper (by more than tol) than the buffer's MAX over a
    window around the footprint centre that covers the whole footprint?"""
    ncx = zbuf.shape[1]
    x0, x1, y0, y1 = p.cell_x0[rest], p.cell_x1[rest], p.cell_y0[rest], p.cell_y1[rest]
    ccx, ccy = (x0 + x1) // 2, (y0 + y1) // 2
    radius = np.maximum(np.maximum(ccx - x0, x1 - ccx), np.maximum(ccy - y0, y1 - ccy))
    hidden = np.zeros(rest.size, dtype=bool)
    for r in np.unique(radius):  # a handful of footprint radii, not voxels
        if r <= max_cells:
            m = np.flatnonzero(radius == r)
            bound = _window_max(zbuf, int(r)).ravel()[ccy[m] * ncx + ccx[m]]
            hidden[m] = depth[rest[m]] > bound + np.float32(tol)
    return hidden


def _splat(p: _Projected, ncx: int, ncy: int, cfg: LiftConfig, tol: float
           ) -> tuple[np.ndarray, np.ndarray]:
    """Coarse z-buffer over the voxels' footprints, and which voxels are visible.

    np.minimum.at scatters each voxel's depth over its footprint's cells; a voxel is
    visible if any of its cells holds a minimum within ``tol`` of its depth.

    Two passes, exactly the result of one: the nearest ``occluder_fraction`` of the
    voxels are splatted first. A later voxel deeper than the MAX of that partial buffer
    over a window covering its footprint, plus tol, is hidden everywhere in the final
    buffer too (more splats only lower it) and can never be a cell's minimum, so it is
    dropped without enumerating its cells. Voxels deep behind a surface (most of the
    in-view voxels of a big map) cost one gather instead of a splat."""
    zbuf = np.full(ncy * ncx, np.inf, dtype=np.float32)
    k = p.xyz.shape[0]
    visible = np.zeros(k, dtype=bool)
    if k == 0:
        return zbuf.reshape(ncy, ncx), visible
    depth = np.ascontiguousarray(p.xyz[:, 2])
    passes = [np.arange(k)]
    if k > cfg.two_pass_min_voxels:
        q = int(cfg.occluder_fraction * (k - 1))
        cut = np.partition(depth, q)[q]
        passes = [np.flatnonzero(depth <= cut), np.flatnonzero(depth > cut)]
    done = []
    for n, sel in enumerate(passes):
        if n:  # the later pass: drop what the first pass already hides
            sel = sel[~_hidden(p, sel, depth, zbuf.reshape(ncy, ncx), tol,
                               cfg.max_footprint_cells)]
        owner, cells, starts = _pairs(p, sel, ncx, cfg.max_footprint_cells)
        np.minimum.at(zbuf, cells, depth[sel][owner])
        done.append((sel, owner, cells, starts))
    for sel, owner, cells, starts in done:
        if sel.size:
            near = depth[sel][owner] <= zbuf[cells] + np.float32(tol)
            visible[sel] = np.logical_or.reduceat(near, starts)
    return zbuf.reshape(ncy, ncx), visible


def lift_boxes(
    centers_base: np.ndarray | VoxelSet,
    resolution: float,
    camera: PinholeCamera,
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
    boxes_px = np.stack([scale_box(b, camera) for b in boxes])
    centers = centers_base if isinstance(centers_base, VoxelSet) else \
        np.asarray(centers_base).reshape(-1, 3)
    if (centers.size if isinstance(centers, VoxelSet) else centers.shape[0]) == 0:
        return [LiftSkip(b.label, "too_few_voxels", "no occupied voxels") for b in boxes]
    p = _project(centers, resolution, camera, t_cam_from_base, boxes_px, cfg)
    ncx = -(-camera.width // cfg.block_px)
    ncy = -(-camera.height // cfg.block_px)
    tol = cfg.visibility_tol_voxels * resolution
    zbuf, visible = _splat(p, ncx, ncy, cfg, tol)
    vis = np.flatnonzero(visible)
    t_map_from_cam = t_map_from_base @ invert_transform(t_cam_from_base)
    fronts = np.array([_front_depth(bp, zbuf, cfg) for bp in boxes_px])
    return _lift_all(boxes, boxes_px, fronts, p, vis, camera, resolution, t_map_from_cam,
                     cfg, tol, zbuf.shape)


def _front_depth(box_px: np.ndarray, zbuf: np.ndarray, cfg: LiftConfig) -> float:
    """A low quantile of the z-buffer over the inner part of the box (its corners show
    the surroundings, not the object); the whole box if the inner part is empty; NaN
    if nothing is visible in the box at all."""
    ncy, ncx = zbuf.shape
    cxm, cym = (box_px[0] + box_px[2]) / 2.0, (box_px[1] + box_px[3]) / 2.0
    hw = max((box_px[2] - box_px[0]) * cfg.inner_fraction / 2.0, cfg.block_px / 2.0)
    hh = max((box_px[3] - box_px[1]) * cfg.inner_fraction / 2.0, cfg.block_px / 2.0)
    for rect in ((cxm - hw, cym - hh, cxm + hw, cym + hh), tuple(box_px)):
        x0, y0, x1, y1 = _box_cells(rect, cfg.block_px, ncx, ncy)
        cells = zbuf[y0 : y1 + 1, x0 : x1 + 1].ravel()
        cells = cells[np.isfinite(cells)]
        if cells.size:
            q = int(cfg.front_quantile * (cells.size - 1))
            return float(np.partition(cells, q)[q])  # a low quantile without a full sort
    return math.nan


def _lift_all(boxes: Sequence[BoxQuery], boxes_px: np.ndarray, fronts: np.ndarray,
              p: _Projected, vis: np.ndarray, camera: PinholeCamera, resolution: float,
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
    cells = np.array([_box_cells(bp, cfg.block_px, ncx, ncy) for bp in shrunk])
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
    d = p.xyz[vis, 2].astype(np.float64)[None, :]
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
    for i, box in enumerate(boxes):
        if not ok_front[i]:
            out.append(LiftSkip(box.label, "too_few_voxels", "no voxel is visible in the box"))
            continue
        if counts[i] < cfg.min_voxels:
            out.append(LiftSkip(box.label, "too_few_voxels",
                                f"{counts[i]} visible voxel(s) in the box, need {cfg.min_voxels}"))
            continue
        out.append(LiftResult(box.label, centre_map[i], extent[i], int(counts[i]),
                              float(fronts[i])))
    return out


def _extents(boxes_px: np.ndarray, depth_c: np.ndarray, size: np.ndarray,
             camera: PinholeCamera, rot_map_from_cam: np.ndarray) -> np.ndarray:
    """(m, 3) map-axis-aligned extents: a camera-aligned block as wide and high as the
    box at the centre depth and ``size`` deep, rotated into map. The box measures an
    object's outline to a pixel; its voxels only to 5 cm."""
    half = np.stack([(boxes_px[:, 2] - boxes_px[:, 0]) * depth_c / camera.fx,
                     (boxes_px[:, 3] - boxes_px[:, 1]) * depth_c / camera.fy, size], axis=1) / 2
    # |R| @ half is the half-size of the rotated block's axis-aligned bounds.
    return 2.0 * half @ np.abs(rot_map_from_cam).T
