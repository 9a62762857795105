"""panda_mobile's kernel capsules bound the MJCF's collision geometry, link by link.

The kernel sees the robot only through robot.yaml's capsules: a collision geom of the
simulated arm that sticks out of them is robot the kernel cannot protect (the elbow stuck
out of link3's capsule by 5.8 cm, link5's lower housing by 1.5 cm, before their capsules).
The hand's box ends and the two fingers are the known gap (docs/grab.md says why); the
test pins them, so a change either way shows. Ground truth is
the MJCF itself: every geom with a collision type on an arm body must lie inside one
capsule of its link or of a link bolted to it (fixed joints), to 1 micrometre
(link5's main capsule touches its geom exactly). The geoms are convex, so checking their
defining spheres (capsule ends, sphere) or corners (box) is exact; a cylinder's rims are
sampled every 2 degrees.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from panda_mobile_model import LINK_TO_BODY, load_mjcf, load_robot

from openral_cfg.description.models import RobotDescription
from openral_cfg.model.kinematics import CapsuleSet, KinematicTree

# The arm's links and their MJCF bodies.
ARM_BODIES = {link: body for link, body in LINK_TO_BODY.items()
              if link not in ("base_link", "panda_link0", "panda_link8")}


@pytest.fixture(scope="module")
def robot() -> RobotDescription:
    return load_robot()


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return load_mjcf()


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    u = np.clip(((p - a) @ ab) / max(float(ab @ ab), 1e-18), 0.0, 1.0)
    return np.linalg.norm(p - (a + u[:, None] * ab), axis=1)


def _geom_spheres(model: mujoco.MjModel, g: int) -> tuple[np.ndarray, np.ndarray]:
    """(centres in the body frame, radii): the geom is the convex hull of these spheres
    (points for a box's corners and a cylinder's rims)."""
    kind, size = model.geom_type[g], model.geom_size[g]
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, model.geom_quat[g])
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
    return local @ rot.reshape(3, 3).T + model.geom_pos[g], radii


def _rigid_with(tree_joints: list, link: str) -> set[str]:
    """``link`` and every link joined to it by fixed joints."""
    group, grown = {link}, True
    while grown:
        grown = False
        for j in tree_joints:
            if j.joint_type == "fixed" and (j.parent_link in group) != (j.child_link in group):
                group |= {j.parent_link, j.child_link}
                grown = True
    return group


def _excess_per_geom(robot: RobotDescription, model: mujoco.MjModel) -> dict[str, float]:
    """For each collision geom of an arm body: how far (m) it sticks out of the best
    capsule of its rigid body (<= 0: inside)."""
    tree = KinematicTree(robot.joints, robot.base_frame)
    capsules = CapsuleSet(robot.collision_geometry, tree)
    poses = tree.link_poses(np.zeros(len(tree.movable_names)))[0]
    out: dict[str, float] = {}
    for link, body in ARM_BODIES.items():
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
        link_from_root = np.linalg.inv(poses[tree.link_index[link]])
        group = _rigid_with(list(robot.joints), link)
        mine = []
        for i, owner in enumerate(capsules.links):
            if owner in group:  # the capsule in this link's frame
                t = link_from_root @ poses[tree.link_index[owner]]
                mine.append((t[:3, :3] @ capsules.local_a[i] + t[:3, 3],
                             t[:3, :3] @ capsules.local_b[i] + t[:3, 3], capsules.radius[i]))
        for g in range(model.ngeom):
            if model.geom_bodyid[g] != bid or not (model.geom_contype[g]
                                                    or model.geom_conaffinity[g]):
                continue
            centres, radii = _geom_spheres(model, g)
            out[f"{link}/geom{g}"] = min(
                (float(np.max(_segment_distance(centres, a, b) + radii - r)) for a, b, r in mine),
                default=np.inf)
    return out


def test_every_arm_collision_geom_lies_inside_a_kernel_capsule(
        robot: RobotDescription, model: mujoco.MjModel) -> None:
    excess = _excess_per_geom(robot, model)
    # Links 1-7 (two geoms on link3 and link5), the hand's box and flange, two fingers.
    assert len(excess) == 13, sorted(excess)
    outside = {k: round(v * 1000, 1) for k, v in excess.items() if v > 1e-6}
    assert set(outside) == {"panda_hand/geom28", "panda_leftfinger/geom31",
                            "panda_rightfinger/geom32"}, outside
    assert excess["panda_hand/geom28"] == pytest.approx(0.0250, abs=5e-4)  # the box's ends
    assert excess["panda_hand/geom29"] < 0  # the flange, inside link7's capsule


def test_the_check_finds_the_elbow_left_out(robot: RobotDescription,
                                            model: mujoco.MjModel) -> None:
    """The same check on robot.yaml without link3's elbow capsule finds the elbow 5.75 cm
    out (what the model was before): the test above could fail."""
    data = robot.model_dump()
    data["collision_geometry"] = [g for g in data["collision_geometry"]
                                  if not (g["link_name"] == "panda_link3"
                                          and g["origin_xyz_rpy"][2] == 0.0)]
    assert len(data["collision_geometry"]) == len(robot.collision_geometry) - 1
    excess = _excess_per_geom(RobotDescription.model_validate(data), model)
    assert excess["panda_link3/geom22"] == pytest.approx(0.0575, abs=5e-4)
