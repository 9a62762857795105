"""perception/object_geometry.py on synthetic surfaces: the support, the segmentation
and the oriented box (the sim test judges real renders against MuJoCo's geoms)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from openral_cfg.geometry import oriented_box_aabb
from openral_cfg.perception.object_geometry import (
    GeometryConfig,
    fit_box,
    select_object,
    wrap_axis,
)

STEP = 0.004  # sample spacing, metres


def grid(x0: float, x1: float, y0: float, y1: float, z: float) -> np.ndarray:
    xs, ys = np.meshgrid(np.arange(x0, x1, STEP), np.arange(y0, y1, STEP))
    return np.stack([xs.ravel(), ys.ravel(), np.full(xs.size, z)], axis=1)


def box_top(centre: tuple[float, float], length: float, width: float, yaw: float,
            z: float) -> np.ndarray:
    local = grid(-length / 2, length / 2 + 1e-9, -width / 2, width / 2 + 1e-9, z)
    c, s = math.cos(yaw), math.sin(yaw)
    xy = local[:, :2] @ np.array([[c, s], [-s, c]]) + np.asarray(centre)
    return np.column_stack([xy, local[:, 2]])


def scene(yaw: float) -> tuple[np.ndarray, np.ndarray]:
    """A counter at z 0.9, a 16 x 4 x 3 cm bar at (1.6, 0.2) turned by yaw, a can-sized
    block 20 cm beside it, and a wall behind; the lifted centre is 1 cm off."""
    counter = grid(1.3, 2.0, -0.2, 0.6, 0.9)
    bar = box_top((1.6, 0.2), 0.16, 0.04, yaw, 0.93)
    other = box_top((1.6, 0.42), 0.06, 0.06, 0.0, 1.02)
    wall = grid(2.0, 2.004, -0.2, 0.6, 1.2)
    return np.concatenate([counter, bar, other, wall]), np.array([1.61, 0.2, 0.915])


@pytest.mark.parametrize("yaw_deg", [0.0, 30.0, 75.0, -40.0])
def test_a_bar_on_a_counter_is_sized_and_its_axis_found(yaw_deg: float) -> None:
    points, hint = scene(math.radians(yaw_deg))
    found = select_object(points, hint, GeometryConfig())
    assert found is not None
    obj, support = found
    assert support == pytest.approx(0.9, abs=1e-6)
    assert np.all(obj[:, 2] == pytest.approx(0.93))  # neither the block nor the wall
    g = fit_box(obj, support, pixel_m=STEP)
    assert g.size == pytest.approx([0.16 + STEP, 0.04 + STEP, 0.03], abs=STEP)
    assert abs(math.degrees(wrap_axis(g.yaw - math.radians(yaw_deg)))) < 1.0
    assert g.centre == pytest.approx([1.6, 0.2, 0.915], abs=STEP)


def test_nothing_near_the_lift_is_no_geometry() -> None:
    points, _ = scene(0.0)
    assert select_object(points, np.array([1.4, -0.1, 0.95]), GeometryConfig()) is None


def test_the_oriented_box_covers_its_axis_aligned_bounds() -> None:
    assert oriented_box_aabb((0.16, 0.04, 0.03), 0.0) == pytest.approx([0.16, 0.04, 0.03])
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    assert oriented_box_aabb((0.16, 0.04, 0.03), math.radians(30)) == pytest.approx(
        [0.16 * c + 0.04 * s, 0.16 * s + 0.04 * c, 0.03])
    assert oriented_box_aabb((0.16, 0.04, 0.03), math.pi / 2) == pytest.approx(
        [0.04, 0.16, 0.03])


def test_thin_keeps_one_point_per_cell_the_newest_in_order() -> None:
    from openral_cfg.perception.object_geometry import thin

    pts = np.array([[0.0001, 0, 0], [0.01, 0, 0], [0.0009, 0.0001, 0], [0.02, 0, 0]])
    assert thin(pts).tolist() == [[0.01, 0, 0], [0.0009, 0.0001, 0], [0.02, 0, 0]]
