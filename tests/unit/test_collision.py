"""Segment/capsule/voxel distances against brute force."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from openral_cfg.model.collision import (
    capsule_pair_clearance,
    capsules_vs_cells,
    capsules_vs_grid,
    point_segment_distance_sq,
    segment_box_distance_sq,
    segment_distance,
    self_collision_pairs,
)

coord = st.floats(-2.0, 2.0, allow_nan=False, width=64)
point = arrays(np.float64, (3,), elements=coord)
SAMPLES = np.linspace(0.0, 1.0, 2001)


def _brute(p1, q1, p2, q2) -> float:
    """Dense samples on the first segment, exact projection onto the second."""
    pts = p1 + SAMPLES[:, None] * (q1 - p1)
    return float(np.sqrt(point_segment_distance_sq(pts, p2, q2).min()))


@settings(max_examples=300, deadline=None)
@given(point, point, point, point, st.sampled_from(["free", "point1", "point2", "parallel"]))
def test_segment_distance_matches_brute_force(p1, q1, p2, q2, case) -> None:
    if case == "point1":
        q1 = p1.copy()
    elif case == "point2":
        q2 = p2.copy()
    elif case == "parallel":
        q2 = p2 + 0.7 * (q1 - p1)
    d = float(segment_distance(p1, q1, p2, q2))
    brute = _brute(p1, q1, p2, q2)
    # Analytic is exact up to rounding: never above the sampled minimum, below it by at
    # most the sampling step. Nearly (anti)parallel segments lose a few digits in the
    # closed form (seen: 8e-7 m for segments 1e-6 rad from parallel), so compare at 1 um,
    # three orders below the kernel's millimetre-scale margins.
    tol = 1e-6
    step = np.linalg.norm(q1 - p1) / (len(SAMPLES) - 1)
    assert d <= brute + tol
    assert d >= brute - step - tol
    # Symmetric in the two segments and in each segment's direction.
    assert abs(d - float(segment_distance(p2, q2, p1, q1))) < tol
    assert abs(d - float(segment_distance(q1, p1, q2, p2))) < tol


def test_segment_distance_known_cases() -> None:
    z = np.zeros(3)
    x = np.array([1.0, 0, 0])
    # Crossing segments at distance 0.5 in z.
    a0, a1 = np.array([-1.0, 0, 0]), x
    b0, b1 = np.array([0, -1.0, 0.5]), np.array([0, 1.0, 0.5])
    assert np.isclose(segment_distance(a0, a1, b0, b1), 0.5)
    # Collinear, disjoint: gap of 1.
    assert np.isclose(segment_distance(z, x, 2 * x, 3 * x), 1.0)
    # Both points.
    assert np.isclose(segment_distance(z, z, x, x), 1.0)
    # Broadcasting over a batch.
    batch = segment_distance(np.stack([z, z]), np.stack([x, x]),
                             np.stack([2 * x, 5 * x]), np.stack([3 * x, 6 * x]))
    np.testing.assert_allclose(batch, [1.0, 4.0])


def test_self_collision_pairs_skip_allowed_and_same_link() -> None:
    links = ("a", "b", "c", "a")
    pi, pj = self_collision_pairs(links, (("c", "b"),))
    pairs = {(links[i], links[j]) for i, j in zip(pi, pj, strict=True)}
    assert pairs == {("a", "b"), ("a", "c"), ("b", "a"), ("c", "a")}
    assert all(links[i] != links[j] for i, j in zip(pi, pj, strict=True))


def test_capsule_pair_clearance_subtracts_radii() -> None:
    start = np.array([[[0.0, 0, 0], [1.0, 0, 0]]])
    end = np.array([[[0.0, 0, 1], [1.0, 0, 1]]])
    c = capsule_pair_clearance(start, end, np.array([0.2, 0.3]), np.array([0]), np.array([1]))
    np.testing.assert_allclose(c, [[0.5]])


def _brute_grid(start, end, radius, occ, origin, res, margin):
    half = 0.5 * np.sqrt(3) * res
    cells = np.argwhere(occ)
    centres = origin + (cells + 0.5) * res
    best = None
    for g in range(len(radius)):
        d = np.sqrt(point_segment_distance_sq(centres, start[g], end[g]))
        hit = d < radius[g] + margin + half
        if hit.any():
            m = int(np.argmin(np.where(hit, d, np.inf)))
            c = d[m] - radius[g] - half
            if best is None or c < best[1]:
                best = (tuple(cells[m]), c)
    return best


def _random_scene(seed: int, res: float, shape: tuple[int, int, int], density: float,
                  most: int):
    """A seeded grid of occupied cells and 1 to ``most`` - 1 capsules in and around it."""
    rng = np.random.default_rng(seed)
    occ = (rng.random(shape) < density).astype(np.uint8)
    origin = rng.uniform(-0.3, 0.0, 3)
    extent = np.array(occ.shape) * res
    g = int(rng.integers(1, most))
    start = origin + rng.uniform(-0.2, 1.2, (g, 3)) * extent
    end = start + rng.normal(0, 0.1, (g, 3))
    radius = rng.uniform(0.01, 0.08, g)
    return occ, origin, start, end, radius


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.02, 0.1), st.floats(0.0, 0.05))
def test_capsules_vs_grid_matches_brute_force(seed, res, margin) -> None:
    occ, origin, start, end, radius = _random_scene(seed, res, (12, 10, 9), 0.05, 5)
    hit = capsules_vs_grid(start, end, radius, occ, origin, res, margin)
    brute = _brute_grid(start, end, radius, occ, origin, res, margin)
    if brute is None:
        assert hit is None
    else:
        assert hit is not None
        assert abs(hit.clearance_m - brute[1]) < 1e-9
        assert hit.clearance_m < margin


def test_capsules_vs_grid_touching_rule() -> None:
    """Collision iff dist(segment, centre) < r + margin + half diagonal."""
    res = 0.1
    occ = np.zeros((5, 5, 5), np.uint8)
    occ[2, 2, 2] = 1  # centre at (0.25, 0.25, 0.25) with origin 0
    half = 0.5 * np.sqrt(3) * res
    r, margin = 0.05, 0.02
    reach = r + margin + half
    for gap, expect in ((reach - 1e-6, True), (reach + 1e-6, False)):
        a = np.array([[0.25 + gap, 0.0, 0.25]])
        b = np.array([[0.25 + gap, 0.5, 0.25]])
        hit = capsules_vs_grid(a, b, np.array([r]), occ, np.zeros(3), res, margin)
        assert (hit is not None) == expect
        if hit is not None:
            assert hit.cell == (2, 2, 2)


def test_capsules_outside_grid_are_clear() -> None:
    occ = np.ones((4, 4, 4), np.uint8)
    a = np.array([[10.0, 10.0, 10.0]])
    assert capsules_vs_grid(a, a + 0.1, np.array([0.05]), occ, np.zeros(3), 0.05, 0.02) is None


def _brute_cubes(start, end, radius, occ, origin, res, n=4001):
    """Least (clearance, cell, capsule) to the occupied cubes: dense samples on each
    segment, each sample's exact distance to each cube (clamping)."""
    lo = origin + np.argwhere(occ) * res
    t = np.linspace(0.0, 1.0, n)
    best = (np.inf, None, None)
    for g in range(len(radius)):
        pts = start[g] + t[:, None] * (end[g] - start[g])
        gap = np.maximum(np.maximum(lo[:, None, :] - pts, 0.0), pts - (lo[:, None, :] + res))
        d = np.sqrt(np.einsum("cni,cni->cn", gap, gap)).min(axis=1)
        m = int(np.argmin(d))
        if d[m] - radius[g] < best[0]:
            best = (float(d[m] - radius[g]), tuple(np.argwhere(occ)[m]), g)
    return best


@settings(max_examples=120, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.02, 0.1), st.floats(0.0, 0.05))
def test_capsules_vs_cells_is_the_distance_to_the_cubes(seed, res, margin) -> None:
    occ, origin, start, end, radius = _random_scene(seed, res, (8, 7, 6), 0.06, 4)
    if seed % 7 == 0:
        end[0] = start[0]  # a sphere
    hit = capsules_vs_cells(start, end, radius, occ, origin, res, margin)
    coarse = capsules_vs_grid(start, end, radius, occ, origin, res, margin)
    if not occ.any():
        assert hit is None and coarse is None
        return
    brute, _, _ = _brute_cubes(start, end, radius, occ, origin, res)
    # Sampling only overestimates, by at most half a step times the segment's length.
    step = float(np.linalg.norm(end - start, axis=1).max()) / 4000
    if brute >= margin + step:
        assert hit is None
    elif brute < margin - step:
        assert hit is not None
    if hit is not None:
        assert hit.clearance_m < margin
        assert brute - step - 1e-12 <= hit.clearance_m <= brute + 1e-12
        assert occ[hit.cell] == 1
        # Never below the kernel's conservative rule, which then hits as well.
        assert coarse is not None and hit.clearance_m >= coarse.clearance_m - 1e-12


def test_capsules_vs_cells_touching_rule_at_a_face_and_at_an_edge() -> None:
    """Beside a face: a hit iff the gap to the face is below r + margin, where the
    kernel's rule already hits 1 − 1/√3 of the half diagonal further out. Beyond an
    edge, diagonally: the gap to the edge."""
    res, r, margin = 0.05, 0.02, 0.025
    occ = np.zeros((5, 5, 5), np.uint8)
    occ[2, 2, 2] = 1  # the cube [0.10, 0.15]^3 with origin 0
    face_x = 0.15
    for gap, expect in ((r + margin - 1e-6, True), (r + margin + 1e-6, False)):
        a = np.array([[face_x + gap, 0.11, 0.0]])
        b = np.array([[face_x + gap, 0.11, 0.25]])
        hit = capsules_vs_cells(a, b, np.array([r]), occ, np.zeros(3), res, margin)
        assert (hit is not None) == expect
        if hit is not None:
            assert hit.cell == (2, 2, 2)
            assert hit.clearance_m == pytest.approx(gap - r, abs=1e-12)
        assert capsules_vs_grid(a, b, np.array([r]), occ, np.zeros(3), res, margin) is not None
    # A vertical segment off the cube's (+x, +y) edge, 3 cm from it along the diagonal.
    off = 0.03 / np.sqrt(2.0)
    a = np.array([[0.15 + off, 0.15 + off, 0.0]])
    b = a + np.array([0.0, 0.0, 0.3])
    hit = capsules_vs_cells(a, b, np.array([r]), occ, np.zeros(3), res, 0.05)
    assert hit is not None and hit.clearance_m == pytest.approx(0.03 - r, abs=1e-12)


def test_segment_box_distance_is_exact_where_it_is_known() -> None:
    lo, hi = np.array([[0.0, 0.0, 0.0]]), np.array([[1.0, 1.0, 1.0]])
    # Through the box: 0. Parallel above it: 0.5. A point off a corner: sqrt(3).
    cases = [((-1.0, 0.5, 0.5), (2.0, 0.5, 0.5), 0.0),
             ((-1.0, 0.5, 1.5), (2.0, 0.5, 1.5), 0.5),
             ((2.0, 2.0, 2.0), (2.0, 2.0, 2.0), np.sqrt(3.0)),
             ((3.0, -1.0, 0.5), (-1.0, 3.0, 0.5), 0.0),  # across a vertical edge, inside
             ((3.0, 0.0, 0.5), (0.0, 3.0, 0.5), np.sqrt(0.5))]  # past the edge (1, 1)
    for a, b, want in cases:
        got = segment_box_distance_sq(np.array(a), np.array(b), lo, hi)
        assert float(np.sqrt(got[0])) == pytest.approx(want, abs=1e-12)
