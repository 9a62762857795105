"""The kernel's capsules bound the MJCF's collision geometry of every moving link (HZ-014).

The kernel sees the robot only through robot.yaml's capsules: a collision geom of the
simulated arm that sticks out of them is robot the kernel cannot protect (the elbow stuck
out of link3's capsule by 5.8 cm, link5's lower housing by 1.5 cm, the hand's box ends by
2.5 cm, and the fingers had no capsule at all). Ground truth is the MJCF itself, posed by
MuJoCo: at many configurations, finger strokes included, every geom with a collision
type on a body that some arm or gripper joint moves must lie inside one capsule of its
link or of a link bolted to it (fixed joints), posed by the kernel's own FK from the same
joint values, to 1 micrometre (link5's main capsule touches its geom exactly). There is
no exception list. The geoms are convex, so checking their defining spheres (capsule
ends, sphere) or corners (box) is exact; a cylinder's rims are sampled every 2 degrees.

Links that no arm or gripper joint moves (the mobile base, the mast, panda_link0 and the
fixed arm's stand) are static in base_link and are not in the kernel's capsules; HZ-014
says so.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml
from panda_mobile_model import LINK_TO_BODY

from openral_cfg.description.models import RobotDescription
from openral_cfg.model.kinematics import CapsuleSet, KinematicTree

ROBOTS = Path(__file__).resolve().parents[2] / "robots"


@dataclass(frozen=True)
class Robot:
    desc: RobotDescription
    model: mujoco.MjModel
    link_to_body: dict[str, str]


def _load(name: str, desc: RobotDescription | None = None) -> Robot:
    if desc is None:
        data = yaml.safe_load((ROBOTS / name / "robot.yaml").read_text())
        desc = RobotDescription.model_validate(data)
    assert desc.sim is not None
    model = mujoco.MjModel.from_xml_path(str(ROBOTS / name / desc.sim.mjcf))
    if name == "panda_mobile":
        links = LINK_TO_BODY
    else:  # franka_panda: every link frame is the MJCF body of the same name
        links = {"base_link": desc.sim.base_body}
        links |= {j.child_link: j.child_link for j in desc.joints
                  if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, j.child_link) >= 0}
    return Robot(desc, model, links)


@pytest.fixture(scope="module", params=["panda_mobile", "franka_panda"])
def robot(request: pytest.FixtureRequest) -> Robot:
    return _load(request.param)


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    u = np.clip(((p - a) @ ab) / max(float(ab @ ab), 1e-18), 0.0, 1.0)
    return np.linalg.norm(p - (a + u[:, None] * ab), axis=1)


def _geom_spheres(model: mujoco.MjModel, data: mujoco.MjData,
                  g: int) -> tuple[np.ndarray, np.ndarray]:
    """(centres in the world frame, radii): the geom is the convex hull of these spheres
    (points for a box's corners and a cylinder's rims)."""
    kind, size = model.geom_type[g], model.geom_size[g]
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        local = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * size
        radii = np.zeros(8)
    elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        local = np.array([[0.0, 0.0, -size[1]], [0.0, 0.0, size[1]]])
        radii = np.full(2, size[0])
    elif kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        local, radii = np.zeros((1, 3)), np.array([size[0]])
    elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        a = np.radians(np.arange(0.0, 360.0, 2.0))
        local = np.concatenate([np.c_[size[0] * np.cos(a), size[0] * np.sin(a),
                                      np.full_like(a, z)] for z in (-size[1], size[1])])
        radii = np.zeros(len(local))
    else:
        raise AssertionError(f"geom {g}: type {kind} has no check here")
    return local @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g], radii


def _rigid_with(joints: list, link: str) -> set[str]:
    """``link`` and every link joined to it by fixed joints."""
    group, grown = {link}, True
    while grown:
        grown = False
        for j in joints:
            if j.joint_type == "fixed" and (j.parent_link in group) != (j.child_link in group):
                group |= {j.parent_link, j.child_link}
                grown = True
    return group


def _moving_links(desc: RobotDescription) -> set[str]:
    """Links below an arm or gripper joint: what the kernel must see move."""
    moving = {j.child_link for j in desc.joints if j.movable and j.role in ("arm", "gripper")}
    grown = True
    while grown:
        grown = False
        for j in desc.joints:
            if j.parent_link in moving and j.child_link not in moving:
                moving.add(j.child_link)
                grown = True
    return moving


def _configurations(desc: RobotDescription, n_random: int) -> list[dict[str, float]]:
    """Zero, each gripper end stop, and random in-limit configurations (fingers too)."""
    movable = [j for j in desc.joints if j.movable and j.role != "base"]
    grip = [j for j in movable if j.role == "gripper"]
    out: list[dict[str, float]] = [{j.name: 0.0 for j in movable}]
    for end in (0, 1):
        out.append({j.name: (j.position_limits[end] if j in grip and j.position_limits
                             else 0.0) for j in movable})
    rng = np.random.default_rng(11)
    for _ in range(n_random):
        out.append({j.name: float(rng.uniform(*(j.position_limits or (-np.pi, np.pi))))
                    for j in movable})
    return out


def _excess_per_geom(robot: Robot, n_random: int = 24) -> dict[str, float]:
    """For each collision geom of a moving body: how far (m) it sticks out of the best
    capsule of its rigid body, worst over the configurations (<= 0: inside)."""
    desc, model = robot.desc, robot.model
    data = mujoco.MjData(model)
    tree = KinematicTree(desc.joints, desc.base_frame)
    capsules = CapsuleSet(desc.collision_geometry, tree)
    base_bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY,
                                 robot.link_to_body[desc.base_frame])
    moving = _moving_links(desc)
    out: dict[str, float] = {}
    for config in _configurations(desc, n_random):
        q = np.zeros(len(tree.movable_names))
        for name, value in config.items():
            q[tree.column(name)] = value
            spec = next(j for j in desc.joints if j.name == name)
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, spec.sim_joint_name)
            data.qpos[model.jnt_qposadr[jid]] = value
        mujoco.mj_kinematics(model, data)
        world_from_base = np.eye(4)
        world_from_base[:3, :3] = data.xmat[base_bid].reshape(3, 3)
        world_from_base[:3, 3] = data.xpos[base_bid]
        start, end = capsules.segments(tree.link_poses(q))
        start = start[0] @ world_from_base[:3, :3].T + world_from_base[:3, 3]
        end = end[0] @ world_from_base[:3, :3].T + world_from_base[:3, 3]
        for link in sorted(moving):
            bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, robot.link_to_body[link])
            group = _rigid_with(list(desc.joints), link)
            mine = [i for i, owner in enumerate(capsules.links) if owner in group]
            for g in range(model.ngeom):
                if model.geom_bodyid[g] != bid or not (model.geom_contype[g]
                                                        or model.geom_conaffinity[g]):
                    continue
                centres, radii = _geom_spheres(model, data, g)
                worst = min((float(np.max(_segment_distance(centres, start[i], end[i]) + radii
                                          - capsules.radius[i])) for i in mine),
                            default=np.inf)
                key = f"{link}/geom{g}"
                out[key] = max(out.get(key, -np.inf), worst)
    return out


def test_every_moving_collision_geom_lies_inside_a_kernel_capsule(robot: Robot) -> None:
    """No exception: the hand's box, its flange and both fingers, at every stroke."""
    excess = _excess_per_geom(robot)
    # Links 1-7 (two geoms on link3 and link5), the hand's box and flange, two fingers.
    assert len(excess) == 13, sorted(excess)
    outside = {k: round(v * 1000, 2) for k, v in excess.items() if v > 1e-6}
    assert outside == {}
    fingers = [k for k in excess if "finger" in k]
    assert len(fingers) == 2 and all(excess[k] < 0 for k in fingers)


def test_the_check_finds_a_finger_capsule_that_does_not_ride_its_joint() -> None:
    """Two ways a finger's capsule could fail to follow the finger, both found:
    hung on the hand (where it is with the finger closed), it is no capsule of the
    finger's own rigid body; and with the finger joint's axis reversed in robot.yaml,
    the kernel's FK slides it the wrong way: inside at stroke 0, 10 cm off at the 5 cm
    stroke (9.5 cm out), which a check at one posture would not see."""
    data = _load("panda_mobile").desc.model_dump()
    [left] = [g for g in data["collision_geometry"] if g["link_name"] == "panda_leftfinger"]
    left["link_name"] = "panda_hand"
    left["origin_xyz_rpy"] = (*left["origin_xyz_rpy"][:2], left["origin_xyz_rpy"][2] + 0.0584,
                              *left["origin_xyz_rpy"][3:])
    on_hand = _excess_per_geom(_load("panda_mobile", RobotDescription.model_validate(data)),
                               n_random=0)
    assert on_hand["panda_leftfinger/geom31"] == np.inf

    data = _load("panda_mobile").desc.model_dump()
    [joint] = [j for j in data["joints"] if j["name"] == "panda_finger_joint1"]
    joint["axis_xyz"] = (0.0, -1.0, 0.0)
    reversed_axis = _excess_per_geom(
        _load("panda_mobile", RobotDescription.model_validate(data)), n_random=0)
    # The box's far corner 11.07 cm from the capsule's segment, less its 1.6 cm radius.
    assert reversed_axis["panda_leftfinger/geom31"] == pytest.approx(0.0947, abs=5e-4)
    assert reversed_axis["panda_rightfinger/geom32"] < 0


def test_the_check_finds_the_elbow_left_out() -> None:
    """The same check on robot.yaml without link3's elbow capsule finds the elbow 5.75 cm
    out (what the model was before): the test above could fail."""
    robot = _load("panda_mobile")
    data = robot.desc.model_dump()
    data["collision_geometry"] = [g for g in data["collision_geometry"]
                                  if not (g["link_name"] == "panda_link3"
                                          and g["origin_xyz_rpy"][2] == 0.0)]
    assert len(data["collision_geometry"]) == len(robot.desc.collision_geometry) - 1
    excess = _excess_per_geom(_load("panda_mobile", RobotDescription.model_validate(data)),
                              n_random=0)
    assert excess["panda_link3/geom22"] == pytest.approx(0.0575, abs=5e-4)
