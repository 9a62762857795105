"""OR313: robot.yaml's kinematic tree must reproduce the MJCF's body frames.

robot.yaml follows URDF: T_child = T_parent · Trans(origin_xyz) · RotRPY(origin_rpy) ·
Rot(axis, q) (revolute/continuous) or Trans(axis·q) (prismatic), rooted at base_frame.
Joints with role ``base`` move the base in odom and are left out. The MJCF side is each
body's pose relative to ``sim.base_body``.

Which MJCF body is a link? The body that owns the link's parent joint's
``sim_joint_name`` (authors prefix MJCF names, e.g. ``robot0_link1`` for ``panda_link1``,
so names cannot be matched). A fixed (or unmapped) joint's child link is compared only
when an MJCF body is named exactly like the link; otherwise it is skipped but its
descendants are still compared through the FK chain.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from openral_cfg import facts_cache
from openral_cfg.description.mjcf import CompiledMjcf
from openral_cfg.description.models import JointSpec
from openral_cfg.diagnostics import Diagnostic
from openral_cfg.lint.context import LintInput

if TYPE_CHECKING:  # numpy and the FK load only when the comparison runs (a cache miss)
    import numpy as np

POSITION_TOLERANCE_M = 1e-3
ANGLE_TOLERANCE_DEG = 0.1
RANDOM_CONFIGURATIONS = 5
SEED = 0
_HINGE, _SLIDE = 3, 2  # mujoco.mjtJoint values; avoids importing MuJoCo here


@dataclass(frozen=True)
class Divergence:
    joint_index: int
    message: str
    hint: str


def tree_order(joints: tuple[JointSpec, ...], base_frame: str) -> list[int]:
    """Indices of the joints reachable from base_frame, depth-first in file order."""
    children: dict[str, list[int]] = {}
    for i, j in enumerate(joints):
        if j.role != "base":
            children.setdefault(j.parent_link, []).append(i)
    order: list[int] = []
    stack = list(reversed(children.get(base_frame, [])))
    visited: set[str] = {base_frame}
    while stack:
        i = stack.pop()
        child = joints[i].child_link
        if child in visited:  # a cycle or a second parent (OR303): stop there
            continue
        visited.add(child)
        order.append(i)
        stack.extend(reversed(children.get(child, [])))
    return order


_RESULTS: dict[tuple[str, tuple[JointSpec, ...], str, str], Divergence | None] = {}


def kinematics_mismatch(ctx: LintInput) -> list[Diagnostic]:
    desc, compiled = ctx.description, ctx.compiled
    if compiled is None or desc.sim is None or desc.sim.base_body not in compiled.bodies:
        return []
    # Cached: 200 copies of a robot have equal joints and MJCF, so FK runs once; and on
    # disk (facts_cache), so an unchanged robot is checked without importing MuJoCo.
    key = (compiled.sha256, desc.joints, desc.base_frame, desc.sim.base_body)
    if key not in _RESULTS:
        _RESULTS[key] = _compare_cached(compiled, *key[1:])
    found = _RESULTS[key]
    if found is None:
        return []
    return [ctx.report("OR313", found.message, ("joints", found.joint_index), found.hint)]


def _compare_cached(
    compiled: CompiledMjcf, joints: tuple[JointSpec, ...], base_frame: str, base_body: str
) -> Divergence | None:
    inputs = json.dumps([[j.model_dump(mode="json") for j in joints], base_frame, base_body,
                         POSITION_TOLERANCE_M, ANGLE_TOLERANCE_DEG, RANDOM_CONFIGURATIONS,
                         SEED], sort_keys=True)
    disk_key = facts_cache.key_of("fk", compiled.sha256, inputs)
    stored = facts_cache.get("fk", disk_key)
    if stored is not None and "divergence" in stored:
        d = stored["divergence"]
        if d is None:
            return None
        if isinstance(d, dict) and isinstance(d.get("joint_index"), int) \
                and 0 <= d["joint_index"] < len(joints) \
                and isinstance(d.get("message"), str) and isinstance(d.get("hint"), str):
            return Divergence(d["joint_index"], d["message"], d["hint"])
    found = _compare(compiled, joints, base_frame, base_body)
    facts_cache.put("fk", disk_key, {"divergence": None if found is None else {
        "joint_index": found.joint_index, "message": found.message, "hint": found.hint}})
    return found


def _compare(
    compiled: CompiledMjcf, joints: tuple[JointSpec, ...], base_frame: str, base_body: str
) -> Divergence | None:
    import mujoco
    import numpy as np

    from openral_cfg.geometry import rotation_angle_deg
    from openral_cfg.model.kinematics import KinematicTree

    model, data = compiled.model, compiled.data
    order = tree_order(joints, base_frame)
    base_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, base_body)
    bodies, qpos_adr = _mapping(mujoco, model, joints, order)
    rng = np.random.default_rng(SEED)
    configs: list[dict[int, float]] = [dict.fromkeys(qpos_adr, 0.0)]
    for _ in range(RANDOM_CONFIGURATIONS):
        configs.append({i: _sample(joints[i], rng) for i in order if i in qpos_adr})
    # One FK convention for the whole project: the kernel's batched joint transforms, here
    # composed along the forward tree in file order (so the first divergence is reported).
    fk = KinematicTree(joints, base_frame)
    q_batch = np.zeros((len(configs), len(fk.movable_names)))
    for c, q in enumerate(configs):
        for i, value in q.items():
            col = fk.column(joints[i].name)
            if col is not None:
                q_batch[c, col] = value
    local = fk.joint_transforms(q_batch)  # (configs, joints, 4, 4)
    worst: tuple[int, int, float, float] | None = None  # (tree pos, config, mm, deg)
    for c, q in enumerate(configs):
        data.qpos[:] = model.qpos0
        for i, value in q.items():
            data.qpos[qpos_adr[i]] = value
        mujoco.mj_kinematics(model, data)
        base_rot = data.xmat[base_id].reshape(3, 3)
        base_pos = data.xpos[base_id]
        frames: dict[str, np.ndarray] = {base_frame: np.eye(4)}
        for k, i in enumerate(order):
            j = joints[i]
            frames[j.child_link] = frames[j.parent_link] @ local[c, i]
            body = bodies.get(i)
            if body is None or (worst is not None and k >= worst[0]):
                continue
            rot = base_rot.T @ data.xmat[body].reshape(3, 3)
            pos = base_rot.T @ (data.xpos[body] - base_pos)
            mine = frames[j.child_link]
            dist = float(np.linalg.norm(mine[:3, 3] - pos))
            angle = rotation_angle_deg(mine[:3, :3].T @ rot)
            if dist > POSITION_TOLERANCE_M or angle > ANGLE_TOLERANCE_DEG:
                worst = (k, c, dist * 1000.0, angle)
    if worst is None:
        return None
    k, c, mm, deg = worst
    i = order[k]
    j = joints[i]
    where = "q = 0" if c == 0 else f"random configuration {c} (seed {SEED})"
    body_name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, bodies[i])
    return Divergence(
        i,
        f"joint '{j.name}': link '{j.child_link}' is {mm:.1f} mm / {deg:.2f}° away from MJCF "
        f"body '{body_name}' at {where}",
        "check this joint's origin_xyz, origin_rpy and axis_xyz against the MJCF body"
        if c == 0
        else "the pose agrees at q = 0: check axis_xyz (direction and sign)",
    )


def _mapping(
    mj: Any, model: Any, joints: tuple[JointSpec, ...], order: list[int]
) -> tuple[dict[int, int], dict[int, int]]:
    """Joint index -> MJCF body id compared against, and -> qpos address it drives."""
    bodies: dict[int, int] = {}
    qpos_adr: dict[int, int] = {}
    for i in order:
        j = joints[i]
        jid = -1
        if j.movable and j.sim_joint_name is not None:
            jid = mj.mj_name2id(model, mj.mjtObj.mjOBJ_JOINT, j.sim_joint_name)
        if jid >= 0 and int(model.jnt_type[jid]) in (_HINGE, _SLIDE):
            bodies[i] = int(model.jnt_bodyid[jid])
            qpos_adr[i] = int(model.jnt_qposadr[jid])
            continue
        bid = mj.mj_name2id(model, mj.mjtObj.mjOBJ_BODY, j.child_link)
        if bid >= 0:
            bodies[i] = bid
    return bodies, qpos_adr


def _sample(joint: JointSpec, rng: np.random.Generator) -> float:
    low, high = joint.position_limits or (-math.pi, math.pi)
    return float(rng.uniform(low, high))
