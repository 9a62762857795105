"""One seed's damped-least-squares descent, compiled (numba).

Why compiled: a 7-joint arm's step is a few hundred flops, and in numpy each of its dozen
array calls costs more than the arithmetic. With the kernel's voxel check on, planning the
mug's grab spent two thirds of its time here (issue 17 part 8). The rules are ``ik._dls``'s,
one for one: the same forward kinematics (Rodrigues on each joint of the root -> TCP
chain, the same constants), the same geometric Jacobian, the 6-D error weighted 1 rad ~
0.5 m, the damping, the 0.3 trust region, the clamp inside the limits, the stall. Only the
6 x 6 solve differs in form: a Cholesky factorisation, the matrix being symmetric
positive definite (J Jᵀ + λ² I), where numpy calls LAPACK's LU. Products are written as
loops: numba's ``@`` calls BLAS through SciPy, which is not a dependency.

Its forward kinematics walks the kinematic tree's own constants (``joint_constants``), and
``tcp_pose`` equals the tree's ``tcp_poses`` to float rounding (tested), so what the
descent accepts is what the kernel's model says.

numba is imported by the compiled modules only (this one and ``voxel_clearance``), which
``ik`` and ``grab`` import on their first use: commands that plan no grab never load it,
and the safety kernel never does (pyproject's contract).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# Cached to disk beside this file (or numba's user cache when that is read-only): the
# compile (12.8 s for both modules here) is paid once per install, not once per run.
JIT_OPTIONS = {"cache": True, "nogil": True, "fastmath": False}


@njit(**JIT_OPTIONS)
def _mul4(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    for r in range(4):
        for c in range(4):
            out[r, c] = a[r, 0] * b[0, c] + a[r, 1] * b[1, c] + a[r, 2] * b[2, c] \
                + a[r, 3] * b[3, c]


@njit(**JIT_OPTIONS)
def _mat3_vec(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    out = np.empty(3)
    for r in range(3):
        out[r] = m[r, 0] * v[0] + m[r, 1] * v[1] + m[r, 2] * v[2]
    return out


@njit(**JIT_OPTIONS)
def _chain_pose(q: np.ndarray, origin: np.ndarray, col: np.ndarray, rotary: np.ndarray,
                prismatic: np.ndarray, axis: np.ndarray, k: np.ndarray, k2: np.ndarray,
                chain: np.ndarray) -> None:
    """``chain[i]`` = T_root_from_child of joint i of the path at configuration ``q``
    (``col[i]`` < 0: a joint with no column, which reads 0)."""
    pose = np.eye(4)
    motion = np.eye(4)
    local = np.empty((4, 4))
    for i in range(origin.shape[0]):
        theta = q[col[i]] if col[i] >= 0 else 0.0
        s = math.sin(theta) * rotary[i]
        c1 = (1.0 - math.cos(theta)) * rotary[i]
        for r in range(3):
            for c in range(3):
                motion[r, c] = (1.0 if r == c else 0.0) + s * k[i, r, c] + c1 * k2[i, r, c]
            motion[r, 3] = theta * prismatic[i] * axis[i, r]
        _mul4(origin[i], motion, local)
        _mul4(pose, local, chain[i])
        pose = chain[i]


@njit(**JIT_OPTIONS)
def _rotation_error(rt: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Axis-angle vector rotating ``r`` onto ``rt`` (``ik.rotation_error``)."""
    m = np.empty((3, 3))  # rt @ r.T
    for i in range(3):
        for j in range(3):
            m[i, j] = rt[i, 0] * r[j, 0] + rt[i, 1] * r[j, 1] + rt[i, 2] * r[j, 2]
    cos = (m[0, 0] + m[1, 1] + m[2, 2] - 1.0) / 2.0
    cos = min(1.0, max(-1.0, cos))
    angle = math.acos(cos)
    v = np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])
    s = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if s >= 1e-9:
        return v / s * angle
    if angle < 1e-6:
        return np.zeros(3)
    # A half turn: m = 2 a aᵀ - I, so the axis is read off m's largest diagonal entry
    # (the eigenvector for eigenvalue 1 that ``rotation_error`` finds). Either sign of
    # it is the same half turn.
    sym = (m + m.T) / 2.0
    j = 0
    for i in range(1, 3):
        if sym[i, i] > sym[j, j]:
            j = i
    a = np.empty(3)
    a[j] = math.sqrt(max(0.0, (sym[j, j] + 1.0) / 2.0))
    for i in range(3):
        if i != j:
            a[i] = sym[j, i] / (2.0 * a[j])
    return a / math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]) * angle


@njit(**JIT_OPTIONS)
def _spd_solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with a x = b, ``a`` symmetric positive definite (Cholesky)."""
    n = a.shape[0]
    low = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1):
            acc = a[i, j]
            for p in range(j):
                acc -= low[i, p] * low[j, p]
            low[i, j] = math.sqrt(acc) if i == j else acc / low[j, j]
    y = np.empty(n)
    for i in range(n):
        acc = b[i]
        for p in range(i):
            acc -= low[i, p] * y[p]
        y[i] = acc / low[i, i]
    x = np.empty(n)
    for i in range(n - 1, -1, -1):
        acc = y[i]
        for p in range(i + 1, n):
            acc -= low[p, i] * x[p]
        x[i] = acc / low[i, i]
    return x


@njit(**JIT_OPTIONS)
def descend(q_full: np.ndarray, q_arm: np.ndarray, target: np.ndarray, origin: np.ndarray,
            col: np.ndarray, rotary: np.ndarray, prismatic: np.ndarray, axis: np.ndarray,
            k: np.ndarray, k2: np.ndarray, arm_in_chain: np.ndarray, arm_axis: np.ndarray,
            arm_revolute: np.ndarray, arm_cols: np.ndarray, tcp_offset: np.ndarray,
            lo: np.ndarray, hi: np.ndarray, max_iter: int, pos_tol: float, rot_tol: float,
            stall: int) -> tuple[bool, np.ndarray, float, float, int]:
    """``ik._dls`` from the arm seed ``q_arm``: (ok, q, position error, rotation error,
    iterations)."""
    q = q_full.copy()
    n = arm_cols.shape[0]
    for j in range(n):
        q[arm_cols[j]] = q_arm[j]
    chain = np.empty((origin.shape[0], 4, 4))
    jac = np.empty((6, n))
    damping = 0.05 ** 2
    best, best_it = math.inf, 0
    pe = re = math.inf
    for it in range(max_iter):
        _chain_pose(q, origin, col, rotary, prismatic, axis, k, k2, chain)
        last = chain[chain.shape[0] - 1]
        tcp = last[:3, 3] + _mat3_vec(last, tcp_offset)
        e_pos = target[:3, 3] - tcp
        e_rot = _rotation_error(target[:3, :3], last[:3, :3])
        pe = math.sqrt(e_pos[0] ** 2 + e_pos[1] ** 2 + e_pos[2] ** 2)
        re = math.sqrt(e_rot[0] ** 2 + e_rot[1] ** 2 + e_rot[2] ** 2)
        if pe < pos_tol and re < rot_tol:
            return True, q, pe, re, it
        score = pe + 0.1 * re
        if score < best * (1.0 - 1e-3):
            best, best_it = score, it
        elif it - best_it >= stall:
            return False, q, pe, re, it
        for j in range(n):
            child = chain[arm_in_chain[j]]
            ax = _mat3_vec(child, arm_axis[j])
            if arm_revolute[j]:
                lever = tcp - child[:3, 3]
                jac[0, j] = ax[1] * lever[2] - ax[2] * lever[1]
                jac[1, j] = ax[2] * lever[0] - ax[0] * lever[2]
                jac[2, j] = ax[0] * lever[1] - ax[1] * lever[0]
                jac[3, j], jac[4, j], jac[5, j] = 0.5 * ax[0], 0.5 * ax[1], 0.5 * ax[2]
            else:
                jac[0, j], jac[1, j], jac[2, j] = ax[0], ax[1], ax[2]
                jac[3, j] = jac[4, j] = jac[5, j] = 0.0
        err = np.empty(6)
        err[:3] = e_pos
        err[3:] = 0.5 * e_rot
        a = np.empty((6, 6))  # jac @ jac.T + damping
        for r in range(6):
            for c in range(6):
                acc = damping if r == c else 0.0
                for j in range(n):
                    acc += jac[r, j] * jac[c, j]
                a[r, c] = acc
        y = _spd_solve(a, err)
        step = np.empty(n)  # jac.T @ y
        for j in range(n):
            acc = 0.0
            for r in range(6):
                acc += jac[r, j] * y[r]
            step[j] = acc
        norm = math.sqrt(np.sum(step * step))
        if norm > 0.3:  # trust region: the model is linear only near q
            step *= 0.3 / norm
        for j in range(n):
            c = arm_cols[j]
            q[c] = min(hi[j], max(lo[j], q[c] + step[j]))
    return False, q, pe, re, max_iter


@njit(**JIT_OPTIONS)
def tcp_pose(q: np.ndarray, origin: np.ndarray, col: np.ndarray, rotary: np.ndarray,
             prismatic: np.ndarray, axis: np.ndarray, k: np.ndarray, k2: np.ndarray,
             tcp_offset: np.ndarray) -> np.ndarray:
    """T_root_from_tcp at ``q``, as ``descend`` computes it (for the tests)."""
    chain = np.empty((origin.shape[0], 4, 4))
    _chain_pose(q, origin, col, rotary, prismatic, axis, k, k2, chain)
    out = chain[chain.shape[0] - 1].copy()
    out[:3, 3] = out[:3, 3] + _mat3_vec(out, tcp_offset)
    return out
