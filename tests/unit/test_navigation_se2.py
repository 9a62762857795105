"""The SE(2) lattice planner on the map of seen space (task/navigation.Lattice): it backs
off before it turns, never crosses an unknown cell, and counts the cells under the
robot's own footprint as free."""

from __future__ import annotations

import itertools
import math

import numpy as np

from openral_cfg.task.navigation import (
    Footprint,
    Lattice,
    for_planning,
    plan_se2,
    traversable_mask,
)

RES = 0.05
BODY = Footprint((-0.31, -0.46), (0.30, 0.46), 0.0354)  # margin only: what may not touch
FP = for_planning(BODY, RES)  # + the sweep: what the planner checks at its poses
ORIGIN = np.array([-1.5, -2.0])
NX, NY = 80, 80
X = ORIGIN[0] + (np.arange(NX) + 0.5) * RES
Y = ORIGIN[1] + (np.arange(NY) + 0.5) * RES


def _poses_free(lat: Lattice, path: list[tuple[float, float, float]]) -> bool:
    return all(lat.segment_free(a, b) for a, b in itertools.pairwise(path))


def _dense(path: list[tuple[float, float, float]]) -> list[tuple[float, float, float]]:
    out = []
    for a, b in itertools.pairwise(path):
        assert abs(a[2] - b[2]) < 1e-9 or math.hypot(b[0] - a[0], b[1] - a[1]) < 1e-9, \
            "a step both moves and turns"
        for u in np.linspace(0, 1, 41):
            out.append(tuple(a[k] + u * (b[k] - a[k]) for k in range(3)))
    return out


def test_a_base_at_a_counter_backs_off_before_it_turns() -> None:
    """A counter at x >= 1.4, the base facing it 2 cm short: any turn in place sweeps the
    counter, so the path to a pose facing +y first backs off (x decreases at yaw 0)."""
    cells = np.zeros((NX, NY), dtype=np.int8)
    cells[X >= 1.4, :] = 100
    start, goal = (1.06, 0.0, 0.0), (0.5, 1.0, math.pi / 2)
    lat = Lattice(traversable_mask(cells), ORIGIN, RES, FP)
    assert not lat.pose_free(start[0], start[1], 0.3)  # turning where it stands: blocked
    path = lat.path(start, goal)
    assert path is not None and path[0] == start and path[-1] == pytest_approx(goal)
    first_turn = next(k for k, (a, b) in enumerate(itertools.pairwise(path))
                      if abs(b[2] - a[2]) > 1e-9)
    assert path[first_turn][0] < start[0] - 0.05  # backed off first
    counter = np.array([(x, y) for x in X[X >= 1.4] for y in Y])
    for p in _dense(path):
        assert not BODY.hits(counter, *p).any(), p


def pytest_approx(p: tuple[float, float, float]) -> tuple[float, float, float]:
    import pytest

    return pytest.approx(p, abs=1e-9)  # type: ignore[return-value]


def test_a_path_never_crosses_an_unknown_cell() -> None:
    """Seen free: a band at x < 0 and a band at x > 1; between them unknown except a
    corridor at y in [1.0, 2.0): the path goes round through the corridor, and with the
    corridor unknown there is none."""
    cells = np.full((NX, NY), -1, dtype=np.int8)
    cells[X < 0.0, :] = 0
    cells[X > 1.0, :] = 0
    cells[:, (Y >= 0.9) & (Y < 2.0)] = 0
    start, goal = (-0.7, -1.0, 0.0), (1.6, -1.0, 0.0)
    path = plan_se2(cells, ORIGIN, RES, FP, start, goal)
    assert path is not None
    unknown = np.array([(X[i], Y[j]) for i, j in np.argwhere(cells == -1)])
    for p in _dense(path):
        assert not BODY.hits(unknown, *p).any(), p
    assert max(p[1] for p in path) > 0.9  # through the corridor
    cells[:, (Y >= 0.9) & (Y < 2.0)] = -1
    cells[X < 0.0, :] = 0
    cells[X > 1.0, :] = 0
    cells[(X >= 0.0) & (X <= 1.0), :] = -1
    assert plan_se2(cells, ORIGIN, RES, FP, start, goal) is None


def test_the_cells_under_the_robots_own_footprint_count_as_free() -> None:
    """All unknown but a seen-free patch ahead: without its own cells the base cannot
    leave; with the cells its footprint covers it drives forward onto the patch."""
    cells = np.full((NX, NY), -1, dtype=np.int8)
    cells[(X > 0.2) & (X < 1.4), :][:, (Y > -0.7) & (Y < 0.7)] = 0
    patch = np.zeros((NX, NY), dtype=bool)
    patch[np.ix_((X > 0.2) & (X < 1.4), (Y > -0.7) & (Y < 0.7))] = True
    cells[patch] = 0
    start, goal = (0.0, 0.0, 0.0), (0.9, 0.0, 0.0)
    assert plan_se2(cells, ORIGIN, RES, FP, start, goal) is None
    own = np.zeros((NX, NY), dtype=bool)
    gx, gy = np.meshgrid(X, Y, indexing="ij")
    pts = np.stack([gx.ravel(), gy.ravel()], axis=1)
    own.ravel()[FP.hits(pts, *start)] = True  # the grown footprint where it stands
    path = plan_se2(cells, ORIGIN, RES, FP, start, goal, own=own)
    assert path is not None and path[-1] == pytest_approx(goal)
    # Own cells never override a cell seen occupied.
    cells[np.argmin(np.abs(X - 0.5)), np.argmin(np.abs(Y - 0.0))] = 100
    assert plan_se2(cells, ORIGIN, RES, FP, start, goal, own=own) is None
