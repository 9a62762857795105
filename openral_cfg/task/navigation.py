"""Holonomic base planning on the voxel map: a 2-D obstacle map, the footprint test, A*.

The base footprint is a rectangle in base_link (``min_xy``/``max_xy``) grown by
``margin`` (at least half a cell's diagonal) and by ``sweep``. A pose is free iff no
occupied 2-D cell centre lies inside the grown rectangle at that pose. Why the footprint
never touches an occupied voxel of the obstacle band, between checked poses too: a cell
whose centre is more than half its diagonal outside the rectangle cannot touch it (the
margin), and every pose the base passes through lies within ``sweep`` of a checked pose
(A* checks both ends of each cell-to-cell move, at most a diagonal long; straight
shortcuts are sampled every cell; turns every ``sweep / corner radius`` radians), so
growing the checked rectangle by ``sweep`` covers the poses in between. Cells the voxel
map has never seen are free (OctoMap's view), but a path never leaves the mapped box.

``Lattice`` (below) plans on the map of seen space instead (the octree projected to the
floor, an OccupancyGrid): unknown cells are blocked like occupied ones, x-y-yaw lattice
A* (back off, turn, drive), with the same margin and sweep rule, restated in its doc.
"""

from __future__ import annotations

import heapq
import itertools
import math
from dataclasses import dataclass
from typing import Any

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


# -- SE(2) lattice planning on the map of seen space (issue 17, part 2) ---------------------

def traversable_mask(cells: np.ndarray, own: np.ndarray | None = None) -> np.ndarray:
    """Where the base may be: cells seen free (0 in an OccupancyGrid), and the cells the
    robot itself covers or has covered (``own``: it stands or stood there), unless seen
    occupied. Unknown (-1) and occupied (100) cells are blocked."""
    ok = cells == 0
    if own is not None:
        ok |= own & (cells != 100)
    return ok


def _kernel(fp: Footprint, res: float, yaws: np.ndarray) -> np.ndarray:
    """(k, 2) integer cell offsets whose centres, relative to the centre of the pose's
    cell, lie inside the grown rectangle at any of ``yaws``."""
    m = fp.margin + fp.sweep
    reach = math.ceil(fp.corner_radius() / res) + 1
    d = np.arange(-reach, reach + 1)
    di, dj = np.meshgrid(d, d, indexing="ij")
    pts = np.stack([di.ravel(), dj.ravel()], axis=1)
    xy = pts * res
    inside = np.zeros(len(pts), dtype=bool)
    for yaw in yaws:
        c, s = math.cos(float(yaw)), math.sin(float(yaw))
        lx = xy[:, 0] * c + xy[:, 1] * s
        ly = -xy[:, 0] * s + xy[:, 1] * c
        inside |= ((lx >= fp.min_xy[0] - m) & (lx <= fp.max_xy[0] + m)
                   & (ly >= fp.min_xy[1] - m) & (ly <= fp.max_xy[1] + m))
    return pts[inside]


def _dilate(blocked: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """out[i, j] = any blocked[i + di, j + dj] over the offsets; outside the grid counts
    as blocked (a base pose may not reach past what is mapped)."""
    nx, ny = blocked.shape
    pad = int(np.abs(offsets).max()) if len(offsets) else 0
    big = np.ones((nx + 2 * pad, ny + 2 * pad), dtype=bool)
    big[pad:pad + nx, pad:pad + ny] = blocked
    out = np.zeros((nx, ny), dtype=bool)
    for di, dj in offsets:
        out |= big[pad + di:pad + di + nx, pad + dj:pad + dj + ny]
    return out


Pose = tuple[float, float, float]


class Lattice:
    """x, y, yaw lattice A* (Dijkstra from the start, shared by every goal of one plan)
    over a traversable mask in the map frame.

    States are cell centres at ``n_headings`` headings. Moves: to any of the 8 neighbour
    cells at the same heading (the base is holonomic: forward, back, sideways and the
    diagonals), and one heading step either way in place. Why no pose between two
    checked ones touches a blocked cell (the module doc's rule, restated): a state is free
    iff no blocked cell centre lies inside the footprint grown by ``margin`` (at least half
    a cell's diagonal, so a blocked cell outside it cannot touch the rectangle) and by
    ``sweep``; a translation is at most a cell diagonal long, so every pose on it lies
    within ``res·√½ <= sweep`` of one of its two checked ends; a heading step is checked
    with the union of the footprints at yaws ``sweep / corner radius`` apart over the
    step (a point at most the corner radius from the centre moves at most ``sweep``
    between two of them). The exact start and goal join the lattice by a straight move
    inside their cell and a turn at its centre, sampled the same way. Blocked = not
    traversable: unknown and occupied cells (``traversable_mask``), and everything outside
    the grid. Footprint tests are cached per heading as one dilation of the blocked cells.
    """

    def __init__(self, traversable: np.ndarray, origin_xy: np.ndarray, resolution: float,
                 fp: Footprint, n_headings: int = 16, turn_cost_m_per_rad: float = 0.3):
        self.ok = np.asarray(traversable, dtype=bool)
        self.blocked = ~self.ok
        self.origin = np.asarray(origin_xy, dtype=float)
        self.res = float(resolution)
        self.fp = fp
        self.n = n_headings
        self.dyaw = 2 * math.pi / n_headings
        self.turn_cost = turn_cost_m_per_rad
        self.yaw_step = fp.sweep / fp.corner_radius() if fp.sweep > 0 else 0.05
        self._state: dict[int, np.ndarray] = {}
        self._turn: dict[int, np.ndarray] = {}
        idx = np.argwhere(self.blocked)
        self.points = self.origin + (idx + 0.5) * self.res  # blocked cell centres
        self._reach: tuple[tuple[int, int, int], dict, dict] | None = None

    # -- tests ----------------------------------------------------------------------------
    def state_blocked(self, h: int) -> np.ndarray:
        h %= self.n
        if h not in self._state:
            self._state[h] = _dilate(self.blocked, _kernel(self.fp, self.res,
                                                           np.array([h * self.dyaw])))
        return self._state[h]

    def turn_blocked(self, h: int) -> np.ndarray:
        """Blocked for the heading step h -> h + 1 (and back) at a cell."""
        h %= self.n
        if h not in self._turn:
            k = max(math.ceil(self.dyaw / self.yaw_step), 1)
            yaws = h * self.dyaw + self.dyaw * np.linspace(0.0, 1.0, k + 1)
            self._turn[h] = _dilate(self.blocked, _kernel(self.fp, self.res, yaws))
        return self._turn[h]

    def inside(self, x: float, y: float) -> bool:
        """The grown rectangle at (x, y) lies inside the grid at every yaw."""
        r = self.fp.corner_radius()
        hi = self.origin + np.asarray(self.ok.shape) * self.res
        return bool(self.origin[0] + r <= x <= hi[0] - r and self.origin[1] + r <= y <= hi[1] - r)

    def hits(self, x: float, y: float, yaw: float) -> int:
        """Blocked cell centres inside the grown rectangle at an exact pose, counting the
        grid's outside as blocked."""
        n = int(self.fp.hits(self.points, x, y, yaw).sum()) if len(self.points) else 0
        return n if self.inside(x, y) else n + 1

    def pose_free(self, x: float, y: float, yaw: float) -> bool:
        return self.hits(x, y, yaw) == 0

    def cell(self, x: float, y: float) -> tuple[int, int]:
        i, j = np.floor((np.array([x, y]) - self.origin) / self.res).astype(int)
        return int(i), int(j)

    def centre(self, i: int, j: int) -> tuple[float, float]:
        c = self.origin + (np.array([i, j]) + 0.5) * self.res
        return float(c[0]), float(c[1])

    def _samples(self, p: Pose, q: Pose) -> list[Pose]:
        """Poses along a straight move (same yaw) or a turn in place, sampled as the
        class doc says (every half cell; every yaw_step)."""
        d = math.hypot(q[0] - p[0], q[1] - p[1])
        k = max(math.ceil(d / (self.res / 2)), math.ceil(abs(q[2] - p[2]) / self.yaw_step), 1)
        return [(p[0] + (q[0] - p[0]) * u, p[1] + (q[1] - p[1]) * u, p[2] + (q[2] - p[2]) * u)
                for u in np.linspace(0.0, 1.0, k + 1)]

    def segment_free(self, p: Pose, q: Pose, leaving: bool = False) -> bool:
        """Every sampled pose free; ``leaving``: from a start that already covers blocked
        cells, their count never grows and is 0 at the end (it may leave, never go
        deeper)."""
        if leaving:
            prev = math.inf
            for s in self._samples(p, q):
                n = self.hits(*s)
                if n > prev:
                    return False
                prev = n
            return prev == 0
        return all(self.pose_free(*s) for s in self._samples(p, q))

    # -- search ---------------------------------------------------------------------------
    def _free(self, i: int, j: int, h: int) -> bool:
        nx, ny = self.ok.shape
        return 0 <= i < nx and 0 <= j < ny and not self.state_blocked(h)[i, j]

    def _join(self, pose: Pose, leaving: bool) -> list[tuple[tuple[int, int, int], list[Pose]]]:
        """Lattice states an exact pose joins (its cell's centre, or a neighbour's, at the
        two nearest headings) with the poses of the join: the move at its yaw, then the
        turn. ``leaving``: the join may start inside blocked cells (the start)."""
        x, y, yaw = pose
        ci, cj = self.cell(x, y)
        hf = yaw / self.dyaw
        out = []
        # A start may leave straight toward a cell up to 3 cells away (a base parked within
        # the margin of a counter backs out first); a goal joins its own cell or a neighbour.
        r = 3 if leaving else 1
        near = sorted(((di, dj) for di in range(-r, r + 1) for dj in range(-r, r + 1)),
                      key=lambda d: (d[0] ** 2 + d[1] ** 2, d))
        for h in sorted({math.floor(hf), math.ceil(hf)}, key=lambda v: abs(v - hf)):
            for di, dj in near:
                i, j = ci + di, cj + dj
                if not self._free(i, j, h):
                    continue
                cx, cy = self.centre(i, j)
                a, b = (x, y, yaw), (cx, cy, yaw)
                c = (cx, cy, h * self.dyaw)
                if self.segment_free(a, b, leaving) and self.segment_free(b, c):
                    out.append(((i, j, h), [a, b, c]))
                    break
        return out

    def reach(self, start: Pose) -> bool:
        """Dijkstra over the lattice from the exact start (cached); False if the start
        joins no free state."""
        key = (round(start[0], 9), round(start[1], 9), round(start[2], 9))
        if self._reach is not None and self._reach[0] == key:
            return bool(self._reach[1])
        cost: dict[tuple[int, int, int], float] = {}
        came: dict[tuple[int, int, int], Any] = {}
        heap: list[tuple[float, tuple[int, int, int]]] = []
        for state, poses in self._join(start, leaving=True):
            g = math.hypot(poses[1][0] - poses[0][0], poses[1][1] - poses[0][1]) \
                + self.turn_cost * abs(poses[2][2] - poses[1][2])
            if g < cost.get(state, math.inf):
                cost[state], came[state] = g, ("start", poses)
                heapq.heappush(heap, (g, state))
        done: set[tuple[int, int, int]] = set()
        steps = [(di, dj) for di in (-1, 0, 1) for dj in (-1, 0, 1) if di or dj]
        while heap:
            g, s = heapq.heappop(heap)
            if s in done:
                continue
            done.add(s)
            i, j, h = s
            for di, dj in steps:
                t = (i + di, j + dj, h)
                if t in done or not self._free(*t):
                    continue
                gt = g + self.res * math.hypot(di, dj)
                if gt < cost.get(t, math.inf):
                    cost[t], came[t] = gt, s
                    heapq.heappush(heap, (gt, t))
            for dh in (-1, 1):
                hn = (h + dh) % self.n
                # The step h -> h+1 and h+1 -> h sweep the same yaws.
                if self.turn_blocked(h if dh == 1 else hn)[i, j]:
                    continue
                t = (i, j, hn)
                if t in done:
                    continue
                gt = g + self.turn_cost * self.dyaw
                if gt < cost.get(t, math.inf):
                    cost[t], came[t] = gt, s
                    heapq.heappush(heap, (gt, t))
        self._reach = (key, cost, came)
        return bool(cost)

    def path(self, start: Pose, goal: Pose) -> list[Pose] | None:
        """Poses from the exact start to the exact goal, each consecutive pair a straight
        move at one yaw or a turn in place (the base joints are interpolated linearly
        between them, which is exactly what was checked); yaws are continuous (no 2 pi
        jumps). None if the goal joins no reached state."""
        if not self.reach(start):
            return None
        assert self._reach is not None
        _, cost, came = self._reach
        if not self.pose_free(*goal):
            return None
        best = None
        for state, poses in self._join(goal, leaving=False):
            if state in cost and (best is None or cost[state] < cost[best[0]]):
                best = (state, poses)
        if best is None:
            return None
        states = []
        s: Any = best[0]
        while not (isinstance(came[s], tuple) and len(came[s]) == 2 and came[s][0] == "start"):
            states.append(s)
            s = came[s]
        states.append(s)
        states.reverse()
        head = came[states[0]][1]  # exact start, its cell centre, the first heading
        poses: list[Pose] = list(head)
        yaw = poses[-1][2]
        for a, b in itertools.pairwise(states):
            if a[2] != b[2]:
                d = ((b[2] - a[2] + self.n // 2) % self.n) - self.n // 2
                yaw += d * self.dyaw
            x, y = self.centre(b[0], b[1])
            poses.append((x, y, yaw))
        # Into the goal: the goal's join read backwards (its cell centre at the lattice
        # heading, the turn to the goal's yaw, the move to the goal).
        tail = list(reversed(best[1]))  # centre at the lattice heading, at the goal's, goal
        shift = yaw - tail[0][2]  # a multiple of 2 pi: the same heading
        poses += [(p[0], p[1], p[2] + shift) for p in tail[1:]]
        return _compress(self, poses)


def _compress(lat: Lattice, poses: list[Pose]) -> list[Pose]:
    """Drop repeated poses and collinear waypoints, then straight shortcuts at one yaw
    (checked every half cell)."""
    out: list[Pose] = []
    for p in poses:
        if out and abs(p[0] - out[-1][0]) < 1e-12 and abs(p[1] - out[-1][1]) < 1e-12 \
                and abs(p[2] - out[-1][2]) < 1e-12:
            continue
        # A turn in place that goes on (the same spot before and after) is one turn.
        if len(out) >= 2 and all(abs(p[a] - out[-1][a]) < 1e-12 and abs(p[a] - out[-2][a])
                                 < 1e-12 for a in (0, 1)) \
                and (p[2] - out[-1][2]) * (out[-1][2] - out[-2][2]) > 0 \
                and abs(p[2] - out[-2][2]) < 0.9 * math.pi:  # one turn stays the short way
            out[-1] = p
            continue
        out.append(p)
    if len(out) <= 2:
        return out
    res = [out[0]]
    i = 0
    while i < len(out) - 1:
        j = i + 1
        # The longest run of moves at out[i]'s yaw whose straight replacement is free.
        while j + 1 < len(out) and abs(out[j + 1][2] - out[i][2]) < 1e-12 \
                and abs(out[j][2] - out[i][2]) < 1e-12:
            j += 1
        k = j
        while k > i + 1 and not (abs(out[k][2] - out[i][2]) < 1e-12
                                 and lat.segment_free(out[i], out[k])):
            k -= 1
        res.append(out[k])
        i = k
    return res


def plan_se2(cells: np.ndarray, origin_xy: np.ndarray, resolution: float, fp: Footprint,
             start: Pose, goal: Pose, own: np.ndarray | None = None) -> list[Pose] | None:
    """One path on an OccupancyGrid's cells (the Lattice, see its doc)."""
    lat = Lattice(traversable_mask(cells, own), origin_xy, resolution, fp)
    return lat.path(start, goal)
