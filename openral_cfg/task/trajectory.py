"""Joint-space trajectories that respect the joint and speed limits by construction.

A trajectory is a list of full configurations; consecutive ones are joined by straight
joint-space segments whose duration makes every joint move at most ``speed_fraction`` of
its velocity limit. ``sample(t)`` is therefore never faster than that fraction, and the
kernel's per-period bound (velocity limit x max_joint_speed_factor) is respected when
``speed_fraction`` is below the kernel's factor. Waypoints are clamped inside the joint
limits before timing, so no sample lies outside them either.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Limits:
    lo: np.ndarray  # (n,) -inf where unlimited
    hi: np.ndarray
    vmax: np.ndarray  # (n,) velocity limits (> 0)


@dataclass(frozen=True)
class Trajectory:
    t0: float
    times: np.ndarray  # (W,) absolute sim times, times[0] == t0
    rows: np.ndarray  # (W, n)

    @property
    def end(self) -> float:
        return float(self.times[-1])

    def sample(self, t: float) -> np.ndarray:
        if t <= self.times[0]:
            return self.rows[0].copy()
        if t >= self.times[-1]:
            return self.rows[-1].copy()
        k = int(np.searchsorted(self.times, t, side="right"))
        t0, t1 = self.times[k - 1], self.times[k]
        u = (t - t0) / (t1 - t0)
        return self.rows[k - 1] + u * (self.rows[k] - self.rows[k - 1])


def timed(t0: float, waypoints: list[np.ndarray], limits: Limits, speed_fraction: float,
          min_segment_s: float = 0.05, min_total_s: float = 0.0) -> Trajectory:
    """Time a waypoint list (the first is the current target) under the speed bound;
    ``min_total_s`` stretches it (slower is always within the bound)."""
    rows = [np.clip(np.asarray(w, dtype=float), limits.lo, limits.hi) for w in waypoints]
    vmax = limits.vmax * speed_fraction
    times = [t0]
    for a, b in itertools.pairwise(rows):
        dt = float(np.max(np.abs(b - a) / vmax)) if len(a) else 0.0
        times.append(times[-1] + max(dt, min_segment_s))
    arr = np.array(times)
    total = arr[-1] - t0
    if total < min_total_s and total > 0:
        arr = t0 + (arr - t0) * (min_total_s / total)
    return Trajectory(t0=t0, times=arr, rows=np.stack(rows))
