"""detection.png geometry: lifted centres are projected with the image's own intrinsics."""

from __future__ import annotations

import numpy as np

from openral_cfg.contracts.messages import Detection2D, Detections, Image
from openral_cfg.contracts.report import DetectedObjectReport
from openral_cfg.runner.overlay import project, render_overlay


def _image() -> Image:
    data = np.zeros((240, 320, 3), dtype=np.uint8)
    return Image(stamp=1.0, sensor="cam", frame_id="cam_optical_frame", data=data,
                 fx=200.0, fy=200.0, cx=160.0, cy=120.0)


def test_projection_uses_rep103_optical_axes() -> None:
    img = _image()
    pts = np.array([[0.0, 0.0, 2.0], [0.5, -0.25, 1.0], [0.0, 0.0, -1.0]])
    uv = project(pts, np.eye(4), img)
    np.testing.assert_allclose(uv[0], [160.0, 120.0])
    np.testing.assert_allclose(uv[1], [260.0, 70.0])  # x right, y down
    assert np.isnan(uv[2]).all()  # behind the camera


def test_overlay_marks_the_box_and_the_centre_at_twice_the_size() -> None:
    img = _image()
    det = Detection2D(label="mug", confidence=0.9, bbox_xyxy=(100.0, 50.0, 140.0, 90.0),
                      sensor_id="cam", stamp=1.0, image_width=320, image_height=240)
    obj = DetectedObjectReport(label="mug", xyz=(0.0, 0.0, 2.0), extent=(0.1, 0.1, 0.1),
                               confidence=0.9, frame_id="map", track_id=1, observations=3)
    out = np.asarray(render_overlay(img, Detections(1.0, "cam", (det,)), [obj], np.eye(4)))
    assert out.shape == (480, 640, 3)
    assert tuple(out[140, 200]) == (40, 220, 60)  # left box edge at (100, 70) * 2
    assert tuple(out[240, 320]) == (240, 40, 220)  # centre cross at (cx, cy) * 2
    assert tuple(out[300, 500]) == (0, 0, 0)  # untouched background
