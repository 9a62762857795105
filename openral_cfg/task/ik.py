"""Inverse kinematics on robot.yaml's kinematic model (the kernel's own FK).

Why not MuJoCo's Jacobians or ``pin``: the task must plan on exactly the model the safety
kernel checks (``kinematics.KinematicTree`` built from the plan's JointSpecs), and must not
touch the simulator. The tree's FK is batched, so a central-difference Jacobian of the
arm's n joints is one FK call on 2n configurations, cheap at 7 joints.

Damped least squares on the 6-D pose error, joints clamped inside their limits every
iteration, several seeds; a solution is accepted only within ``pos_tol_m``/``rot_tol_rad``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from openral_cfg.description.models import JointSpec
from openral_cfg.model.kinematics import KinematicTree

LIMIT_INSET_RAD = 0.02  # stay off the hard limits: the kernel trips AT the limit


@dataclass(frozen=True)
class IkResult:
    ok: bool
    q: np.ndarray  # full configuration (tree.movable_names order)
    pos_err_m: float
    rot_err_rad: float
    iterations: int


class ArmModel:
    """The arm's joints and its tool point (TCP) in the tree rooted at the base frame."""

    def __init__(self, joints: tuple[JointSpec, ...], root: str, tcp_link: str,
                 tcp_offset_xyz: tuple[float, float, float]) -> None:
        self.tree = KinematicTree(joints, root)
        by_name = {j.name: j for j in joints}
        self.arm_names = tuple(n for n in self.tree.movable_names if by_name[n].role == "arm")
        self.arm_cols = np.array([self.tree.column(n) for n in self.arm_names], dtype=np.intp)
        lo, hi = [], []
        for n in self.arm_names:
            lim = by_name[n].position_limits
            lo.append(lim[0] + LIMIT_INSET_RAD if lim else -np.pi)
            hi.append(lim[1] - LIMIT_INSET_RAD if lim else np.pi)
        self.lo, self.hi = np.array(lo), np.array(hi)
        self.tcp_link = tcp_link
        self._tcp_idx = self.tree.link_index[tcp_link]
        self._edges = self.tree.edges_to([tcp_link])
        self.tcp_offset = np.array(tcp_offset_xyz, dtype=float)
        # Reach bound: the first arm joint's position (in the root frame, at q = 0) and
        # the sum of the link offsets from it to the TCP, which no configuration exceeds.
        first = by_name[self.arm_names[0]]
        zero = self.tree.link_poses(np.zeros(len(self.tree.movable_names)))[0]
        self.shoulder = zero[self.tree.link_index[first.child_link], :3, 3].copy()
        chain = self.tree.edges_to([tcp_link])
        start = self.tree.link_index[first.child_link]
        passed, total = False, 0.0
        for e in chain:
            if e.from_link == start:
                passed = True
            if passed:
                total += float(np.linalg.norm(self.tree.joints[e.joint].origin_xyz))
        self.reach_m = total + float(np.linalg.norm(self.tcp_offset))

    def tcp_poses(self, q: np.ndarray) -> np.ndarray:
        """(B, 4, 4) T_root_from_tcp for a (B, n) batch."""
        link = self.tree.link_poses(np.atleast_2d(q), self._edges)[:, self._tcp_idx]
        out = link.copy()
        out[:, :3, 3] = link[:, :3, 3] + link[:, :3, :3] @ self.tcp_offset
        return out


def rotation_error(r_target: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Axis-angle vector rotating ``r`` onto ``r_target`` (in the root frame)."""
    m = r_target @ r.T
    cos = np.clip((np.trace(m) - 1.0) / 2.0, -1.0, 1.0)
    angle = float(np.arccos(cos))
    v = np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])
    s = np.linalg.norm(v)
    if s < 1e-9:
        if angle < 1e-6:
            return np.zeros(3)
        # 180 degrees: the axis is the eigenvector of m for eigenvalue 1.
        w, vec = np.linalg.eigh((m + m.T) / 2.0)
        return vec[:, int(np.argmax(w))] * angle
    return v / s * angle


def solve_ik(model: ArmModel, target: np.ndarray, q_seed: np.ndarray, *,
             extra_seeds: int = 6, seed: int = 0, max_iter: int = 150,
             pos_tol_m: float = 2e-3, rot_tol_rad: float = 2e-2) -> IkResult:
    """Arm joints that put the TCP at ``target`` (4x4, root frame); other joints keep
    their ``q_seed`` values. Tries the seed first, then ``extra_seeds`` random ones within
    limits (deterministic by ``seed``); returns the best, ``ok`` iff within tolerance."""
    rng = np.random.default_rng(seed)
    q_seed = np.asarray(q_seed, dtype=float)
    seeds = [np.clip(q_seed[model.arm_cols], model.lo, model.hi)]
    seeds += [rng.uniform(model.lo, model.hi) for _ in range(extra_seeds)]
    best: IkResult | None = None
    for s in seeds:
        res = _dls(model, target, q_seed, s, max_iter, pos_tol_m, rot_tol_rad)
        if best is None or (res.ok, -res.pos_err_m - 0.1 * res.rot_err_rad) > (
                best.ok, -best.pos_err_m - 0.1 * best.rot_err_rad):
            best = res
        if res.ok:
            break
    assert best is not None
    return best


def _dls(model: ArmModel, target: np.ndarray, q_full: np.ndarray, q_arm: np.ndarray,
         max_iter: int, pos_tol: float, rot_tol: float) -> IkResult:
    cols = model.arm_cols
    n = len(cols)
    eps = 1e-5
    q = q_full.copy()
    q[cols] = q_arm
    lam = 0.05
    pe = re = np.inf
    for it in range(max_iter):
        batch = np.repeat(q[None], 2 * n + 1, axis=0)
        batch[np.arange(n), cols] += eps
        batch[n + np.arange(n), cols] -= eps
        poses = model.tcp_poses(batch)
        now = poses[-1]
        e_pos = target[:3, 3] - now[:3, 3]
        e_rot = rotation_error(target[:3, :3], now[:3, :3])
        pe, re = float(np.linalg.norm(e_pos)), float(np.linalg.norm(e_rot))
        if pe < pos_tol and re < rot_tol:
            return IkResult(True, q, pe, re, it)
        jp = (poses[:n, :3, 3] - poses[n:2 * n, :3, 3]).T / (2 * eps)  # (3, n)
        # Rotation columns: the small rotation each joint produces, from the difference of
        # the +/- eps orientations (skew part of R+ R-^T).
        jr = np.empty((3, n))
        for k in range(n):
            d = poses[k, :3, :3] @ poses[n + k, :3, :3].T
            jr[:, k] = np.array([d[2, 1] - d[1, 2], d[0, 2] - d[2, 0], d[1, 0] - d[0, 1]]) / (
                4 * eps)
        jac = np.vstack([jp, jr])
        err = np.concatenate([e_pos, 0.5 * e_rot])  # weight: 1 rad ~ 0.5 m
        jac[3:] *= 0.5
        step = jac.T @ np.linalg.solve(jac @ jac.T + lam * lam * np.eye(6), err)
        norm = np.linalg.norm(step)
        if norm > 0.3:  # trust region: the model is linear only near q
            step *= 0.3 / norm
        q[cols] = np.clip(q[cols] + step, model.lo, model.hi)
    return IkResult(False, q, pe, re, max_iter)


def look_rotation(approach: np.ndarray, closing: np.ndarray) -> np.ndarray:
    """Rotation whose z axis is ``approach`` (the hand's pointing direction) and whose y
    axis is ``closing`` (the fingers' travel axis), made orthonormal."""
    z = approach / np.linalg.norm(approach)
    y = closing - z * float(closing @ z)
    y /= np.linalg.norm(y)
    x = np.cross(y, z)
    return np.column_stack([x, y, z])
