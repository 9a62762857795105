"""OR313's forward kinematics: URDF conventions and the MJCF comparison."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from openral_cfg.description.models import JointSpec
from openral_cfg.lint.kinematics import tree_order
from openral_cfg.lint.pipeline import lint_file
from openral_cfg.model.kinematics import KinematicTree

CASES = Path(__file__).resolve().parent.parent / "cases"


def joint(**fields: object) -> JointSpec:
    base: dict[str, object] = {
        "name": "j",
        "joint_type": "revolute",
        "parent_link": "a",
        "child_link": "b",
        "position_limits": (-3.0, 3.0),
        "velocity_limit": 1.0,
    }
    return JointSpec.model_validate(base | fields)


def joint_transform(spec: JointSpec, q: float) -> np.ndarray:
    """The shared FK's parent -> child transform of one joint at ``q``."""
    tree = KinematicTree((spec,), spec.parent_link)
    return tree.joint_transforms(np.full((1, len(tree.movable_names)), q))[0, 0]


def test_revolute_rotates_after_the_origin() -> None:
    t = joint_transform(joint(origin_xyz=(1.0, 0.0, 0.0), axis_xyz=(0.0, 0.0, 1.0)), math.pi / 2)
    assert np.allclose(t[:3, 3], [1.0, 0.0, 0.0])
    assert np.allclose(t[:3, :3] @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])


def test_origin_rpy_is_fixed_axis_roll_pitch_yaw() -> None:
    t = joint_transform(joint(origin_rpy=(math.pi / 2, 0.0, math.pi / 2)), 0.0)
    # R = Rz(yaw)·Rx(roll): the child's y axis lands on the world z, its x on world y
    assert np.allclose(t[:3, :3] @ [0.0, 1.0, 0.0], [0.0, 0.0, 1.0])
    assert np.allclose(t[:3, :3] @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])


def test_prismatic_translates_along_the_unnormalised_axis() -> None:
    t = joint_transform(
        joint(joint_type="prismatic", axis_xyz=(0.0, 2.0, 0.0), origin_rpy=(0.0, 0.0, math.pi / 2)),
        0.5,
    )
    # the axis is in the joint frame (yawed 90°): +y there is -x in the parent
    assert np.allclose(t[:3, 3], [-0.5, 0.0, 0.0])


def test_fixed_ignores_q() -> None:
    fixed = joint(joint_type="fixed", origin_xyz=(0.0, 0.0, 1.0))
    assert np.allclose(joint_transform(fixed, 1.0), joint_transform(fixed, 0.0))


def test_tree_order_is_depth_first_in_file_order_and_skips_base_joints() -> None:
    joints = (
        joint(name="drive", parent_link="odom", child_link="base_link", role="base"),
        joint(name="b", parent_link="l1", child_link="l2"),
        joint(name="a", parent_link="base_link", child_link="l1"),
        joint(name="c", parent_link="base_link", child_link="l3"),
        joint(name="loop", parent_link="l2", child_link="base_link"),
    )
    assert [joints[i].name for i in tree_order(joints, "base_link")] == ["a", "b", "c"]


@pytest.mark.parametrize(
    ("case", "joint_name", "at"),
    [
        ("kinematics_origin", "joint2", "q = 0"),
        ("kinematics_axis_sign", "joint2", "random configuration"),
        ("kinematics_fixed_link", "tool_joint", "q = 0"),
        ("kinematics_prismatic_axis", "lift_joint", "random configuration"),
        ("kinematics_continuous_rpy", "pan_joint", "q = 0"),
    ],
)
def test_names_the_first_diverging_joint(case: str, joint_name: str, at: str) -> None:
    result = lint_file(CASES / "invalid" / case / "robot.yaml")
    (d,) = [d for d in result.diagnostics if d.code == "OR313"]
    assert d.message.startswith(f"joint '{joint_name}'") and at in d.message


def test_mobile_base_joints_are_left_out() -> None:
    result = lint_file(CASES / "valid" / "mobile_base" / "robot.yaml")
    assert "OR313" not in [d.code for d in result.diagnostics]
