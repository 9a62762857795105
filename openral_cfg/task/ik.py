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

    def pose_and_jacobian_batch(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``pose_and_jacobian`` for a (B, n) batch: (B, 4, 4) and (B, 6, n_arm), each
        slice equal to the single configuration's. One numpy call per step for B seeds:
        at this size the cost is the call, not the arithmetic."""
        if not self._analytic:
            out = [self._numeric_pose_and_jacobian(row) for row in q]
            return np.stack([o[0] for o in out]), np.stack([o[1] for o in out])
        local = self.tree.joint_transforms(q, self._chain_joints)  # (B, J, 4, 4)
        b = local.shape[0]
        chain = np.empty_like(local)
        pose = np.broadcast_to(np.eye(4), (b, 4, 4))
        for i in range(local.shape[1]):
            pose = chain[:, i] = pose @ local[:, i]
        tcp = pose.copy()
        tcp[:, :3, 3] = pose[:, :3, 3] + np.einsum("bij,j->bi", pose[:, :3, :3],
                                                   self.tcp_offset)
        child = chain[:, self._arm_in_chain]  # (B, n_arm, 4, 4)
        axis = np.einsum("bkij,kj->bki", child[..., :3, :3], self._arm_axis)
        lever = tcp[:, None, :3, 3] - child[..., :3, 3]
        ax, ay, az = axis[..., 0], axis[..., 1], axis[..., 2]
        lx, ly, lz = lever[..., 0], lever[..., 1], lever[..., 2]
        jac = np.empty((b, 6, axis.shape[1]))
        jac[:, 0], jac[:, 1], jac[:, 2] = ay * lz - az * ly, az * lx - ax * lz, ax * ly - ay * lx
        jac[:, 3:] = np.swapaxes(axis, 1, 2)
        prismatic = ~self._arm_revolute
        if prismatic.any():
            jac[:, :3, prismatic] = np.swapaxes(axis[:, prismatic], 1, 2)
            jac[:, 3:, prismatic] = 0.0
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


def _rotation_errors(r_target: np.ndarray, rs: np.ndarray) -> np.ndarray:
    """``rotation_error`` for a (B, 3, 3) stack (the rare half-turn case one by one)."""
    m = r_target @ np.swapaxes(rs, 1, 2)
    cos = np.clip((np.trace(m, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos)
    v = np.stack([m[:, 2, 1] - m[:, 1, 2], m[:, 0, 2] - m[:, 2, 0], m[:, 1, 0] - m[:, 0, 1]],
                 axis=1)
    s = np.sqrt(np.einsum("bi,bi->b", v, v))
    out = v / np.maximum(s, 1e-300)[:, None] * angle[:, None]
    for k in np.flatnonzero(s < 1e-9):
        out[k] = rotation_error(r_target, rs[k])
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
    first = _dls(model, target, q_seed, seeds[0], max_iter, pos_tol_m, rot_tol_rad)
    if first.ok or len(seeds) == 1:
        return first
    # The given seed failed: the random ones descend side by side (one batched step each
    # iteration), and the answer is the one trying them in turn would give: the first
    # that converges, else the best. A target out of reach fails every seed, and that is
    # where planning spent its time (issue 17 part 8).
    results = [first, *_dls_batch(model, target, q_seed, np.array(seeds[1:]), max_iter,
                                  pos_tol_m, rot_tol_rad)]
    best: IkResult | None = None
    for res in results:
        if best is None or (res.ok, -res.pos_err_m - 0.1 * res.rot_err_rad) > (
                best.ok, -best.pos_err_m - 0.1 * best.rot_err_rad):
            best = res
        if res.ok:
            break
    assert best is not None
    return best


def _dls_batch(model: ArmModel, target: np.ndarray, q_full: np.ndarray, seeds: np.ndarray,
               max_iter: int, pos_tol: float, rot_tol: float) -> list[IkResult]:
    """``_dls`` from each of ``seeds`` (S, n_arm) at once, seed by seed the same rules
    (convergence, the stall, the trust region). Stops once the first seed that converged
    has every seed before it finished: the later seeds cannot change the answer. Seeds
    not run to their end are returned as failures and are never read."""
    cols = model.arm_cols
    n = len(seeds)
    q = np.repeat(q_full[None].astype(float), n, axis=0)
    q[:, cols] = seeds
    damping = 0.05 ** 2 * np.eye(6)
    done: list[IkResult | None] = [None] * n
    best = np.full(n, np.inf)
    best_it = np.zeros(n, dtype=int)
    pe = np.full(n, np.inf)
    re = np.full(n, np.inf)
    for it in range(max_iter):
        live = [k for k in range(n) if done[k] is None]
        now, jac = model.pose_and_jacobian_batch(q[live])
        e_poss = target[:3, 3] - now[:, :3, 3]
        e_rots = _rotation_errors(target[:3, :3], now[:, :3, :3])
        pe[live] = np.sqrt(np.einsum("bi,bi->b", e_poss, e_poss))
        re[live] = np.sqrt(np.einsum("bi,bi->b", e_rots, e_rots))
        stepping = []
        for j, k in enumerate(live):
            e_pos, e_rot = e_poss[j], e_rots[j]
            if pe[k] < pos_tol and re[k] < rot_tol:
                done[k] = IkResult(True, q[k].copy(), pe[k], re[k], it)
                continue
            score = pe[k] + 0.1 * re[k]
            if score < best[k] * (1.0 - 1e-3):
                best[k], best_it[k] = score, it
            elif it - best_it[k] >= STALL_ITERATIONS:
                done[k] = IkResult(False, q[k].copy(), pe[k], re[k], it)
                continue
            stepping.append((j, k, np.concatenate([e_pos, 0.5 * e_rot])))
        first_ok = next((k for k in range(n) if done[k] is not None and done[k].ok), None)
        if first_ok is not None and all(done[k] is not None for k in range(first_ok)):
            break
        if not stepping:
            break
        rows = [j for j, _, _ in stepping]
        jj = jac[rows]
        jj[:, 3:] *= 0.5
        err = np.stack([e for _, _, e in stepping])
        step = np.einsum("bji,bj->bi", jj, np.linalg.solve(
            jj @ np.swapaxes(jj, 1, 2) + damping, err[..., None])[..., 0])
        norm = np.linalg.norm(step, axis=1)
        scale = np.where(norm > 0.3, 0.3 / np.maximum(norm, 1e-300), 1.0)
        for (_, k, _), st, sc in zip(stepping, step, scale, strict=True):
            q[k, cols] = np.clip(q[k, cols] + st * sc, model.lo, model.hi)
    return [r if r is not None else IkResult(False, q[k].copy(), float(pe[k]), float(re[k]),
                                             max_iter)
            for k, r in enumerate(done)]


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
