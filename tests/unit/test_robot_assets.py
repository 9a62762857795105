"""The bundled robots (robots/*/) and the kitchen scene (scenes/kitchen.*) are usable assets.

Each robot.yaml validates, its MJCF compiles, every name robot.yaml gives the simulator
exists there, robot.yaml's kinematics reproduce the MJCF body frames, the collision
capsules are clear at home but do collide when the arm folds into itself, and the kitchen
composes with each robot (MjSpec attach at the start pose) with the objects resting on the
counter.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from openral_cfg.description.models import RobotDescription

mujoco = pytest.importorskip("mujoco")

REPO = Path(__file__).resolve().parents[2]
ROBOTS = ("panda_mobile", "franka_panda")
SCHEMA_LINE = "# yaml-language-server: $schema=../../schemas/robot.schema.json"
COUNTER_TOP_Z = 0.90
VOXEL_REACH_M = 0.02 + 0.0433  # kernel margin + half the diagonal of a 5 cm voxel
# An in-limit folded configuration (elbow fully bent, wrist back) that brings link7 into
# link1/link2: the self-collision check must fire on a pair that is not allowed.
FOLDED = (0.0, -0.785, 0.0, -3.0, 0.0, 0.5, 0.785)


def _desc(robot: str) -> RobotDescription:
    return RobotDescription.model_validate(yaml.safe_load(_robot_yaml(robot).read_text()))


def _robot_yaml(robot: str) -> Path:
    return REPO / "robots" / robot / "robot.yaml"


def _model(robot: str):
    desc = _desc(robot)
    return desc, mujoco.MjModel.from_xml_path(str(REPO / "robots" / robot / desc.sim.mjcf))


def _rpy(r: float, p: float, y: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def _tf(rot=None, pos=(0.0, 0.0, 0.0)) -> np.ndarray:
    m = np.eye(4)
    if rot is not None:
        m[:3, :3] = rot
    m[:3, 3] = pos
    return m


def _fk(desc: RobotDescription, q: dict[str, float]) -> dict[str, np.ndarray]:
    """URDF-convention FK of every link from base_frame (role-base joints left out)."""
    frames = {desc.base_frame: np.eye(4)}
    todo = [j for j in desc.joints if j.role != "base"]
    while todo:
        ready = [j for j in todo if j.parent_link in frames]
        assert ready, f"links not reachable from {desc.base_frame}: {[j.child_link for j in todo]}"
        for j in ready:
            m = frames[j.parent_link] @ _tf(_rpy(*j.origin_rpy), j.origin_xyz)
            axis = np.asarray(j.axis_xyz) / np.linalg.norm(j.axis_xyz)
            qi = q.get(j.name, 0.0)
            if j.joint_type in ("revolute", "continuous"):
                k = np.array(
                    [[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]]
                )
                m = m @ _tf(np.eye(3) + math.sin(qi) * k + (1 - math.cos(qi)) * k @ k)
            elif j.joint_type == "prismatic":
                m = m @ _tf(pos=axis * qi)
            frames[j.child_link] = m
            todo.remove(j)
    return frames


def _capsules(desc: RobotDescription, q: dict[str, float]):
    frames = _fk(desc, q)
    out = []
    for g in desc.collision_geometry:
        o = g.origin_xyz_rpy
        m = frames[g.link_name] @ _tf(_rpy(*o[3:]), o[:3])
        out.append(
            (g.link_name, m[:3, 3], m[:3, 3] + m[:3, 2] * g.shape.length_m, g.shape.radius_m)
        )
    return out


def _seg_dist(p1, q1, p2, q2) -> float:
    # Dense sampling is plenty for a test (capsules are < 0.3 m long; 1 mm steps).
    s = np.linspace(0.0, 1.0, 301)[:, None]
    a = p1 + (q1 - p1) * s
    b = p2 + (q2 - p2) * s
    return float(np.min(np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)))


def _bad_pairs(desc: RobotDescription, q: dict[str, float]) -> dict[tuple[str, str], float]:
    allowed = {frozenset(p) for p in desc.allowed_collision_pairs}
    out = {}
    for (n1, a1, b1, r1), (n2, a2, b2, r2) in itertools.combinations(_capsules(desc, q), 2):
        if n1 == n2 or frozenset((n1, n2)) in allowed:
            continue
        d = _seg_dist(a1, b1, a2, b2) - r1 - r2
        if d < 0:
            out[(n1, n2)] = d
    return out


def _arm_q(desc: RobotDescription, values) -> dict[str, float]:
    arm = [j.name for j in desc.joints if j.role == "arm"]
    return dict(zip(arm, values, strict=True))


# ------------------------------------------------------------------------- robot files


@pytest.mark.parametrize("robot", ROBOTS)
def test_robot_yaml_validates_and_names_its_schema(robot):
    text = _robot_yaml(robot).read_text()
    assert text.splitlines()[0] == SCHEMA_LINE
    desc = _desc(robot)
    assert desc.name == robot
    assert desc.has_capsules
    assert {g.link_name for g in desc.collision_geometry} == {
        *(f"panda_link{i}" for i in range(1, 8)), "panda_hand", "panda_leftfinger",
        "panda_rightfinger"}


@pytest.mark.parametrize("robot", ROBOTS)
def test_mjcf_names_exist(robot):
    desc, m = _model(robot)
    assert m.body(desc.sim.base_body) is not None
    for j in desc.joints:
        if j.movable:
            assert j.sim_joint_name, j.name
        if j.sim_joint_name:
            jid = m.joint(j.sim_joint_name).id
            assert any(m.actuator_trnid[a, 0] == jid for a in range(m.nu)), (
                f"no actuator on {j.name}"
            )
    for s in desc.sensors:
        if s.metadata.mjcf_camera:
            m.camera(s.metadata.mjcf_camera)
    assert set(desc.sim.home_joint_positions) <= {j.name for j in desc.joints}


@pytest.mark.parametrize("robot", ROBOTS)
def test_camera_intrinsics_match_mjcf_fovy(robot):
    desc, m = _model(robot)
    for s in desc.sensors:
        fovy = m.cam_fovy[m.camera(s.metadata.mjcf_camera).id]
        i = s.intrinsics
        fy = i.height / (2 * math.tan(math.radians(fovy) / 2))
        assert i.fy == pytest.approx(fy, rel=1e-3) and i.fx == pytest.approx(fy, rel=1e-3)
        assert (i.cx, i.cy) == (i.width / 2, i.height / 2)


@pytest.mark.parametrize("robot", ROBOTS)
def test_robot_yaml_kinematics_match_mjcf_bodies(robot):
    desc, m = _model(robot)
    d = mujoco.MjData(m)
    link_body = {desc.base_frame: m.body(desc.sim.base_body).id}
    for j in desc.joints:
        if j.movable and j.role != "base":
            link_body[j.child_link] = int(m.jnt_bodyid[m.joint(j.sim_joint_name).id])
    rng = np.random.default_rng(7)
    for trial in range(6):
        q = {}
        for j in desc.joints:
            if j.movable:
                lo, hi = j.position_limits or (-math.pi, math.pi)
                q[j.name] = 0.0 if trial == 0 else float(rng.uniform(lo, hi))
                d.qpos[m.jnt_qposadr[m.joint(j.sim_joint_name).id]] = q[j.name]
        mujoco.mj_kinematics(m, d)
        frames = _fk(desc, q)
        b = link_body[desc.base_frame]
        base = _tf(d.xmat[b].reshape(3, 3), d.xpos[b])
        for link, bid in link_body.items():
            got = np.linalg.inv(base) @ _tf(d.xmat[bid].reshape(3, 3), d.xpos[bid])
            want = frames[link]
            assert np.linalg.norm(got[:3, 3] - want[:3, 3]) < 1e-3, (link, q)
            cos = np.clip((np.trace(got[:3, :3].T @ want[:3, :3]) - 1) / 2, -1, 1)
            assert math.degrees(math.acos(cos)) < 0.1, (link, q)


@pytest.mark.parametrize("robot", ROBOTS)
def test_self_collision_clear_at_home_and_fires_when_folded(robot):
    desc = _desc(robot)
    home = dict(desc.sim.home_joint_positions)
    assert _bad_pairs(desc, home) == {}
    folded = _arm_q(desc, FOLDED)
    for j in desc.joints:
        if j.name in folded:
            lo, hi = j.position_limits
            assert lo <= folded[j.name] <= hi
    assert ("panda_link1", "panda_link7") in _bad_pairs(desc, folded)


# ------------------------------------------------------------------------- kitchen


def _compose(robot: str):
    """Kitchen + robot attached at its start pose, home set, mj_forward done."""
    scene = yaml.safe_load((REPO / "scenes" / "kitchen.yaml").read_text())
    desc = _desc(robot)
    start = (scene.get("robot_start_overrides") or {}).get(robot, scene["robot_start"])
    spec = mujoco.MjSpec.from_file(str(REPO / "scenes" / scene["mjcf"]))
    child = mujoco.MjSpec.from_file(str(REPO / "robots" / robot / desc.sim.mjcf))
    yaw = math.radians(start["yaw_deg"])
    frame = spec.worldbody.add_frame(
        pos=start["xyz"], quat=[math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]
    )
    frame.attach_body(child.worldbody.first_body(), "r/", "")
    m = spec.compile()
    d = mujoco.MjData(m)
    sim = {j.name: j.sim_joint_name for j in desc.joints}
    for name, value in desc.sim.home_joint_positions.items():
        jid = m.joint("r/" + sim[name]).id
        d.qpos[m.jnt_qposadr[jid]] = value
        for a in range(m.nu):
            if m.actuator_trnid[a, 0] == jid:
                d.ctrl[a] = value
    mujoco.mj_forward(m, d)
    return scene, desc, m, d


def test_kitchen_yaml_shape():
    text = (REPO / "scenes" / "kitchen.yaml").read_text()
    assert text.splitlines()[0] == "# yaml-language-server: $schema=../schemas/scene.schema.json"
    scene = yaml.safe_load(text)
    assert scene["mjcf"] == "kitchen.xml" and scene["schema_version"] == 1
    labels = {o["label"] for o in scene["objects"]}
    assert {"mug", "bowl", "apple", "bottle", "can", "banana"} <= labels


@pytest.mark.parametrize("robot", ROBOTS)
def test_kitchen_composes_and_robot_is_not_touching_anything(robot):
    scene, _, m, d = _compose(robot)
    for o in scene["objects"]:
        b = m.body(o["body"]).id
        assert o["body"].startswith("obj_") and m.body_jntnum[b] == 1
    robot_bodies = {b for b in range(m.nbody) if m.body(b).name.startswith("r/")}
    touching = [
        i
        for i in range(d.ncon)
        if {m.geom_bodyid[d.contact[i].geom1], m.geom_bodyid[d.contact[i].geom2]} & robot_bodies
    ]
    assert touching == []


def test_panda_mobile_home_is_within_voxel_reach_of_the_counter():
    """The start pose deliberately puts a home capsule within margin + half a voxel diagonal
    of the counter top (the dense-kitchen false positive), without physical contact."""
    _, desc, m, d = _compose("panda_mobile")
    b = m.body("r/" + desc.sim.base_body).id
    base = _tf(d.xmat[b].reshape(3, 3), d.xpos[b])
    top = m.geom("counter_back_top").id
    c, h = d.geom_xpos[top], m.geom_size[top]
    best = math.inf
    for _, a, e, r in _capsules(desc, dict(desc.sim.home_joint_positions)):
        for s in np.linspace(0, 1, 101):
            p = base[:3, :3] @ (a + (e - a) * s) + base[:3, 3]
            q = np.abs(p - c) - h
            best = min(best, float(np.linalg.norm(np.maximum(q, 0)) + min(q.max(), 0)) - r)
    assert 0.0 < best < VOXEL_REACH_M


@pytest.mark.sim
@pytest.mark.parametrize("robot", ROBOTS)
def test_objects_stay_on_the_counter_with_robot_holding_home(robot):
    scene, desc, m, d = _compose(robot)
    bodies = [m.body(o["body"]).id for o in scene["objects"]]
    z0 = d.xpos[bodies, 2].copy()
    assert np.all(z0 > COUNTER_TOP_Z - 0.01)
    arm = [
        m.jnt_qposadr[m.joint("r/" + j.sim_joint_name).id] for j in desc.joints if j.role == "arm"
    ]
    q0 = d.qpos[arm].copy()
    for _ in range(int(2.0 / m.opt.timestep)):
        mujoco.mj_step(m, d)
    assert np.all(np.abs(d.xpos[bodies, 2] - z0) < 0.02)
    assert np.all(np.abs(d.qpos[arm] - q0) < 1e-3)
