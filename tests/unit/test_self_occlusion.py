"""perception/self_occlusion: the arm's capsules painted into a camera, and the share of an
object's image box they cover in front of it."""

from __future__ import annotations

import numpy as np
import pytest

from openral_cfg.geometry import Pinhole
from openral_cfg.perception.self_occlusion import NEAR_M, paint_capsules

K = Pinhole(320, 240, 200.0, 200.0, 160.0, 120.0)
EYE = np.eye(4)  # the base frame is the optical frame: z ahead


def box(centre: tuple[float, float, float], half: float = 0.04) -> np.ndarray:
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    return np.asarray(centre, dtype=float) + half * signs


def sphere(at: tuple[float, float, float], r: float):
    p = np.array([at], dtype=float)
    return paint_capsules(p, p, np.array([r]), EYE, K)


def test_a_sphere_in_front_covers_the_box_behind_it_and_not_one_in_front_of_it():
    raster = sphere((0.0, 0.0, 0.5), 0.1)  # 80 px across at 0.5 m
    # An 8 cm box 1 m ahead spans 16 px: wholly behind the sphere.
    assert raster.covered_share(box((0.0, 0.0, 1.0)), K) == 1.0
    # The same box at 0.3 m, in front of the sphere's front (0.4 m): nothing covers it.
    assert raster.covered_share(box((0.0, 0.0, 0.3)), K) == 0.0
    # Beside it in the image (0.3 m to the right at 1 m: u = 220 px; the disc ends at 200).
    assert raster.covered_share(box((0.3, 0.0, 1.0)), K) == 0.0


def test_half_a_box_behind_the_edge_of_a_capsule_is_covered_about_half():
    # A vertical capsule whose right edge (x = 0) runs through the box's centre column.
    a, b = np.array([[-0.05, -0.3, 0.5]]), np.array([[-0.05, 0.3, 0.5]])
    raster = paint_capsules(a, b, np.array([0.05]), EYE, K)
    share = raster.covered_share(box((0.0, 0.0, 1.0), half=0.08), K)
    assert share == pytest.approx(0.5, abs=0.1)


def test_depth_is_the_nearest_front_and_nothing_behind_the_camera_is_painted():
    near, far = np.array([[0.0, 0.0, 0.6]]), np.array([[0.0, 0.0, 2.0]])
    raster = paint_capsules(np.vstack([far, near]), np.vstack([far, near]),
                            np.array([0.1, 0.1]), EYE, K)
    i, j = 120 // raster.step, 160 // raster.step
    assert raster.depth[i, j] == pytest.approx(0.5)
    behind = sphere((0.0, 0.0, NEAR_M / 2), 0.1)
    assert not behind.mask.any() and np.isinf(behind.depth).all()
