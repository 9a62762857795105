"""Ground truth for the depth geometry: each kitchen object's tight box in its own body
frame, from MuJoCo's geom types and sizes (exact support functions, no sampling)."""

from __future__ import annotations

import math

import mujoco
import numpy as np


def _support(model, data, g: int, d: np.ndarray) -> float:
    """max over the geom's points of p . d (world frame)."""
    c = data.geom_xpos[g]
    r = data.geom_xmat[g].reshape(3, 3)
    local = r.T @ d
    s = model.geom_size[g]
    t = int(model.geom_type[g])
    if t == mujoco.mjtGeom.mjGEOM_SPHERE:
        h = s[0] * np.linalg.norm(d)
    elif t == mujoco.mjtGeom.mjGEOM_BOX:
        h = float(np.abs(local) @ s[:3])
    elif t == mujoco.mjtGeom.mjGEOM_CYLINDER:
        h = s[1] * abs(local[2]) + s[0] * math.hypot(local[0], local[1])
    elif t == mujoco.mjtGeom.mjGEOM_CAPSULE:
        h = s[1] * abs(local[2]) + s[0] * np.linalg.norm(local)
    else:
        raise ValueError(f"geom type {t} not handled")
    return float(c @ d + h)


def object_box(model, data, body: int, yaw: float | None = None) -> tuple[np.ndarray, float]:
    """(size along a horizontal axis, across it, height) and that axis's yaw: the
    extremes of all the body's geoms along the axis, the horizontal normal to it and
    world z. The axis is ``yaw``, else the body's x axis (the kitchen objects stand
    upright, so their x axis is horizontal: a mug's handle, a banana's length)."""
    gids = [g for g in range(model.ngeom) if int(model.geom_bodyid[g]) == body]
    if yaw is None:
        rot = data.xmat[body].reshape(3, 3)
        yaw = math.atan2(rot[1, 0], rot[0, 0])
    axes = np.array([[math.cos(yaw), math.sin(yaw), 0.0], [-math.sin(yaw), math.cos(yaw), 0.0],
                     [0.0, 0.0, 1.0]])
    size = []
    for u in axes:
        hi = max(_support(model, data, g, u) for g in gids)
        lo = -max(_support(model, data, g, -u) for g in gids)
        size.append(hi - lo)
    return np.array(size), yaw


def axis_error_deg(yaw: float, truth: float) -> float:
    """Angle between two axes (yaw and yaw + pi are the same axis), degrees."""
    return abs(math.degrees(math.remainder(yaw - truth, math.pi)))
