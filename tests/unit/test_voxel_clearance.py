"""The plan's compiled voxel clearance (task/voxel_clearance.py) against the numpy rules
the safety kernel calls (model/collision.py): the same clearance, capsule by capsule and
cell by cell, on random grids, capsules, margins and cell heights."""

from __future__ import annotations

import math

import numpy as np
import pytest

from openral_cfg.model.collision import capsules_vs_cells, capsules_vs_grid
from openral_cfg.task import voxel_clearance

RES = 0.05


def _scene(rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    occ = (rng.random((16, 14, 10)) < 0.12).astype(np.uint8)
    origin = rng.uniform(-0.5, 0.5, 3)
    g = int(rng.integers(1, 7))
    start = origin + rng.uniform(-0.1, 0.9, (g, 3))
    end = start + rng.normal(0.0, 0.15, (g, 3))
    if g > 2:
        end[0] = start[0]  # a point capsule (a sphere) too
    radius = rng.uniform(0.01, 0.1, g)
    return occ, origin, start, end, radius


def _value(hit: object) -> float:
    return math.inf if hit is None else hit.clearance_m  # type: ignore[attr-defined]


def test_the_compiled_grid_rule_is_capsules_vs_grid() -> None:
    rng = np.random.default_rng(21)
    found = 0
    for _ in range(300):
        occ, origin, start, end, radius = _scene(rng)
        margin = float(rng.uniform(0.0, 0.08))
        want = _value(capsules_vs_grid(start, end, radius, occ, origin, RES, margin))
        got = voxel_clearance.grid_clearance(start, end, radius, occ, origin, RES, margin)
        assert got == pytest.approx(want, abs=1e-12) if math.isfinite(want) else got == want
        found += math.isfinite(want)
    assert 60 <= found <= 290  # both outcomes are exercised


@pytest.mark.parametrize("with_heights", [False, True])
def test_the_compiled_cells_rule_is_capsules_vs_cells(with_heights: bool) -> None:
    rng = np.random.default_rng(22 + with_heights)
    found = 0
    for _ in range(300):
        occ, origin, start, end, radius = _scene(rng)
        margin = float(rng.uniform(0.0, 0.08))
        heights = rng.uniform(0.002, RES, occ.shape)
        want = _value(capsules_vs_cells(start, end, radius, occ, origin, RES, margin,
                                        heights if with_heights else None))
        # Without heights, capsules_vs_cells' whole cubes: a height of RES everywhere.
        got = voxel_clearance.cells_clearance(start, end, radius, occ, origin, RES, margin,
                                              heights if with_heights
                                              else np.full(occ.shape, RES))
        assert got == pytest.approx(want, abs=1e-12) if math.isfinite(want) else got == want
        found += math.isfinite(want)
    assert 60 <= found <= 290
