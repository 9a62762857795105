"""task/views.py: the arm's share of a camera's image, from its capsules, without
rendering (the search's look posture). Synthetic cameras, exact figures."""

from __future__ import annotations

import math

import numpy as np
import pytest

from openral_cfg.geometry import Pinhole
from openral_cfg.task.views import ViewCamera, hidden_fraction, look_targets

K = Pinhole(width=320, height=240, fx=200.0, fy=200.0, cx=160.0, cy=120.0)
AHEAD = ViewCamera("cam", np.eye(4), K)  # optical frame = base frame: looking along +z


def test_a_sphere_ahead_covers_its_disc() -> None:
    """A point capsule of radius 0.1 m, 1 m ahead on the axis: a disc of 20 px radius,
    pi 20^2 / (320 x 240) = 1.64 % of the image, to the coarse grid's resolution."""
    p = np.array([[0.0, 0.0, 1.0]])
    got = hidden_fraction(p, p, np.array([0.1]), AHEAD)
    want = math.pi * 20.0 ** 2 / (320 * 240)
    assert got == pytest.approx(want, rel=0.15)
    # Twice as far: a quarter of the area.
    far = hidden_fraction(2 * p, 2 * p, np.array([0.1]), AHEAD)
    assert far == pytest.approx(want / 4, rel=0.3)


def test_a_capsule_across_the_view_covers_its_band() -> None:
    """A capsule 0.4 m long across the axis, radius 0.1 m, 1 m ahead: a band 80 px long
    and 40 px wide with round ends, (80 x 40 + pi 20^2) / 76800 = 5.8 % (the spheres'
    scallops and the 4 px grid take a few per cent off a band's edges)."""
    got = hidden_fraction(np.array([[-0.2, 0.0, 1.0]]), np.array([[0.2, 0.0, 1.0]]),
                          np.array([0.1]), AHEAD)
    assert got == pytest.approx((80 * 40 + math.pi * 20 ** 2) / 76800, rel=0.1)


def test_what_is_behind_or_beside_the_camera_hides_nothing() -> None:
    behind = np.array([[0.0, 0.0, -1.0]])
    assert hidden_fraction(behind, behind, np.array([0.2]), AHEAD) == 0.0
    beside = np.array([[3.0, 0.0, 1.0]])  # u = 760 px, off the image
    assert hidden_fraction(beside, beside, np.array([0.1]), AHEAD) == 0.0


def test_the_camera_mount_is_applied() -> None:
    """The same sphere seen by a camera turned to look along the base's +x."""
    turn = np.eye(4)
    turn[:3, :3] = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # REP-103
    cam = ViewCamera("cam", turn, K)
    p = np.array([[1.0, 0.0, 0.0]])
    assert hidden_fraction(p, p, np.array([0.1]), cam) == pytest.approx(
        hidden_fraction(np.array([[0.0, 0.0, 1.0]]), np.array([[0.0, 0.0, 1.0]]),
                        np.array([0.1]), AHEAD))
    assert hidden_fraction(-p, -p, np.array([0.1]), cam) == 0.0


def test_the_look_targets_cover_the_middle_of_the_footprint_centre_first() -> None:
    t = look_targets(0.30, 0.31, 0.46, (1.05, 1.2))
    assert len(t) == 40 and {p[2] for p in t[:20]} == {1.05} and {p[2] for p in t[20:]} == {1.2}
    xs, ys = sorted({p[0] for p in t}), sorted({p[1] for p in t})
    assert xs[0] == pytest.approx(-0.2325) and xs[-1] == pytest.approx(0.225)
    assert ys[0] == pytest.approx(-0.345) and ys[-1] == pytest.approx(0.345) and len(ys) == 5
    d = [(x + 0.005) ** 2 + y ** 2 for x, y, _ in t[:20]]
    assert d == sorted(d)
