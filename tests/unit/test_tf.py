"""TfBuffer: lookups through the tree, interpolation, bounded history, error classes."""

from __future__ import annotations

import numpy as np
import pytest

from openral_cfg.contracts.messages import TransformStamped
from openral_cfg.geometry import invert_transform, make_transform, rot_z, rpy_to_matrix
from openral_cfg.runtime.tf import (
    TfBuffer,
    TfConnectivityError,
    TfError,
    TfExtrapolationError,
    TfTreeError,
)


def _tf(stamp: float, parent: str, child: str, rpy=(0.0, 0.0, 0.0), xyz=(0.0, 0.0, 0.0)):
    return TransformStamped(stamp, parent, child, make_transform(rpy_to_matrix(rpy), xyz))


@pytest.fixture
def tree() -> TfBuffer:
    """map -> odom -> base -> {cam, arm -> hand} with distinct rotations everywhere."""
    buf = TfBuffer(history_s=2.0, tolerance_s=0.05)
    for t in (0.0, 1.0):
        buf.set_transform(_tf(t, "map", "odom", (0, 0, 0.1), (1, 0, 0)))
        buf.set_transform(_tf(t, "odom", "base", (0, 0, 0.3 + t), (t, 2, 0)))
        buf.set_transform(_tf(t, "base", "cam", (0.2, -0.4, 1.0), (0.1, 0, 1.2)))
        buf.set_transform(_tf(t, "base", "arm", (0, 0.5, 0), (0, 0, 0.5)))
        buf.set_transform(_tf(t, "arm", "hand", (0.3, 0, 0.2), (0.4, 0, 0)))
    return buf


def test_lookup_through_common_ancestor(tree: TfBuffer) -> None:
    base_cam = make_transform(rpy_to_matrix((0.2, -0.4, 1.0)), (0.1, 0, 1.2))
    base_arm = make_transform(rpy_to_matrix((0, 0.5, 0)), (0, 0, 0.5))
    arm_hand = make_transform(rpy_to_matrix((0.3, 0, 0.2)), (0.4, 0, 0))
    want = invert_transform(base_arm @ arm_hand) @ base_cam  # T_hand_from_cam
    np.testing.assert_allclose(tree.lookup("hand", "cam", 1.0), want, atol=1e-12)
    np.testing.assert_allclose(
        tree.lookup("cam", "hand", 1.0) @ tree.lookup("hand", "cam", 1.0), np.eye(4), atol=1e-12
    )
    np.testing.assert_allclose(tree.lookup("base", "base", 0.5), np.eye(4))


def test_interpolates_translation_and_rotation(tree: TfBuffer) -> None:
    mid = tree.lookup("odom", "base", 0.5)
    np.testing.assert_allclose(mid[:3, 3], [0.5, 2, 0], atol=1e-12)
    np.testing.assert_allclose(mid[:3, :3], rot_z(0.8), atol=1e-12)  # slerp of 0.3 .. 1.3


def test_stamp_older_than_history_raises() -> None:
    buf = TfBuffer(history_s=1.0, tolerance_s=0.05)
    for k in range(31):
        buf.set_transform(_tf(k * 0.1, "odom", "base", xyz=(k, 0, 0)))
    assert buf.can_transform("odom", "base", 2.0)
    with pytest.raises(TfExtrapolationError, match="older"):
        buf.lookup("odom", "base", 1.5)  # dropped: more than 1 s before the newest (3.0)
    assert len(buf._edges["base"].stamps) <= 11  # history is bounded


def test_newer_than_tolerance_raises_never_latest(tree: TfBuffer) -> None:
    np.testing.assert_allclose(tree.lookup("odom", "base", 1.04), tree.lookup("odom", "base", 1.0))
    with pytest.raises(TfExtrapolationError, match="past the newest"):
        tree.lookup("odom", "base", 1.2)
    assert not tree.can_transform("map", "cam", 1.2)


def test_static_transforms_hold_at_all_times() -> None:
    buf = TfBuffer(history_s=1.0)
    buf.set_transform(_tf(5.0, "base", "lidar", xyz=(0, 0, 1)), static=True)
    for stamp in (-100.0, 0.0, 5.0, 1e6):
        np.testing.assert_allclose(buf.lookup("lidar", "base", stamp)[:3, 3], [0, 0, -1])


def test_connectivity_errors(tree: TfBuffer) -> None:
    tree.set_transform(_tf(1.0, "world2", "other"))
    with pytest.raises(TfConnectivityError):
        tree.lookup("map", "other", 1.0)
    with pytest.raises(TfConnectivityError):
        tree.lookup("map", "nowhere", 1.0)
    with pytest.raises(TfConnectivityError):
        tree.lookup("nowhere", "nowhere", 1.0)


def test_error_hierarchy_and_tree_rules(tree: TfBuffer) -> None:
    assert issubclass(TfExtrapolationError, TfError)
    assert issubclass(TfConnectivityError, TfError)
    assert issubclass(TfError, LookupError)
    with pytest.raises(TfTreeError):
        tree.set_transform(_tf(1.0, "map", "cam"))  # cam already has parent base
    with pytest.raises(TfTreeError):
        tree.set_transform(_tf(1.0, "hand", "map"))  # would close a loop
    with pytest.raises(ValueError):
        tree.set_transform(TransformStamped(1.0, "a", "b", np.full((4, 4), np.nan)))


def test_out_of_order_and_repeated_stamps() -> None:
    buf = TfBuffer()
    buf.set_transform(_tf(1.0, "a", "b", xyz=(1, 0, 0)))
    buf.set_transform(_tf(0.0, "a", "b", xyz=(0, 0, 0)))
    buf.set_transform(_tf(1.0, "a", "b", xyz=(2, 0, 0)))  # same stamp replaces
    np.testing.assert_allclose(buf.lookup("a", "b", 0.5)[:3, 3], [1, 0, 0])
