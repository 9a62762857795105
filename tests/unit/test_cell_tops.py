"""The cells' heights from the depth points that made them (perception/cell_tops.py), and
the planner's clearance to the lowered boxes (model/collision.capsules_vs_cells)."""

from __future__ import annotations

import numpy as np
import pytest

from openral_cfg.model.collision import capsules_vs_cells
from openral_cfg.perception.cell_tops import PointTops

RES = 0.05


def _yaw(deg: float, xyz=(0.0, 0.0, 0.0)) -> np.ndarray:
    a = np.radians(deg)
    m = np.eye(4)
    m[:2, :2] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
    m[:3, 3] = xyz
    return m


def _counter(z: float, x=(0.0, 0.2), y=(0.0, 0.2), step=0.004) -> np.ndarray:
    """Points of a level surface at height z."""
    xs, ys = np.meshgrid(np.arange(x[0] + 1e-4, x[1], step), np.arange(y[0] + 1e-4, y[1], step))
    return np.column_stack([xs.ravel(), ys.ravel(), np.full(xs.size, z)])


def test_keeps_the_highest_point_of_each_map_cell_over_every_cloud() -> None:
    tops = PointTops.empty(RES).with_points(np.array([[0.01, 0.01, 0.91], [0.02, 0.03, 0.93]]))
    tops = tops.with_points(np.array([[0.04, 0.04, 0.92], [0.06, 0.01, 0.905]]))
    assert len(tops.codes) == 2 and np.all(np.diff(tops.codes) > 0)
    occ = np.zeros((2, 1, 1), np.uint8)
    occ[:] = 1
    h = tops.cell_heights(occ, np.array([0.0, 0.0, 0.9]), RES, np.eye(4), 0.0)
    # The second cloud's 0.92 is lower than the first's 0.93: the first stands.
    assert h[0, 0, 0] == pytest.approx(0.03, abs=1e-12)
    assert h[1, 0, 0] == pytest.approx(0.005, abs=1e-12)


def test_a_counter_on_a_cell_boundary_lowers_its_layer_to_the_margin() -> None:
    """The kitchen's case: a counter top at 0.9001 m fills the layer 0.90-0.95; its cells
    end 1 cm (the margin) above the surface, the layer under it stays whole, and so does
    an occupied cell no point fell into, and every free cell."""
    tops = PointTops.empty(RES).with_points(_counter(0.9001))
    occ = np.zeros((4, 4, 3), np.uint8)  # layers 0.85-0.90, 0.90-0.95, 0.95-1.00
    occ[:, :, 0] = 1
    occ[:, :, 1] = 1
    occ[3, 3, 2] = 1  # occupied, with no point kept
    h = tops.cell_heights(occ, np.array([0.0, 0.0, 0.85]), RES, np.eye(4), 0.01)
    assert h[:, :, 1] == pytest.approx(np.full((4, 4), 0.0101), abs=1e-9)
    assert np.all(h[:, :, 0] == RES)  # no point in it: whole (it is under the surface)
    assert h[3, 3, 2] == RES
    assert np.all(h[:3, :3, 2] == RES)  # free cells are never lowered either


def test_the_grid_may_sit_anywhere_on_the_map_lattice_and_turned() -> None:
    """A grid in the base frame: moved by whole cells its cells are the map's; turned
    about z, each takes the highest point of every map cell its cube overlaps."""
    pts = _counter(0.9001, x=(0.0, 0.4), y=(0.0, 0.4))
    pts = np.vstack([pts, [[0.21, 0.21, 0.94]]])  # one tall point in map cell (4, 4, 18)
    tops = PointTops.empty(RES).with_points(pts)
    occ = np.ones((8, 8, 1), np.uint8)
    moved = _yaw(0.0, (0.1, 0.1, 0.0))  # the base 2 cells along x and y
    h = tops.cell_heights(occ, np.array([-0.1, -0.1, 0.9]), RES, moved, 0.0)
    assert h[4, 4, 0] == pytest.approx(0.04, abs=1e-9)  # the map cell (4, 4)
    assert h[3, 4, 0] == pytest.approx(0.0001, abs=1e-9)
    turned = tops.cell_heights(occ, np.array([0.0, 0.0, 0.9]), RES, _yaw(10.0), 0.0)
    # Every cell whose turned cube overlaps the map cell (4, 4) (by dense samples of the
    # cube) holds its tall point; every cell more than a cell's width from it does not.
    u = np.linspace(0.001, 0.049, 9)
    square = np.stack(np.meshgrid(u, u, indexing="ij"), -1).reshape(-1, 2)
    rot = _yaw(10.0)[:2, :2]
    for i, j in np.argwhere(occ[:, :, 0]):
        xy = (np.array([i, j]) * RES + square) @ rot.T
        inside = np.all((xy >= 0.2) & (xy < 0.25), axis=1)
        centre = (np.array([i + 0.5, j + 0.5]) * RES) @ rot.T
        if inside.any():
            assert turned[i, j, 0] == pytest.approx(0.04, abs=1e-9)
        elif np.abs(centre - 0.225).max() > 2 * RES and np.all((centre > 0.06) & (centre < 0.34)):
            assert turned[i, j, 0] == pytest.approx(0.0001, abs=1e-9)


def test_a_tilted_grid_keeps_its_whole_cubes() -> None:
    tops = PointTops.empty(RES).with_points(_counter(0.9001))
    tilt = np.eye(4)
    a = np.radians(5.0)
    tilt[1:3, 1:3] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
    occ = np.ones((4, 4, 1), np.uint8)
    assert np.all(tops.cell_heights(occ, np.array([0.0, 0.0, 0.9]), RES, tilt, 0.01) == RES)


def test_the_clearance_is_to_the_lowered_box() -> None:
    """A capsule whose underside is 6 cm above the cell's floor: 1 cm from the whole
    cube, 5.5 cm from the box lowered to 0.5 cm; whole heights are the cube itself."""
    occ = np.zeros((3, 3, 3), np.uint8)
    occ[1, 1, 1] = 1  # cube [0.05, 0.10]^3
    r = 0.02
    a, b = np.array([[0.0, 0.075, 0.11 + r]]), np.array([[0.15, 0.075, 0.11 + r]])
    whole = capsules_vs_cells(a, b, np.array([r]), occ, np.zeros(3), RES, 0.05)
    assert whole is not None and whole.clearance_m == pytest.approx(0.01, abs=1e-12)
    heights = np.full(occ.shape, RES)
    heights[1, 1, 1] = 0.005
    low = capsules_vs_cells(a, b, np.array([r]), occ, np.zeros(3), RES, 0.1, heights)
    assert low is not None and low.clearance_m == pytest.approx(0.055, abs=1e-12)
    assert capsules_vs_cells(a, b, np.array([r]), occ, np.zeros(3), RES, 0.05,
                             np.full(occ.shape, RES)).clearance_m == whole.clearance_m
