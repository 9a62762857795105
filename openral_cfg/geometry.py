"""Rigid-body geometry shared by lint (FK), the runtime (TF, lifting) and the kernel.

Conventions: 4×4 homogeneous matrices ``T_a_from_b`` map points in frame b to frame a;
RPY is URDF's fixed-axis roll-pitch-yaw, R = Rz(yaw)·Ry(pitch)·Rx(roll); quaternions are
(w, x, y, z) as MuJoCo stores them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

# REP-103 optical frame (z forward, x right, y down) from a MuJoCo camera frame (looks along
# -z with +y up): a rotation of pi about the camera's x axis.
R_MUJOCO_CAMERA_FROM_OPTICAL = np.diag([1.0, -1.0, -1.0])


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rpy_to_matrix(rpy: tuple[float, float, float] | np.ndarray) -> np.ndarray:
    r, p, y = (float(v) for v in rpy)
    return rot_z(y) @ rot_y(p) @ rot_x(r)


def axis_angle_to_matrix(axis: np.ndarray | tuple[float, ...], angle: float) -> np.ndarray:
    """Rodrigues' formula; ``axis`` need not be unit length."""
    k = np.asarray(axis, dtype=float)
    k = k / np.linalg.norm(k)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * kx + (1.0 - np.cos(angle)) * (kx @ kx)


def make_transform(rotation: np.ndarray | None = None, translation=None) -> np.ndarray:
    t = np.eye(4)
    if rotation is not None:
        t[:3, :3] = rotation
    if translation is not None:
        t[:3, 3] = np.asarray(translation, dtype=float)
    return t


def invert_transform(t: np.ndarray) -> np.ndarray:
    r = t[:3, :3]
    out = np.eye(4)
    out[:3, :3] = r.T
    out[:3, 3] = -r.T @ t[:3, 3]
    return out


def transform_points(t: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply T to (n, 3) points without building homogeneous copies."""
    return points @ t[:3, :3].T + t[:3, 3]


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = (float(v) for v in q / np.linalg.norm(q))
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(r: np.ndarray) -> np.ndarray:
    """Rotation matrix to a unit quaternion (w, x, y, z) with w >= 0 (Shepperd's method)."""
    tr = np.trace(r)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = np.array([0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s,
                      (r[1, 0] - r[0, 1]) / s])
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
        q = np.empty(4)
        q[0] = (r[k, j] - r[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (r[j, i] + r[i, j]) / s
        q[1 + k] = (r[k, i] + r[i, k]) / s
    q = q / np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def slerp(q0: np.ndarray, q1: np.ndarray, u: float) -> np.ndarray:
    dot = float(np.dot(q0, q1))
    if dot < 0.0:  # take the short way round
        q1, dot = -q1, -dot
    if dot > 0.9995:
        q = q0 + u * (q1 - q0)
        return q / np.linalg.norm(q)
    theta = np.arccos(dot)
    return (np.sin((1 - u) * theta) * q0 + np.sin(u * theta) * q1) / np.sin(theta)


def interpolate_transform(t0: np.ndarray, t1: np.ndarray, u: float) -> np.ndarray:
    """Linear in translation, slerp in rotation, u in [0, 1]."""
    q = slerp(matrix_to_quat(t0[:3, :3]), matrix_to_quat(t1[:3, :3]), u)
    return make_transform(quat_to_matrix(q), (1 - u) * t0[:3, 3] + u * t1[:3, 3])


def rotation_angle_deg(r: np.ndarray) -> float:
    """Angle of a rotation matrix (e.g. of R_a^T R_b, to compare two orientations)."""
    c = (np.trace(r) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


@dataclass(frozen=True)
class Pinhole:
    """Pinhole intrinsics of an image as it is really produced: its size and, in pixels,
    the focal lengths and principal point (u right, v down: the REP-103 optical frame).
    The one intrinsics type of the runtime: the bridge renders with it, the wire context
    decodes camera streams with it, the lifter projects through it."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def of(cls, k: Any) -> Pinhole:
        """From anything with the six fields (robot.yaml's ``Intrinsics``)."""
        return cls(k.width, k.height, k.fx, k.fy, k.cx, k.cy)

    def scaled(self, scale: float) -> Pinhole:
        """The intrinsics of this camera rendered at ``scale`` times its size: the size is
        rounded, and the exact ratios of the rounded size scale the rest."""
        w, h = max(1, round(self.width * scale)), max(1, round(self.height * scale))
        sx, sy = w / self.width, h / self.height
        return Pinhole(w, h, self.fx * sx, self.fy * sy, self.cx * sx, self.cy * sy)

    def as_array(self) -> np.ndarray:
        """[fx, fy, cx, cy, width, height], the layout of the lift dataset's npz."""
        return np.array([self.fx, self.fy, self.cx, self.cy, self.width, self.height], float)
