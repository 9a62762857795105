"""Holonomic base planning on the voxel map: a 2-D obstacle map, the footprint test, A*.

The base footprint is a rectangle in base_link (``min_xy``/``max_xy``) grown by
``margin`` (at least half a cell's diagonal) and by ``sweep``. A pose is free iff no
occupied 2-D cell centre lies inside the grown rectangle at that pose. Why the footprint
never touches an occupied voxel of the obstacle band, between checked poses too: a cell
whose centre is more than half its diagonal outside the rectangle cannot touch it (the
margin), and every pose the base passes through lies within ``sweep`` of a checked pose
(A* checks both ends of each cell-to-cell move, at most a diagonal long; straight
shortcuts are sampled every cell; turns every ``sweep / corner radius`` radians), so
growing the checked rectangle by ``sweep`` covers the poses in between. Cells the map
has never seen are free (OctoMap's view), but a path never leaves the mapped box.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ObstacleMap:
    """Occupied cells projected to the floor, in the map frame."""

    origin_xy: np.ndarray  # (2,) min corner
    resolution: float
    occupied: np.ndarray  # (nx, ny) bool
    points: np.ndarray  # (k, 2) centres of the occupied cells (for the footprint test)

    def centre(self, i: int, j: int) -> np.ndarray:
        return self.origin_xy + (np.array([i, j]) + 0.5) * self.resolution

    def contains(self, x: float, y: float) -> bool:
        """True iff (x, y) lies in the mapped box: a base path never leaves it, so a
        pose outside it is unreachable."""
        hi = self.origin_xy + np.asarray(self.occupied.shape) * self.resolution
        return bool(self.origin_xy[0] <= x < hi[0] and self.origin_xy[1] <= y < hi[1])


def obstacle_map(occupancy: np.ndarray, origin: np.ndarray, resolution: float,
                 map_from_grid: np.ndarray, z_min: float, z_max: float) -> ObstacleMap:
    """Occupied voxels whose centres (in the map frame) lie in [z_min, z_max], projected
    onto an xy grid of the same resolution covering the voxel grid's footprint."""
    idx = np.argwhere(occupancy > 0)
    centres = origin + (idx + 0.5) * resolution
    world = centres @ map_from_grid[:3, :3].T + map_from_grid[:3, 3]
    band = world[(world[:, 2] >= z_min) & (world[:, 2] <= z_max)]
    # The mapped region: the grid's corners in the map frame.
    size = np.asarray(occupancy.shape) * resolution
    corners = np.array([[x, y, 0.0] for x in (0, size[0]) for y in (0, size[1])]) + origin
    corners = corners @ map_from_grid[:3, :3].T + map_from_grid[:3, 3]
    lo, hi = corners[:, :2].min(axis=0), corners[:, :2].max(axis=0)
    n = np.maximum(np.ceil((hi - lo) / resolution).astype(int), 1)
    occ = np.zeros((int(n[0]), int(n[1])), dtype=bool)
    if len(band):
        ij = np.floor((band[:, :2] - lo) / resolution).astype(int)
        ij = np.clip(ij, 0, n - 1)
        occ[ij[:, 0], ij[:, 1]] = True
    pts = lo + (np.argwhere(occ) + 0.5) * resolution
    return ObstacleMap(origin_xy=lo, resolution=resolution, occupied=occ, points=pts)


@dataclass(frozen=True)
class Footprint:
    min_xy: tuple[float, float]
    max_xy: tuple[float, float]
    margin: float
    sweep: float = 0.0  # set by the planner: how far the base moves between checked poses

    def corner_radius(self) -> float:
        g = self.margin + self.sweep
        return float(max(np.hypot(x, y) for x in (self.min_xy[0] - g, self.max_xy[0] + g)
                         for y in (self.min_xy[1] - g, self.max_xy[1] + g)))

    def hits(self, points: np.ndarray, x: float, y: float, yaw: float) -> np.ndarray:
        """Which (k, 2) map points lie inside the grown rectangle at pose (x, y, yaw)."""
        c, s = math.cos(yaw), math.sin(yaw)
        rel = points - np.array([x, y])
        local_x = rel[:, 0] * c + rel[:, 1] * s
        local_y = -rel[:, 0] * s + rel[:, 1] * c
        m = self.margin + self.sweep
        return ((local_x >= self.min_xy[0] - m) & (local_x <= self.max_xy[0] + m)
                & (local_y >= self.min_xy[1] - m) & (local_y <= self.max_xy[1] + m))

    def free(self, omap: ObstacleMap, x: float, y: float, yaw: float) -> bool:
        return not bool(self.hits(omap.points, x, y, yaw).any()) if len(omap.points) else True


def for_planning(fp: Footprint, resolution: float) -> Footprint:
    """The footprint the planner checks at a map of this resolution (see module doc)."""
    return Footprint(fp.min_xy, fp.max_xy, fp.margin, sweep=resolution * math.sqrt(0.5))


def _yaw_steps(yaw0: float, yaw1: float, step: float = 0.1) -> np.ndarray:
    d = math.atan2(math.sin(yaw1 - yaw0), math.cos(yaw1 - yaw0))
    k = max(math.ceil(abs(d) / step), 1)
    return yaw0 + d * np.linspace(0.0, 1.0, k + 1)


def plan_base_path(omap: ObstacleMap, fp: Footprint, start: tuple[float, float, float],
                   goal: tuple[float, float, float]) -> list[tuple[float, float, float]] | None:
    """Poses from ``start`` to ``goal`` (x, y, yaw in the map frame): first turn in place
    to the goal's yaw (every intermediate yaw checked), then A* over the map's cells at
    that yaw (8-connected, every visited cell centre checked with the footprint), then the
    exact goal. None if no free path exists."""
    escape: list[tuple[float, float, float]] = []
    if not fp.free(omap, *start):
        found = escape_pose(omap, fp, start)
        if found is None:
            return None
        escape = [start]
        start = found
    sx, sy, syaw = start
    gx, gy, gyaw = goal
    yaw_step = fp.sweep / fp.corner_radius() if fp.sweep > 0 else 0.05
    turn = _yaw_steps(syaw, gyaw, yaw_step)
    for yaw in turn:
        if not fp.free(omap, sx, sy, float(yaw)):
            return None
    # The turn is the short way round, so it may end 2 pi from the goal's heading as given:
    # the path goes on at the heading it turned to (the same pose, no spin).
    gyaw = float(turn[-1])
    if not fp.free(omap, gx, gy, gyaw):
        return None
    res = omap.resolution
    nx, ny = omap.occupied.shape

    def cell(x: float, y: float) -> tuple[int, int]:
        i, j = np.floor((np.array([x, y]) - omap.origin_xy) / res).astype(int)
        return int(np.clip(i, 0, nx - 1)), int(np.clip(j, 0, ny - 1))

    # C-space at the goal yaw: each cell centre tested once, lazily.
    free_cache: dict[tuple[int, int], bool] = {}

    a, b = cell(sx, sy), cell(gx, gy)

    def free(c: tuple[int, int]) -> bool:
        if c == b:
            # The goal's cell: its centre may be blocked where the exact goal (checked
            # above) is not; the move into the goal is checked on its own below.
            return True
        if c not in free_cache:
            p = omap.centre(*c)
            free_cache[c] = fp.free(omap, float(p[0]), float(p[1]), gyaw)
        return free_cache[c]

    came: dict[tuple[int, int], tuple[int, int] | None] = {a: None}
    cost = {a: 0.0}
    heap = [(0.0, a)]
    while heap:
        _, cur = heapq.heappop(heap)
        if cur == b:
            break
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                if di == dj == 0:
                    continue
                nxt = (cur[0] + di, cur[1] + dj)
                if not (0 <= nxt[0] < nx and 0 <= nxt[1] < ny) or not free(nxt):
                    continue
                g = cost[cur] + math.hypot(di, dj)
                if g < cost.get(nxt, math.inf):
                    cost[nxt] = g
                    came[nxt] = cur
                    heapq.heappush(heap, (g + math.hypot(b[0] - nxt[0], b[1] - nxt[1]), nxt))
    if b not in came:
        return None
    cells = []
    c: tuple[int, int] | None = b
    while c is not None:
        cells.append(c)
        c = came[c]
    cells.reverse()
    path = [(sx, sy, float(y)) for y in turn]
    # Interior cells only: the start and goal are exact poses, already checked.
    path += [(float(p[0]), float(p[1]), gyaw) for p in (omap.centre(*c) for c in cells[1:-1])]
    if not _segment_free(omap, fp, path[-1], (gx, gy, gyaw)):
        return None
    path.append((gx, gy, gyaw))
    return escape + _shortcut(omap, fp, path)


def escape_pose(omap: ObstacleMap, fp: Footprint, start: tuple[float, float, float],
                step: float = 0.01, max_m: float = 0.15) -> tuple[float, float, float] | None:
    """A start whose grown footprint already covers occupied cells (a robot parked close
    to a counter: the voxels overstate the surface by up to a cell) may only leave in a
    straight line along which the covered cells never increase, until none, at most
    ``max_m``; the first such direction (8 in the base frame, straight back first). The
    base is then already as close as it is: leaving never brings it closer."""
    x, y, yaw = start
    hits0 = int(fp.hits(omap.points, x, y, yaw).sum())
    for k in (4, 3, 5, 2, 6, 1, 7, 0):  # back, back-left, back-right, ... forward last
        a = yaw + k * math.pi / 4
        prev = hits0
        for i in range(1, round(max_m / step) + 1):
            px, py = x + i * step * math.cos(a), y + i * step * math.sin(a)
            n = int(fp.hits(omap.points, px, py, yaw).sum())
            if n > prev:
                break
            prev = n
            if n == 0:
                return (px, py, yaw)
    return None


def _shortcut(omap: ObstacleMap, fp: Footprint,
              path: list[tuple[float, float, float]]) -> list[tuple[float, float, float]]:
    """Drop waypoints whose straight replacement stays free (checked every cell)."""
    out = [path[0]]
    i = 0
    while i < len(path) - 1:
        j = len(path) - 1
        while j > i + 1 and not _segment_free(omap, fp, path[i], path[j]):
            j -= 1
        out.append(path[j])
        i = j
    return out


def _segment_free(omap: ObstacleMap, fp: Footprint, p: tuple[float, float, float],
                  q: tuple[float, float, float]) -> bool:
    if abs(p[2] - q[2]) > 1e-9:
        return False  # turns are kept where planned
    d = math.hypot(q[0] - p[0], q[1] - p[1])
    k = max(math.ceil(d / (omap.resolution / 2)), 1)
    return all(fp.free(omap, p[0] + (q[0] - p[0]) * u, p[1] + (q[1] - p[1]) * u, p[2])
               for u in np.linspace(0.0, 1.0, k + 1))
