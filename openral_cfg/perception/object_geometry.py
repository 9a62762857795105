"""Object geometry from depth: a tight oriented box on the support surface (issue 17).

Pure numpy; no bus, no TF buffer, no MuJoCo. world_state calls it once per lifted box.

Why these inputs. The detection camera (RGB) and the depth camera are different cameras
with different poses, so "the depth image inside the detection's box" is made sound by
going through 3-D: every depth pixel of the depth camera's cloud (full resolution, the
robot's own pixels already dropped by the sensor's self filter) is put in the map frame
with TF at the CLOUD's stamp, then projected through the detection camera with TF at the
DETECTION's stamp. A box outlines the object's silhouette in the detection camera, and
every point of the object, seen or hidden from there, projects inside its silhouette; so
the box's frustum holds all of the object's depth points, plus what lies in front of and
behind it. That frustum is then segmented in 3-D, since no mask travels with a box and
the two cameras' occlusions differ (a pixel test against a mask of the other camera
would keep the counter hidden behind the object):

1. Gate: points within ``gate_m`` (horizontally) of the lifted centre.
2. Support: the 5 mm height bin below the lifted centre that covers the most ground
   (distinct 1 cm cells: the counter around and behind the object, not the object's
   side, which fills bins with points but covers only an arc) is the support surface;
   its points' median height is the support height. Points more than
   ``support_band_m`` above it are the object or something else.
3. Segmentation: those points on a 1 cm horizontal grid, 8-connected (one empty cell
   bridged); the component nearest the lifted centre is the object. Background behind
   it and neighbours beside it are other components.
4. Box: the minimum-area rectangle of the component's horizontal points (1 degree
   search, then 0.1 degree around the best); its long side is the principal axis
   (yaw in (-90, 90] degrees, map frame). Each horizontal side is grown by one pixel's
   footprint at the object's range: the extreme samples are pixel centres, and the
   object's true edge lies on average half a pixel beyond each. Height: highest point
   minus the support height.

What one view cannot see is the object's far side. From the depth camera's ~50 degree
elevation the top of a can, bottle, mug and bowl and all of a lying banana are in view,
so their footprints are whole; a sphere (the apple) hides its far cap beyond
sin(elevation)·r, 0.94 cm short for r = 4 cm. Views from other poses fill that in:
world_state keeps each track's object points (map frame, a few thousand at most) and
refits on their union, so the box improves as the robot moves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from openral_cfg.geometry import Pinhole

AXIS_CELL_M = 0.0075  # footprint grid for the principal axis: under a depth pixel


@dataclass(frozen=True)
class GeometryConfig:
    gate_m: float = 0.22  # horizontal radius around the lifted centre
    support_band_m: float = 0.006  # points this close above the support are the surface
    height_bin_m: float = 0.005
    max_height_m: float = 0.45  # taller than this above the support: not the object
    cell_m: float = 0.01  # horizontal connectivity grid
    seed_radius_m: float = 0.06  # the object's component must come this close to the lift
    min_points: int = 8
    max_track_points: int = 6000  # per track, oldest first out


@dataclass(frozen=True)
class ObjectGeometry:
    centre: np.ndarray  # (3,) map: footprint centre, halfway between support and top
    size: np.ndarray  # (3,) along the principal axis, across it, height
    yaw: float  # principal axis in map, radians in (-pi/2, pi/2]
    support_z: float
    n_points: int


def cloud_to_map(points_optical: np.ndarray, t_map_from_cam: np.ndarray) -> np.ndarray:
    """(n, 3) float64 map points of a cloud in its optical frame."""
    p = np.asarray(points_optical, dtype=np.float64).reshape(-1, 3)
    return p @ t_map_from_cam[:3, :3].T + t_map_from_cam[:3, 3]


def project(points_map: np.ndarray, t_cam_from_map: np.ndarray, camera: Pinhole,
            near: float = 0.05) -> np.ndarray:
    """(n, 2) pixel coordinates of map points in the detection camera (continuous
    coordinates); NaN for points not in front of it. Once per message, for all boxes."""
    cam = points_map @ t_cam_from_map[:3, :3].T + t_cam_from_map[:3, 3]
    z = cam[:, 2]
    zs = np.where(z > near, z, np.nan)
    return np.stack([camera.fx * cam[:, 0] / zs + camera.cx,
                     camera.fy * cam[:, 1] / zs + camera.cy], axis=1)


def in_box(uv: np.ndarray, box_px: np.ndarray) -> np.ndarray:
    """Mask of the projected points inside ``box_px`` = [x0, y0, x1, y1) (NaN never is)."""
    x0, y0, x1, y1 = (float(b) for b in box_px)
    u, v = uv[:, 0], uv[:, 1]
    return (u >= x0) & (u < x1) & (v >= y0) & (v < y1)


def thin(points: np.ndarray, cell_m: float = 0.002) -> np.ndarray:
    """One point per ``cell_m`` cube (the last one given wins: the newest view)."""
    keys = np.floor(points / cell_m).astype(np.int64)
    _, first = np.unique(keys[::-1], axis=0, return_index=True)
    return points[np.sort(len(points) - 1 - first)]  # in the order given


def select_object(points_map: np.ndarray, hint: np.ndarray, cfg: GeometryConfig
                  ) -> tuple[np.ndarray, float] | None:
    """The object's points (k, 3) among a box frustum's points, and the support height;
    None when no support surface or too few object points are found."""
    d = np.hypot(points_map[:, 0] - hint[0], points_map[:, 1] - hint[1])
    near = points_map[d <= cfg.gate_m]
    if near.shape[0] < cfg.min_points:
        return None
    z = near[:, 2]
    below = z[z <= hint[2]]
    if below.size < cfg.min_points:
        return None
    # The support is the height bin covering the most ground: distinct 1 cm cells, not
    # points, since an object's side seen from low down piles many points into each
    # bin of its height while covering only an arc of cells.
    low = near[z <= hint[2]]
    bins = np.floor((below - below.min()) / cfg.height_bin_m).astype(np.int64)
    cells = np.floor(low[:, :2] / cfg.cell_m).astype(np.int64)
    cells -= cells.min(axis=0)
    span = int(cells[:, 1].max()) + 1
    keys = np.unique((bins * (int(cells[:, 0].max()) + 1) + cells[:, 0]) * span + cells[:, 1])
    per_bin = keys // ((int(cells[:, 0].max()) + 1) * span)
    peak = int(np.argmax(np.bincount(per_bin)))
    lo = below.min() + peak * cfg.height_bin_m
    surface = below[(below >= lo - cfg.height_bin_m) & (below < lo + 2 * cfg.height_bin_m)]
    support = float(np.median(surface))
    above = near[(z > support + cfg.support_band_m) & (z < support + cfg.max_height_m)]
    if above.shape[0] < cfg.min_points:
        return None
    comp = _component_near(above[:, :2], hint[:2], cfg)
    if comp is None or comp.sum() < cfg.min_points:
        return None
    return above[comp], support


def _component_near(xy: np.ndarray, seed: np.ndarray, cfg: GeometryConfig) -> np.ndarray | None:
    """Mask of the 8-connected component (one empty cell bridged) of ``xy``'s grid cells
    that comes nearest ``seed``, if within seed_radius_m."""
    ij = np.floor(xy / cfg.cell_m).astype(np.int64)
    cells, inverse = np.unique(ij, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    index = {(int(a), int(b)): n for n, (a, b) in enumerate(cells)}
    label = np.full(len(cells), -1, dtype=np.int64)
    reach = range(-2, 3)  # 5 x 5 neighbourhood: 8-connected with a one-cell gap bridged
    n_comp = 0
    for start in range(len(cells)):  # cells (a few hundred), not points
        if label[start] >= 0:
            continue
        label[start] = n_comp
        stack = [start]
        while stack:
            c = stack.pop()
            a, b = int(cells[c, 0]), int(cells[c, 1])
            for da in reach:
                for db in reach:
                    nb = index.get((a + da, b + db))
                    if nb is not None and label[nb] < 0:
                        label[nb] = n_comp
                        stack.append(nb)
        n_comp += 1
    centres = (cells + 0.5) * cfg.cell_m
    dist = np.hypot(centres[:, 0] - seed[0], centres[:, 1] - seed[1])
    best = int(np.argmin(dist))
    if dist[best] > cfg.seed_radius_m:
        return None
    return label[inverse] == label[best]


def min_area_rectangle(xy: np.ndarray) -> tuple[np.ndarray, float, float, float]:
    """(centre (2,), length, width, yaw) of the minimum-area rectangle around ``xy``;
    length >= width, yaw the long side's direction in (-pi/2, pi/2]."""
    pts = np.asarray(xy, dtype=np.float64)

    def spans(angles: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        c, s = np.cos(angles), np.sin(angles)
        a = pts[:, 0:1] * c + pts[:, 1:2] * s  # (n, k) along each candidate axis
        b = -pts[:, 0:1] * s + pts[:, 1:2] * c
        return a.min(0), a.max(0), b.min(0), b.max(0)

    coarse = np.radians(np.arange(0.0, 90.0, 1.0))
    a0, a1, b0, b1 = spans(coarse)
    best = float(coarse[int(np.argmin((a1 - a0) * (b1 - b0)))])
    fine = best + np.radians(np.arange(-1.0, 1.0001, 0.1))
    a0, a1, b0, b1 = spans(fine)
    k = int(np.argmin((a1 - a0) * (b1 - b0)))
    ang = float(fine[k])
    la, lb = float(a1[k] - a0[k]), float(b1[k] - b0[k])
    ca, cb = (a0[k] + a1[k]) / 2, (b0[k] + b1[k]) / 2
    c, s = math.cos(ang), math.sin(ang)
    centre = np.array([ca * c - cb * s, ca * s + cb * c])
    if lb > la:
        la, lb, ang = lb, la, ang + math.pi / 2
    return centre, la, lb, wrap_axis(ang)


def wrap_axis(yaw: float) -> float:
    """An axis direction (yaw and yaw + pi are one axis) in (-pi/2, pi/2]."""
    y = math.remainder(yaw, math.pi)
    return math.pi / 2 if y <= -math.pi / 2 else y


def principal_axis(xy: np.ndarray, cell_m: float) -> float | None:
    """The major axis (yaw) of the footprint's area: the second moments of the occupied
    cells of a ``cell_m`` grid (occupancy, not point density: a side wall seen at a
    grazing angle piles its points onto the footprint's near edge). None when the
    footprint is about as long as it is wide (eigenvalues within 10 %)."""
    cells = np.unique(np.floor(np.asarray(xy) / cell_m).astype(np.int64), axis=0)
    if cells.shape[0] < 3:
        return None
    c = (cells + 0.5) * cell_m
    c = c - c.mean(axis=0)
    w, v = np.linalg.eigh(c.T @ c / c.shape[0])
    if w[1] <= 1.1 * w[0]:
        return None
    return wrap_axis(math.atan2(v[1, 1], v[0, 1]))


def box_along(xy: np.ndarray, yaw: float) -> tuple[np.ndarray, float, float]:
    """(centre (2,), length along yaw, width across) of the rectangle at ``yaw``."""
    c, s = math.cos(yaw), math.sin(yaw)
    a = xy[:, 0] * c + xy[:, 1] * s
    b = -xy[:, 0] * s + xy[:, 1] * c
    ca, cb = (a.min() + a.max()) / 2, (b.min() + b.max()) / 2
    return np.array([ca * c - cb * s, ca * s + cb * c]), float(np.ptp(a)), float(np.ptp(b))


def fit_box(points: np.ndarray, support_z: float, pixel_m: float) -> ObjectGeometry:
    """The oriented box of an object's points standing on ``support_z``: along the
    footprint's principal axis (a mug's handle, a banana's length); a footprint without
    one (round) takes its minimum-area rectangle."""
    xy = points[:, :2]
    axis = principal_axis(xy, AXIS_CELL_M)
    if axis is None:
        # The angle from one point per 3 mm cell (a few hundred), the sides from all.
        _, _, _, yaw = min_area_rectangle(thin(points, 0.003)[:, :2])
        centre_xy, length, width = box_along(xy, yaw)
        if width > length:
            length, width, yaw = width, length, wrap_axis(yaw + math.pi / 2)
    else:
        centre_xy, length, width = box_along(xy, axis)
        yaw = axis
        if width > length:
            length, width, yaw = width, length, wrap_axis(axis + math.pi / 2)
    top = float(points[:, 2].max())
    height = top - support_z
    centre = np.array([centre_xy[0], centre_xy[1], support_z + height / 2])
    size = np.array([length + pixel_m, width + pixel_m, height])
    return ObjectGeometry(centre, size, yaw, float(support_z), int(points.shape[0]))


def pixel_footprint(points_map: np.ndarray, cam_origin_map: np.ndarray, f_px: float) -> float:
    """One depth pixel's footprint (metres) at the points' median range."""
    r = float(np.median(np.linalg.norm(points_map - cam_origin_map, axis=1)))
    return r / f_px
