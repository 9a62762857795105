"""Inverse kinematics on robot.yaml's kinematic model (the kernel's own FK).

Why not MuJoCo's Jacobians or ``pin``: the task must plan on exactly the model the safety
kernel checks (``kinematics.KinematicTree`` built from the plan's JointSpecs), and must not
touch the simulator. The Jacobian is the geometric one, from a single FK call: a revolute joint
turns the TCP about its axis through its origin, a prismatic one moves it along its axis
(both in the root frame, from the joint's child-link pose). A central-difference Jacobian
(one FK call on 2n + 1 configurations) is kept as the reference it is tested against, and
for a chain walked backwards, where the child frame is not the moving one.

Damped least squares on the 6-D pose error, joints clamped inside their limits every
iteration, several seeds; a solution is accepted only within ``pos_tol_m``/``rot_tol_rad``.
``_dls`` is the descent in numpy, the reference; on a plain root -> TCP chain (the Panda's)
``ik_descent.descend`` runs the same rules compiled (17 to 32 times faster: a near target,
an unreachable one; docs/grab.md), and is tested against it step for step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from openral_cfg.description.models import JointSpec
from openral_cfg.model.kinematics import KinematicTree

LIMIT_INSET_RAD = 0.02  # stay off the hard limits: the kernel trips AT the limit
STALL_ITERATIONS = 20  # iterations without progress before a seed is given up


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
        total = self._offsets_from(chain, start)
        self.reach_m = total + float(np.linalg.norm(self.tcp_offset))
        self._wrist_bound(by_name, zero, chain, start)
        # The geometric Jacobian's constants. The root -> TCP path as a plain chain of
        # joints (edges_to gives it parent first): one configuration's FK is a product of
        # their transforms, no tree walk. Each arm joint's place on it, its axis in its
        # child link's frame, and its type. Valid when every arm joint lies on the path,
        # walked parent -> child, and the path ends at the TCP's link.
        index = {j.name: i for i, j in enumerate(self.tree.joints)}
        path = [e.joint for e in chain]
        arm_joints = [index[n] for n in self.arm_names]
        self._analytic = (bool(chain) and chain[-1].to_link == self._tcp_idx
                          and all(j in path and not chain[path.index(j)].reverse
                                  for j in arm_joints))
        self._chain_joints = np.array(path, dtype=np.intp)
        self._arm_in_chain = np.array([path.index(j) if j in path else -1
                                       for j in arm_joints], dtype=np.intp)
        axes = np.array([self.tree.joints[j].axis_xyz for j in arm_joints], dtype=float)
        self._arm_axis = axes / np.linalg.norm(axes, axis=1, keepdims=True)
        self._arm_revolute = np.array([self.tree.joints[j].joint_type != "prismatic"
                                       for j in arm_joints])
        # The compiled descent's arguments (ik_descent.descend), on the same chain.
        self._descent: tuple[np.ndarray, ...] | None = None
        if self._analytic:
            self._descent = (*self.tree.joint_constants(self._chain_joints),
                             self._arm_in_chain, np.ascontiguousarray(self._arm_axis),
                             self._arm_revolute, self.arm_cols.astype(np.intp),
                             self.tcp_offset.copy(), self.lo.copy(), self.hi.copy())

    def _wrist_bound(self, by_name: dict[str, JointSpec], zero: np.ndarray,
                     chain: tuple[Any, ...], start: int) -> None:
        """A tighter reach bound where the TCP lies on the last arm joint's axis (the
        Panda's flange axis): the wrist point, that joint's own place, does not move with
        it, and sits ``wrist_back_m`` behind the TCP along the axis, a fixed direction in
        the TCP frame (``wrist_axis_tcp``). So a TCP target puts the wrist point at a known
        place, and no configuration takes it farther from the shoulder than the sum of
        the link offsets between them (``wrist_reach_m``). None when the TCP is off that
        axis."""
        self.wrist_back_m: float | None = None
        self.wrist_axis_tcp = np.zeros(3)
        self.wrist_reach_m = math.inf
        last = by_name[self.arm_names[-1]]
        child = zero[self.tree.link_index[last.child_link]]
        tcp = self.tcp_poses(np.zeros(len(self.tree.movable_names)))[0]
        axis = np.asarray(last.axis_xyz, dtype=float)
        axis = axis / np.linalg.norm(axis)
        local = (np.linalg.inv(child) @ np.append(tcp[:3, 3], 1.0))[:3]
        along = float(local @ axis)
        if float(np.linalg.norm(local - along * axis)) > 1e-9 or last.joint_type == "prismatic":
            return
        self.wrist_back_m = along
        self.wrist_axis_tcp = tcp[:3, :3].T @ (child[:3, :3] @ axis)
        self.wrist_reach_m = self._offsets_from(chain, start,
                                                self.tree.link_index[last.child_link])

    def _offsets_from(self, chain: tuple[Any, ...], start: int,
                      until: int | None = None) -> float:
        """The sum of the joint offsets along ``chain`` from link ``start`` on, up to and
        including the edge into link ``until`` (None: to the chain's end): by the triangle
        inequality, no configuration puts the far end farther from ``start``."""
        passed, total = False, 0.0
        for e in chain:
            if e.from_link == start:
                passed = True
            if passed:
                total += float(np.linalg.norm(self.tree.joints[e.joint].origin_xyz))
            if e.to_link == until:
                break
        return total

    def wrist_beyond_m(self, target: np.ndarray) -> float:
        """How far beyond its reach a TCP target (4x4, root frame) puts the wrist point
        (0 or less: within it; -inf without the bound). Above 0 no configuration
        reaches the target: a necessary condition, checked before any IK."""
        if self.wrist_back_m is None:
            return -math.inf
        wrist = target[:3, 3] - self.wrist_back_m * (target[:3, :3] @ self.wrist_axis_tcp)
        return float(np.linalg.norm(wrist - self.shoulder)) - self.wrist_reach_m

    def tcp_poses(self, q: np.ndarray) -> np.ndarray:
        """(B, 4, 4) T_root_from_tcp for a (B, n) batch."""
        link = self.tree.link_poses(np.atleast_2d(q), self._edges)[:, self._tcp_idx]
        out = link.copy()
        out[:, :3, 3] = link[:, :3, 3] + link[:, :3, :3] @ self.tcp_offset
        return out


    def pose_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """T_root_from_tcp (4, 4) at configuration ``q`` (n,), and the (6, n_arm) Jacobian
        of the TCP's position (rows 0-2) and rotation (rows 3-5, the angular velocity in
        the root frame) with respect to the arm's joints."""
        if not self._analytic:
            return self._numeric_pose_and_jacobian(q)
        local = self.tree.joint_transforms(q[None], self._chain_joints)[0]
        chain = np.empty_like(local)  # T_root_from_child of each joint on the path
        pose = np.eye(4)
        for i in range(len(local)):
            pose = chain[i] = pose @ local[i]
        tcp = pose.copy()
        tcp[:3, 3] = pose[:3, 3] + pose[:3, :3] @ self.tcp_offset
        child = chain[self._arm_in_chain]  # (n_arm, 4, 4): the joint frames after their motion
        axis = np.einsum("kij,kj->ki", child[:, :3, :3], self._arm_axis)  # (n_arm, 3)
        lever = tcp[:3, 3] - child[:, :3, 3]
        # axis x lever, written out: np.cross costs more than the product at this size.
        ax, ay, az = axis.T
        lx, ly, lz = lever.T
        jac = np.empty((6, len(axis)))
        jac[0], jac[1], jac[2] = ay * lz - az * ly, az * lx - ax * lz, ax * ly - ay * lx
        jac[3:] = axis.T
        prismatic = ~self._arm_revolute
        if prismatic.any():
            jac[:3, prismatic] = axis[prismatic].T
            jac[3:, prismatic] = 0.0
        return tcp, jac

    def _numeric_pose_and_jacobian(self, q: np.ndarray, eps: float = 1e-5,
                                   ) -> tuple[np.ndarray, np.ndarray]:
        """The same by central differences: one FK call on 2n + 1 configurations."""
        cols = self.arm_cols
        n = len(cols)
        batch = np.repeat(np.asarray(q, dtype=float)[None], 2 * n + 1, axis=0)
        batch[np.arange(n), cols] += eps
        batch[n + np.arange(n), cols] -= eps
        poses = self.tcp_poses(batch)
        jp = (poses[:n, :3, 3] - poses[n:2 * n, :3, 3]).T / (2 * eps)  # (3, n)
        # The small rotation each joint produces: the skew part of R+ R-^T.
        d = poses[:n, :3, :3] @ np.swapaxes(poses[n:2 * n, :3, :3], -1, -2)
        jr = np.stack([d[:, 2, 1] - d[:, 1, 2], d[:, 0, 2] - d[:, 2, 0],
                       d[:, 1, 0] - d[:, 0, 1]]) / (4 * eps)
        return poses[-1], np.vstack([jp, jr])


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
    limits (deterministic by ``seed``), each in turn; returns the first that converges,
    else the best; ``ok`` iff within tolerance.

    On a plain root -> TCP chain (``ArmModel._descent``) each seed descends compiled
    (``ik_descent``), on the kinematic tree's constants: its forward kinematics is the
    tree's to float rounding (tested), and the kernel judges every command on the tree's
    own. Otherwise ``_dls`` runs it."""
    q_seed = np.asarray(q_seed, dtype=float)
    seeds = [np.clip(q_seed[model.arm_cols], model.lo, model.hi)]
    if extra_seeds:
        rng = np.random.default_rng(seed)
        seeds += [rng.uniform(model.lo, model.hi) for _ in range(extra_seeds)]
    target = np.ascontiguousarray(target, dtype=float)
    if model._descent is not None:
        from openral_cfg.task import ik_descent  # numba loads on the first solve only

        def run(arm: np.ndarray) -> IkResult:
            ok, q, pe, re, it = ik_descent.descend(
                q_seed, np.ascontiguousarray(arm), target, *model._descent,
                max_iter, pos_tol_m, rot_tol_rad, STALL_ITERATIONS)
            return IkResult(bool(ok), q, float(pe), float(re), int(it))
    else:
        def run(arm: np.ndarray) -> IkResult:
            return _dls(model, target, q_seed, arm, max_iter, pos_tol_m, rot_tol_rad)
    best: IkResult | None = None
    for arm in seeds:
        res = run(arm)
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
    q = q_full.copy()
    q[cols] = q_arm
    damping = 0.05 ** 2 * np.eye(6)
    pe = re = np.inf
    best, best_it = np.inf, 0
    for it in range(max_iter):
        now, jac = model.pose_and_jacobian(q)
        e_pos = target[:3, 3] - now[:3, 3]
        e_rot = rotation_error(target[:3, :3], now[:3, :3])
        pe, re = float(np.linalg.norm(e_pos)), float(np.linalg.norm(e_rot))
        if pe < pos_tol and re < rot_tol:
            return IkResult(True, q, pe, re, it)
        # A target out of reach (or behind a joint limit) leaves the error where it is:
        # STALL_ITERATIONS without a 0.1 % gain end this seed, not max_iter of them.
        score = pe + 0.1 * re
        if score < best * (1.0 - 1e-3):
            best, best_it = score, it
        elif it - best_it >= STALL_ITERATIONS:
            return IkResult(False, q, pe, re, it)
        err = np.concatenate([e_pos, 0.5 * e_rot])  # weight: 1 rad ~ 0.5 m
        jac[3:] *= 0.5
        step = jac.T @ np.linalg.solve(jac @ jac.T + damping, err)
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
