"""How much of the cameras' images the arm hides: the search's choice of a look posture.

The arm at home, and even in the carry posture, stands in front of the detection camera
and the depth camera on this robot's mast: a mug on the back counter showed 145 of its 329
pixels from home (the detector wants 150) and was never found. A search view therefore
puts the arm where it hides the least of both images, judged from what the task knows
without rendering: the kernel's capsules (the robot's collision model) projected through
each camera's pinhole at its mount (base frame, from /tf_static).

The estimate paints each capsule as the discs of spheres along its axis, on a grid a
quarter of the image's resolution, and returns the covered fraction of each image. The
spheres are spaced at most half a radius apart, so the painted area is within a few per
cent of the capsule's silhouette; only comparisons between postures are made of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from openral_cfg.geometry import Pinhole

RASTER_STEP_PX = 4  # the coarse grid's cell, in image pixels
NEAR_M = 0.02  # points closer to a camera than this (or behind it) are not painted


@dataclass(frozen=True)
class ViewCamera:
    """A camera the arm should keep out of: its optical frame in the base frame
    (REP-103: z forward, x right, y down) and its intrinsics."""

    sensor_id: str
    base_from_optical: np.ndarray  # (4, 4)
    k: Pinhole


def hidden_fraction(start: np.ndarray, end: np.ndarray, radius: np.ndarray,
                    camera: ViewCamera) -> float:
    """The fraction of ``camera``'s image the capsules (segments ``start``/``end`` (G, 3)
    in the base frame, radii (G,)) cover."""
    k = camera.k
    w, h = -(-k.width // RASTER_STEP_PX), -(-k.height // RASTER_STEP_PX)
    mask = np.zeros((h, w), dtype=bool)
    optical_from_base = np.linalg.inv(camera.base_from_optical)
    rot, shift = optical_from_base[:3, :3], optical_from_base[:3, 3]
    us = (np.arange(w) + 0.5) * RASTER_STEP_PX
    vs = (np.arange(h) + 0.5) * RASTER_STEP_PX
    for a, b, r in zip(start, end, radius, strict=True):
        n = max(2, int(np.ceil(float(np.linalg.norm(b - a)) / (0.5 * float(r)))) + 1)
        pts = np.linspace(a, b, n) @ rot.T + shift
        for x, y, z in pts:
            if z < NEAR_M:
                continue
            u, v = k.fx * x / z + k.cx, k.fy * y / z + k.cy
            ru, rv = k.fx * float(r) / z, k.fy * float(r) / z
            i0, i1 = np.searchsorted(vs, [v - rv, v + rv])
            j0, j1 = np.searchsorted(us, [u - ru, u + ru])
            if i0 >= i1 or j0 >= j1:
                continue
            dv = (vs[i0:i1, None] - v) / rv
            du = (us[None, j0:j1] - u) / ru
            mask[i0:i1, j0:j1] |= dv * dv + du * du <= 1.0
    return float(mask.mean())


def look_targets(front_m: float, back_m: float, half_width_m: float,
                 heights_m: tuple[float, ...]) -> list[tuple[float, float, float]]:
    """Pad-centre targets (base frame, hand pointing down) over the base's own footprint,
    the space the robot stands in, at each height: a 4 x 5 grid over the middle three
    quarters of the footprint, nearest the footprint's centre first."""
    xs = np.linspace(-0.75 * back_m, 0.75 * front_m, 4)
    ys = np.linspace(-0.75 * half_width_m, 0.75 * half_width_m, 5)
    cx = (front_m - back_m) / 2
    grid = sorted(((float(x), float(y)) for x in xs for y in ys),
                  key=lambda p: ((p[0] - cx) ** 2 + p[1] ** 2, p))
    return [(x, y, z) for z in heights_m for x, y in grid]
