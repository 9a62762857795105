"""What the robot's own arm hides from a camera, judged without rendering.

The robot's collision model (the kernel's capsules, posed by forward kinematics from the
joint states) is painted into a camera's image on a coarse raster: each capsule as the
discs of spheres along its axis, spaced at most half a radius apart, so the painted area
is within a few per cent of the capsule's silhouette. Each raster cell keeps the depth of
the nearest sphere's front (its centre's optical z less its radius), so a question about
an object can ask only for the arm *in front of* it.

Two users: the grab task's choice of a look posture (the share of each image the arm
covers, task/views.py) and world_state's eviction (a track the arm hides from the
detection camera is not missing: components/world_state.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from openral_cfg.geometry import Pinhole

RASTER_STEP_PX = 4  # the coarse grid's cell, in image pixels
NEAR_M = 0.02  # points closer to a camera than this (or behind it) are not painted


@dataclass(frozen=True)
class ArmRaster:
    """The painted capsules on a grid of ``step`` pixels: ``depth`` (H, W), the nearest
    painted surface's optical z, inf where nothing is painted."""

    depth: np.ndarray
    step: int

    @property
    def mask(self) -> np.ndarray:
        """(H, W) the cells any capsule covers."""
        return np.isfinite(self.depth)

    def covered_share(self, corners_optical: np.ndarray, k: Pinhole) -> float:
        """The share of a box's image (its 8 corners (8, 3) in the optical frame, their
        bounding rectangle, clipped to the image) that capsules nearer than the box's
        centre cover; 0 for a box behind the camera or outside the image."""
        centre_z = float(corners_optical[:, 2].mean())
        front = corners_optical[corners_optical[:, 2] > NEAR_M]
        if centre_z <= NEAR_M or len(front) == 0:
            return 0.0
        u = k.fx * front[:, 0] / front[:, 2] + k.cx
        v = k.fy * front[:, 1] / front[:, 2] + k.cy
        h, w = self.depth.shape
        j0 = max(int(np.floor(u.min() / self.step)), 0)
        j1 = min(int(np.ceil(u.max() / self.step)), w)
        i0 = max(int(np.floor(v.min() / self.step)), 0)
        i1 = min(int(np.ceil(v.max() / self.step)), h)
        if i0 >= i1 or j0 >= j1:
            return 0.0
        cells = self.depth[i0:i1, j0:j1] < centre_z
        return float(cells.mean())


def paint_capsules(start: np.ndarray, end: np.ndarray, radius: np.ndarray,
                   optical_from_base: np.ndarray, k: Pinhole,
                   step: int = RASTER_STEP_PX) -> ArmRaster:
    """The capsules (segments ``start``/``end`` (G, 3) in the base frame, radii (G,))
    painted into camera ``k`` whose optical frame is ``optical_from_base`` (4, 4) from
    the base frame (REP-103: z forward, x right, y down)."""
    w, h = -(-k.width // step), -(-k.height // step)
    depth = np.full((h, w), np.inf)
    rot, shift = optical_from_base[:3, :3], optical_from_base[:3, 3]
    us = (np.arange(w) + 0.5) * step
    vs = (np.arange(h) + 0.5) * step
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
            disc = dv * dv + du * du <= 1.0
            patch = depth[i0:i1, j0:j1]
            np.minimum(patch, np.where(disc, z - float(r), np.inf), out=patch)
    return ArmRaster(depth=depth, step=step)
