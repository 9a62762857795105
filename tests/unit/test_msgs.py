"""openral_cfg.msgs: the one typestore, its schema texts, CDR and the numpy helpers."""

from __future__ import annotations

import numpy as np
import pytest
from mcap_ros2._dynamic import generate_dynamic

from openral_cfg import msgs
from openral_cfg import topics as T
from openral_cfg.msgs import convert as cv

PROJECT = ["vision_msgs/msg/Detection2DArray", "vision_msgs/msg/Detection3DArray",
           "vision_msgs/msg/LabelInfo", "octomap_msgs/msg/Octomap",
           "openral_msgs/msg/VoxelGrid", "openral_msgs/msg/LabelledSegmentation",
           "openral_msgs/msg/WorldObjects", "foxglove_msgs/msg/ImageMarkerArray"]


def test_typestore_has_jazzy_and_the_project_types() -> None:
    store = msgs.typestore()
    assert store is msgs.typestore()  # built once
    for name in [*PROJECT, T.IMAGE_MSG, T.TF_MSG, T.CLOCK_MSG, T.MARKER_ARRAY_MSG,
                 T.DIAGNOSTIC_ARRAY_MSG, T.JOINT_TRAJECTORY_MSG, T.CAMERA_INFO_MSG]:
        assert name in store.types, name
    assert set(msgs.project_msg_texts()) >= set(PROJECT)


@pytest.mark.parametrize("name", PROJECT)
def test_schema_text_is_complete_for_an_independent_decoder(name: str) -> None:
    """mcap_ros2 builds a decoder from the schema text alone: every dependency is in it."""
    text = msgs.msgdef(name)
    decoders = generate_dynamic(name, text)  # raises on an unknown nested type
    assert decoders
    nested = {line.split()[0] for line in msgs.project_msg_texts()[name].splitlines()
              if line and not line.startswith("#") and "/" in line.split()[0]}
    for dep in nested:
        assert f"MSG: {dep.rstrip('[]').split('[')[0]}" in text, dep


def test_image_and_cloud_helpers_round_trip_through_cdr() -> None:
    rgb = np.arange(4 * 5 * 3, dtype=np.uint8).reshape(4, 5, 3)
    depth = np.array([[1.5, np.nan], [0.25, 3.0]], dtype=np.float32)
    for arr, enc in ((rgb, "rgb8"), (depth, "32FC1")):
        msg = cv.image_msg(0.02, "cam_optical_frame", arr, enc)
        back = msgs.deserialize(msgs.serialize(msg, T.IMAGE_MSG), T.IMAGE_MSG)
        np.testing.assert_array_equal(cv.image_array(back), arr)
        assert back.header.frame_id == "cam_optical_frame"
        assert cv.from_time(back.header.stamp) == 0.02
    pts = np.array([[0.1, -0.2, 1.5], [3.0, 0.0, 0.5]], dtype=np.float32)
    cloud = msgs.deserialize(msgs.serialize(cv.point_cloud2_msg(1.0, "f", pts),
                                            T.POINT_CLOUD2_MSG), T.POINT_CLOUD2_MSG)
    np.testing.assert_array_equal(cv.point_cloud2_xyz(cloud), pts)


def test_time_is_exact_on_the_tick_grid() -> None:
    for k in (0, 1, 7, 49, 50, 12345, 10**7):
        t = k / 50
        assert cv.from_time(cv.to_time(t)) == t
    assert cv.time_ns(1.5) == 1_500_000_000
    with pytest.raises(ValueError):
        cv.to_time(-1.0)


def test_transform_round_trip() -> None:
    from openral_cfg.geometry import make_transform, rpy_to_matrix

    m = make_transform(rpy_to_matrix((0.3, -1.2, 2.5)), (1.0, -2.0, 0.5))
    np.testing.assert_allclose(cv.transform_matrix(cv.transform_msg(m)), m, atol=1e-12)
