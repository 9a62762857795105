"""An object's geometry from the depth camera's points: a tight oriented box on its support.

The lifted extent is a box of 5 cm voxels, about one voxel larger than the object on every
axis: what the kernel and the planner check clearance against, never what the object is.
This module measures the object itself from the depth cloud (map frame), inside the
lifted box grown by one voxel:

1. Support. The support surface (a counter) shows around the object as the densest
   horizontal layer below the object's centre: the 5 mm bin of z with most points, refined
   to the median of the points within 5 mm of it. With nothing below the centre (a low
   object's lift centred inside its support), the layer below the box's top.
2. The object. Points more than ``above_support_m`` (2 cm) above the support, so that a
   flat fixture standing a little above the counter (the stove's top, 1.2 cm; its
   burners, 1.5 cm) is not taken into a neighbour's box; of those, the
   connected cluster (1 cm cells, gaps up to one cell bridged) nearest to the lifted
   centre, so a neighbour that the grown box reaches into is left out.
3. The box. Its horizontal principal axis (the eigenvector of the points' xy covariance
   with the larger eigenvalue), the extent of the points along that axis and across it,
   each grown by one pixel's footprint at the points' range (the outermost pixel's
   centre lies half a pixel inside the silhouette on each side), and the height from the
   support to the top (the 97th percentile of the points' heights: a thin protrusion
   such as an apple's stem is not the body's top).

A single view sees the object's front and top; an elevated camera sees the top of the
kitchen's upright objects whole, so the footprint is measured from the top, not guessed
from the silhouette. world_state keeps each track's points across views (a 5 mm grid, so
a view seen twice is not counted twice), and the box improves as the robot moves.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CELL_M = 0.01  # clustering cell
# The top is the height below which this share of the object's points lie: a body's top
# surface holds many of them, a thin protrusion (an apple's stem) a few, and the hand's
# underside is placed over the top (task/grasp.py).
TOP_QUANTILE = 0.97
KEEP_CELL_M = 0.005  # a track's accumulated points: one per 5 mm cell


@dataclass(frozen=True)
class ObjectGeometry:
    """A tight box on the support surface, map frame: ``centre`` is the footprint's
    centre at half the height, ``size`` = (along the axis, across it, height), ``yaw`` the
    axis's heading in (-pi/2, pi/2] (a box's axis has no direction)."""

    centre: np.ndarray
    size: np.ndarray
    yaw: float
    support_z: float
    points: int


def support_height(z: np.ndarray, below: float, min_points: int = 20) -> float | None:
    """The densest 5 mm layer of ``z`` below ``below``, refined to the median within 5 mm
    of it; None if fewer than ``min_points`` points are below."""
    z = z[z < below]
    if len(z) < min_points:
        return None
    bins = np.floor(z / 0.005).astype(np.int64)
    values, counts = np.unique(bins, return_counts=True)
    peak = (values[int(np.argmax(counts))] + 0.5) * 0.005
    near = z[np.abs(z - peak) <= 0.005]
    return float(np.median(near))


def crop(points: np.ndarray, centre: np.ndarray, extent: np.ndarray, pad: float) -> np.ndarray:
    """The points inside the box ``centre`` ± ``extent``/2 grown by ``pad`` on every side."""
    half = np.asarray(extent, dtype=float) / 2 + pad
    inside = np.all(np.abs(points - np.asarray(centre, dtype=float)) <= half, axis=1)
    return points[inside]


def nearest_cluster(xy: np.ndarray, seed_xy: np.ndarray) -> np.ndarray:
    """Indices of the points of the cluster nearest to ``seed_xy``: 1 cm cells joined
    when they touch or are one empty cell apart (8-neighbourhood of radius 2)."""
    cells = np.floor(xy / CELL_M).astype(np.int64)
    keys = {tuple(c) for c in cells}
    start = tuple(cells[int(np.argmin(np.sum((xy - seed_xy) ** 2, axis=1)))])
    seen, todo = {start}, [start]
    while todo:
        cx, cy = todo.pop()
        for dx in range(-2, 3):
            for dy in range(-2, 3):
                n = (cx + dx, cy + dy)
                if n in keys and n not in seen:
                    seen.add(n)
                    todo.append(n)
    member = np.array([tuple(c) in seen for c in cells])
    return np.flatnonzero(member)


def object_points(points: np.ndarray, centre: np.ndarray, extent: np.ndarray,
                  resolution: float, above_support_m: float = 0.02
                  ) -> tuple[np.ndarray, float] | None:
    """(the object's points, the support's height) from one cloud (map frame), or None
    when the lifted box shows no support or nothing above it."""
    near = crop(points, centre, extent, resolution)
    if len(near) == 0:
        return None
    support = support_height(near[:, 2], float(centre[2]))
    if support is None:
        # A low object's lift can centre below its support: a banana (3.6 cm tall) was
        # lifted at z 0.86 on the 0.90 m counter, its voxel box reaching into the
        # counter's cells, and no view of it was ever measured. Then the support is
        # looked for under the box's top.
        support = support_height(near[:, 2], float(centre[2] + np.asarray(extent)[2] / 2))
    if support is None:
        return None
    above = near[near[:, 2] > support + above_support_m]
    if len(above) < 5:
        return None
    idx = nearest_cluster(above[:, :2], np.asarray(centre[:2], dtype=float))
    return above[idx], support


def box_of(points: np.ndarray, support_z: float, pixel_m: float) -> ObjectGeometry:
    """The oriented box of an object's points standing on ``support_z``; each horizontal
    side grown by one pixel footprint ``pixel_m`` (half a pixel per silhouette edge)."""
    xy = points[:, :2]
    mean = xy.mean(axis=0)
    cov = np.cov((xy - mean).T) if len(xy) > 2 else np.eye(2)
    w, v = np.linalg.eigh(cov)
    axis = v[:, int(np.argmax(w))]
    if axis[0] < 0 or (axis[0] == 0 and axis[1] < 0):
        axis = -axis
    across = np.array([-axis[1], axis[0]])
    a, b = xy @ axis, xy @ across
    length = float(a.max() - a.min()) + pixel_m
    width = float(b.max() - b.min()) + pixel_m
    mid = axis * (a.max() + a.min()) / 2 + across * (b.max() + b.min()) / 2
    height = float(np.quantile(points[:, 2], TOP_QUANTILE) - support_z)
    yaw = float(np.arctan2(axis[1], axis[0]))
    return ObjectGeometry(centre=np.array([mid[0], mid[1], support_z + height / 2]),
                          size=np.array([length, width, height]), yaw=yaw,
                          support_z=support_z, points=len(points))


def thin(points: np.ndarray, cell: float = KEEP_CELL_M) -> np.ndarray:
    """One point per ``cell`` cube (the first): what a track keeps across views."""
    if len(points) == 0:
        return points
    keys = np.floor(points / cell).astype(np.int64)
    _, first = np.unique(keys, axis=0, return_index=True)
    return points[np.sort(first)]
