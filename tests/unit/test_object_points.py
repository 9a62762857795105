"""perception/geometry.object_points on a synthetic cloud: the support under a low
object whose lift centres below it."""

from __future__ import annotations

import numpy as np
import pytest

from openral_cfg.perception.geometry import object_points

COUNTER_Z = 0.90


def _cloud() -> np.ndarray:
    """A counter top (1 cm grid, 0.4 m square round (1.7, 0.0)) and a 3.6 cm tall bar,
    19 × 4 cm, lying on it (its top and its front face, 5 mm grid)."""
    g = np.arange(-0.2, 0.2001, 0.01)
    top = np.array([[1.7 + x, y, COUNTER_Z] for x in g for y in g])
    s = np.arange(-0.02, 0.0201, 0.005)
    along = np.arange(-0.095, 0.0951, 0.005)
    bar_top = np.array([[1.7 + x, y, COUNTER_Z + 0.036] for x in s for y in along])
    bar_front = np.array([[1.68, y, z] for y in along
                          for z in np.arange(COUNTER_Z + 0.005, COUNTER_Z + 0.036, 0.005)])
    return np.concatenate([top, bar_top, bar_front])


@pytest.mark.parametrize(("centre_z", "height"), [(0.93, 0.12), (0.86, 0.12), (0.86, 0.085)])
def test_a_low_object_lifted_below_its_support_finds_the_support_under_its_box_top(
        centre_z: float, height: float) -> None:
    """The banana's lift centred at z 0.86 on the 0.90 counter (its voxel box reaches
    into the counter's cells): nothing of the counter lies below the centre, so the
    support is looked for under the box's top (0.86 + 0.12 / 2 = 0.92; 0.9025 for a box
    8.5 cm tall, the counter 2.5 mm under it). It is found at the counter each time, and
    the bar's points above it are the object."""
    found = object_points(_cloud(), np.array([1.7, 0.0, centre_z]),
                          np.array([0.17, 0.20, height]), 0.05)
    assert found is not None
    pts, support = found
    assert support == pytest.approx(COUNTER_Z, abs=1e-9)
    assert pts[:, 2].min() > COUNTER_Z + 0.02
    assert np.ptp(pts[:, 1]) == pytest.approx(0.19, abs=1e-9)


def test_with_no_support_under_the_box_top_either_nothing_is_measured() -> None:
    """A box wholly below the counter's surface has no support: None, not a guess."""
    assert object_points(_cloud(), np.array([1.7, 0.0, 0.80]),
                         np.array([0.17, 0.20, 0.10]), 0.05) is None
