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
   the gaps between an object's voxels.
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
7. Extent: the member voxels plus their mirror image through the centre (the unseen
   back half), as map-axis-aligned cubes.

Input layout: ``centers_base`` may be any (n, 3) float array; the lifter works on a
(3, n) float32 copy. A caller that keeps its voxels as contiguous (3, n) float32 rows
and passes ``rows.T`` skips that copy (world_state does, once per grid).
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
    visibility_tol_voxels: float = 1.0
    inner_fraction: float = 0.5  # the inner part of a box used for the front depth
    member_fraction: float = 0.6  # the part of a box member voxels must touch (step 5)
    front_quantile: float = 0.1
    front_bias_gain: float = 0.6  # see step 6 of the module doc
    min_voxels: int = 2


@dataclass(frozen=True)
class _Projected:
    """Culled voxels in camera terms; every array has one entry per kept voxel."""

    index: np.ndarray  # (k,) index into the caller's voxel array
    xyz: np.ndarray  # (k, 3) float32 optical-frame centres
    u: np.ndarray  # (k,) float32 pixel centre
    v: np.ndarray
    cell_x0: np.ndarray  # (k,) int32 footprint in z-buffer cells, inclusive
    cell_x1: np.ndarray
    cell_y0: np.ndarray
    cell_y1: np.ndarray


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


def _frustum_keep(cam: np.ndarray, resolution: float, camera: PinholeCamera,
                  boxes_px: np.ndarray) -> np.ndarray:
    """Positions (into ``cam``) of voxels whose bounding sphere reaches the frustum of
    the rectangle around all boxes: four planes through the optical centre, a few
    row-wise ops each, so the per-voxel footprint work only runs on what can matter."""
    x, y, z = cam
    rad = np.float32(0.5 * math.sqrt(3.0) * resolution)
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
    centers_base: np.ndarray,
    resolution: float,
    camera: PinholeCamera,
    t_cam_from_base: np.ndarray,
    boxes_px: np.ndarray,
    cfg: LiftConfig,
) -> _Projected:
    idx, cam = _front_rows(centers_base, t_cam_from_base, max(cfg.near_m, 0.5 * resolution))
    sel = _frustum_keep(cam, resolution, camera, boxes_px)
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


def _box_cells(box_px: np.ndarray, block: int, ncx: int, ncy: int) -> tuple[int, int, int, int]:
    """Inclusive cell range covered by an exclusive pixel box, clipped to the buffer."""
    # Plain Python scalars: np.clip on scalars costs microseconds per call.
    x0 = min(max(math.floor(box_px[0] / block), 0), ncx - 1)
    y0 = min(max(math.floor(box_px[1] / block), 0), ncy - 1)
    x1 = min(max(math.ceil(box_px[2] / block) - 1, x0), ncx - 1)
    y1 = min(max(math.ceil(box_px[3] / block) - 1, y0), ncy - 1)
    return x0, y0, x1, y1


def _touches_boxes(cx0, cx1, cy0, cy1, boxes_px, block, ncx, ncy) -> np.ndarray:
    """Does each footprint rectangle overlap the union of boxes? Summed-area table."""
    mask = np.zeros((ncy, ncx), dtype=np.int32)
    for box in boxes_px:  # one slice per box (M boxes), not per voxel
        x0, y0, x1, y1 = _box_cells(box, block, ncx, ncy)
        mask[y0 : y1 + 1, x0 : x1 + 1] = 1
    sat = np.zeros((ncy + 1, ncx + 1), dtype=np.int32)
    sat[1:, 1:] = mask.cumsum(0).cumsum(1)
    total = sat[cy1 + 1, cx1 + 1] - sat[cy0, cx1 + 1] - sat[cy1 + 1, cx0] + sat[cy0, cx0]
    return total > 0


def _splat(p: _Projected, ncx: int, ncy: int, cfg: LiftConfig, tol: float):
    """Coarse z-buffer over the voxels' footprints, and which voxels are visible.

    Every (voxel, footprint cell) pair is enumerated flat with np.repeat (no grouping by
    footprint size, no masks), the buffer is a np.minimum.at scatter over the pairs, and
    a voxel is visible if any of its pairs is within ``tol`` of its cell's minimum."""
    zbuf = np.full(ncy * ncx, np.inf, dtype=np.float32)
    k = p.xyz.shape[0]
    if k == 0:
        return zbuf.reshape(ncy, ncx), np.zeros(0, dtype=bool)
    depth = np.ascontiguousarray(p.xyz[:, 2])
    wx = np.minimum(p.cell_x1 - p.cell_x0 + 1, cfg.max_footprint_cells)
    wy = np.minimum(p.cell_y1 - p.cell_y0 + 1, cfg.max_footprint_cells)
    counts = wx * wy
    starts = np.zeros(k, dtype=np.int64)
    np.cumsum(counts[:-1], out=starts[1:])
    owner = np.repeat(np.arange(k, dtype=np.int32), counts)
    local = np.arange(owner.size, dtype=np.int32) - np.repeat(starts, counts).astype(np.int32)
    w_own = wx[owner]
    oy = local // w_own
    ox = local - oy * w_own
    cells = (p.cell_y0[owner] + oy) * ncx + (p.cell_x0[owner] + ox)
    d = depth[owner]
    np.minimum.at(zbuf, cells, d)
    near = d <= zbuf[cells] + np.float32(tol)
    visible = np.logical_or.reduceat(near, starts)
    return zbuf.reshape(ncy, ncx), visible


def lift_boxes(
    centers_base: np.ndarray,
    resolution: float,
    camera: PinholeCamera,
    t_cam_from_base: np.ndarray,
    t_map_from_base: np.ndarray,
    boxes: Sequence[BoxQuery],
    cfg: LiftConfig | None = None,
) -> list[LiftResult | LiftSkip]:
    """Lift every box of one camera at one stamp; one result or skip per box, in order.

    ``centers_base``: (n, 3) occupied voxel centres in the base frame; ``resolution``:
    the voxel edge. The transforms must be the ones at the detection's stamp."""
    cfg = cfg or LiftConfig()
    if not boxes:
        return []
    boxes_px = np.stack([scale_box(b, camera) for b in boxes])
    centers = np.asarray(centers_base).reshape(-1, 3)
    if centers.shape[0] == 0:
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


def _lift_all(boxes, boxes_px, fronts, p: _Projected, vis, camera: PinholeCamera,
              resolution, t_map_from_cam, cfg: LiftConfig, tol, shape):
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
    pts_map = p.xyz[vis].astype(np.float64) @ rot.T + trans  # (k, 3)
    out: list[LiftResult | LiftSkip] = []
    for i, box in enumerate(boxes):
        if not ok_front[i]:
            out.append(LiftSkip(box.label, "too_few_voxels", "no voxel is visible in the box"))
            continue
        if counts[i] < cfg.min_voxels:
            out.append(LiftSkip(box.label, "too_few_voxels",
                                f"{counts[i]} visible voxel(s) in the box, need {cfg.min_voxels}"))
            continue
        # Extent: the voxels seen plus their mirror image through the centre (the
        # hidden back half), as map-axis-aligned cubes.
        mine = pts_map[member[i]]
        lo = np.minimum(mine.min(axis=0), 2.0 * centre_map[i] - mine.max(axis=0))
        hi = np.maximum(mine.max(axis=0), 2.0 * centre_map[i] - mine.min(axis=0))
        out.append(LiftResult(box.label, centre_map[i], hi - lo + resolution,
                              int(counts[i]), float(fronts[i])))
    return out
