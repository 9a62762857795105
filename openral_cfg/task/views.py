"""How much of the cameras' images the arm hides: the search's choice of a look posture.

The arm at home, and even in the carry posture, stands in front of the detection camera
and the depth camera on this robot's mast: a mug on the back counter showed 145 of its 329
pixels from home (the detector wants 150) and was never found. A search view therefore
puts the arm where it hides the least of both images, judged from what the task knows
without rendering: the kernel's capsules (the robot's collision model) projected through
each camera's pinhole at its mount (base frame, from /tf_static).

The estimate paints the capsules on a grid a quarter of the image's resolution
(perception/self_occlusion.py) and returns the covered fraction of each image; only
comparisons between postures are made of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from openral_cfg.geometry import Pinhole
from openral_cfg.perception.self_occlusion import paint_capsules


@dataclass(frozen=True)
class ViewCamera:
    """A camera the arm should keep out of: its optical frame in the base frame
    (REP-103: z forward, x right, y down) and its intrinsics."""

    sensor_id: str
    base_from_optical: np.ndarray  # (4, 4)
    k: Pinhole


def hidden_fraction(start: np.ndarray, end: np.ndarray, radius: np.ndarray,
                    camera: ViewCamera) -> float:
    """The fraction of ``camera``'s image the capsules (segments ``start``/``end`` (G, 3)
    in the base frame, radii (G,)) cover."""
    raster = paint_capsules(start, end, radius, np.linalg.inv(camera.base_from_optical),
                            camera.k)
    return float(raster.mask.mean())


def look_targets(front_m: float, back_m: float, half_width_m: float,
                 heights_m: tuple[float, ...]) -> list[tuple[float, float, float]]:
    """Pad-centre targets (base frame, hand pointing down) over the base's own footprint,
    the space the robot stands in, at each height: a 4 x 5 grid over the middle three
    quarters of the footprint, nearest the footprint's centre first."""
    xs = np.linspace(-0.75 * back_m, 0.75 * front_m, 4)
    ys = np.linspace(-0.75 * half_width_m, 0.75 * half_width_m, 5)
    cx = (front_m - back_m) / 2
    grid = sorted(((float(x), float(y)) for x in xs for y in ys),
                  key=lambda p: ((p[0] - cx) ** 2 + p[1] ** 2, p))
    return [(x, y, z) for z in heights_m for x, y in grid]
