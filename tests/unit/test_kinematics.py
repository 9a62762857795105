"""FK from robot.yaml JointSpecs against MuJoCo's body frames on robots/panda_mobile."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from panda_mobile_model import LINK_TO_BODY, load_mjcf, load_robot

from openral_cfg.description.models import RobotDescription
from openral_cfg.geometry import make_transform, rot_z
from openral_cfg.model.kinematics import CapsuleSet, KinematicTree


@pytest.fixture(scope="module")
def robot() -> RobotDescription:
    return load_robot()


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return load_mjcf()


def _body_pose(model: mujoco.MjModel, data: mujoco.MjData, body: str) -> np.ndarray:
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
    return make_transform(data.xmat[bid].reshape(3, 3), data.xpos[bid])


def test_fk_matches_mujoco_body_frames(robot: RobotDescription, model: mujoco.MjModel) -> None:
    tree = KinematicTree(robot.joints, robot.base_frame)
    rng = np.random.default_rng(7)
    data = mujoco.MjData(model)
    for _ in range(20):
        q = np.zeros(len(tree.movable_names))
        for spec in robot.joints:
            col = tree.column(spec.name)
            if col is None:
                continue
            lo, hi = spec.position_limits or (-np.pi, np.pi)
            q[col] = rng.uniform(max(lo, -3.0), min(hi, 3.0))
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, spec.sim_joint_name)
            data.qpos[model.jnt_qposadr[jid]] = q[col]
        mujoco.mj_kinematics(model, data)
        poses = tree.link_poses(q)[0]
        t_world_base = _body_pose(model, data, LINK_TO_BODY["base_link"])
        for link, body in LINK_TO_BODY.items():
            expected = np.linalg.inv(t_world_base) @ _body_pose(model, data, body)
            np.testing.assert_allclose(poses[tree.link_index[link]], expected, atol=1e-6,
                                       err_msg=link)


def test_base_joints_walked_backwards(robot: RobotDescription) -> None:
    """Base joints sit above base_link: they place the odom-side origin in base_link and
    leave every arm link where it is."""
    tree = KinematicTree(robot.joints, robot.base_frame)
    q0 = np.zeros(len(tree.movable_names))
    q1 = q0.copy()
    x, y, yaw = (tree.column(n) for n in ("mobilebase0_joint_mobile_forward",
                                          "mobilebase0_joint_mobile_side",
                                          "mobilebase0_joint_mobile_yaw"))
    q1[[x, y, yaw]] = (1.0, -2.0, 0.5)
    p0, p1 = tree.link_poses(np.stack([q0, q1]))
    arm = tree.link_index["panda_link7"]
    np.testing.assert_allclose(p0[arm], p1[arm])
    t_origin_base = make_transform(rot_z(0.5), (1.0, -2.0, 0.0))
    np.testing.assert_allclose(p1[tree.link_index["mobilebase0_origin"]],
                               np.linalg.inv(t_origin_base), atol=1e-12)


def test_batched_equals_single(robot: RobotDescription) -> None:
    tree = KinematicTree(robot.joints, robot.base_frame)
    q = np.random.default_rng(1).uniform(-1, 1, (5, len(tree.movable_names)))
    batch = tree.link_poses(q)
    for i in range(5):
        np.testing.assert_allclose(batch[i], tree.link_poses(q[i])[0])


def test_capsule_segments_follow_links(robot: RobotDescription) -> None:
    tree = KinematicTree(robot.joints, robot.base_frame)
    caps = CapsuleSet(robot.collision_geometry, tree)
    # Links 1-7, the elbow (link3), the forearm housing (link5), the hand, two fingers.
    assert len(caps) == 12
    poses = tree.link_poses(np.zeros(len(tree.movable_names)))
    start, end = caps.segments(poses)
    lengths = np.linalg.norm(end[0] - start[0], axis=1)
    expected = [g.shape.length_m for g in robot.collision_geometry]
    np.testing.assert_allclose(lengths, expected, atol=1e-12)
    # panda_link1's capsule starts 0.2 m below the link origin along its +z.
    l1 = poses[0, tree.link_index["panda_link1"]]
    np.testing.assert_allclose(start[0, 0], l1[:3, 3] - 0.2 * l1[:3, 2], atol=1e-12)


def test_finger_capsules_slide_with_the_finger_joints(robot: RobotDescription) -> None:
    """Each finger's capsule moves by its joint's stroke along the hand's y axis (the left
    finger out along +y, the right along -y); no other capsule moves."""
    tree = KinematicTree(robot.joints, robot.base_frame)
    caps = CapsuleSet(robot.collision_geometry, tree)
    q = np.zeros((2, len(tree.movable_names)))
    q[:, tree.column("panda_joint4")] = -1.5
    q[1, [tree.column("panda_finger_joint1"), tree.column("panda_finger_joint2")]] = (0.05, 0.03)
    poses = tree.link_poses(q)
    start, end = caps.segments(poses)
    hand_y = poses[0, tree.link_index["panda_hand"], :3, 1]
    moved = {"panda_leftfinger": 0.05 * hand_y, "panda_rightfinger": -0.03 * hand_y}
    for i, link in enumerate(caps.links):
        shift = moved.get(link, np.zeros(3))
        np.testing.assert_allclose(start[1, i] - start[0, i], shift, atol=1e-12, err_msg=link)
        np.testing.assert_allclose(end[1, i] - end[0, i], shift, atol=1e-12, err_msg=link)


def test_unreachable_capsule_link_is_an_error(robot: RobotDescription) -> None:
    tree = KinematicTree(robot.joints[:6], robot.base_frame)
    with pytest.raises(ValueError, match="not reachable"):
        CapsuleSet(robot.collision_geometry, tree)


def test_restricted_walk_matches_full(robot: RobotDescription) -> None:
    tree = KinematicTree(robot.joints, robot.base_frame)
    caps = CapsuleSet(robot.collision_geometry, tree)
    q = np.random.default_rng(3).uniform(-1, 1, (2, len(tree.movable_names)))
    full = tree.link_poses(q)
    part = tree.link_poses(q, tree.edges_to(caps.links))
    np.testing.assert_allclose(part[:, caps.link_idx], full[:, caps.link_idx])
    assert np.isnan(part[:, tree.link_index["mobilebase0_origin"]]).all()


def test_selected_joint_transforms_equal_the_full_ones(robot: RobotDescription) -> None:
    """joint_transforms(q, joints): the same transforms as the full call, bit for bit,
    in the order asked (the IK's one-chain FK reads them)."""
    tree = KinematicTree(robot.joints, robot.base_frame)
    q = np.random.default_rng(5).uniform(-1, 1, (3, len(tree.movable_names)))
    full = tree.joint_transforms(q)
    picked = np.array([len(tree.joints) - 1, 0, 3], dtype=np.intp)
    np.testing.assert_array_equal(tree.joint_transforms(q, picked), full[:, picked])
