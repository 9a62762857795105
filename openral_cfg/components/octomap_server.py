"""octomap_server: integrates depth point clouds into a pyoctomap OcTree in the map frame.

Per cloud on ``cloud_topic`` (optical frame): T_map_from_optical is looked up in TF AT
THE CLOUD'S STAMP, the points go to the map frame, and ``OcTree.insertPointCloud`` casts
a ray from the sensor origin (the optical frame's origin in map) to every point: cells
along the ray are updated as misses (free space is cleared), the end cell as a hit;
rays longer than ``max_range_m`` are truncated and their end is not marked occupied.
A cloud whose pose TF cannot give is dropped (counted in ``dropped``), never inserted
with a pose from another moment.

Speckle filter (``speckle_filter``): after each insertion, an occupied finest-level leaf
with no occupied leaf among its 26 neighbours is an isolated return (depth noise at
silhouette edges, a single stray ray) that would become a phantom voxel for the lifter
and the kernel. Its log-odds is reset to 0 (p = 0.5, below the occupancy threshold):
the cell is no longer occupied, but it is not declared free either, and real geometry
that keeps being hit reappears as soon as it has an occupied neighbour. Neighbour tests
are vectorised over integer cell keys.

Publishes an ``OctreeHandle`` on ``octree_topic`` after every tick that inserted a cloud,
and the octree projected to the floor (``OccupancyGrid``, perception/projected_map.py) on
``projected_map_topic`` with the first update and then at most every
``projected_period_s`` of the clouds' stamps (sim time: the run stays deterministic).
Its extent is the octree's known extent (``getMetricMin/Max``), its z range the band.
"""

from __future__ import annotations

import time

import numpy as np
import pyoctomap

from openral_cfg.contracts.messages import OccupancyGrid, OctreeHandle, PointCloud
from openral_cfg.geometry import transform_points
from openral_cfg.kinds.octomap_server import OctomapServerParams
from openral_cfg.perception.projected_map import project_tree
from openral_cfg.perception.voxels import expand_leaves, occupied_leaves
from openral_cfg.runtime.component import Component
from openral_cfg.runtime.tf import TfError

_STEPS = (-1, 0, 1)
_NEIGHBOURS = np.array(
    [(i, j, k) for i in _STEPS for j in _STEPS for k in _STEPS if (i, j, k) != (0, 0, 0)],
    dtype=np.int64,
)


def make_tree(p: OctomapServerParams) -> pyoctomap.OcTree:
    tree = pyoctomap.OcTree(p.resolution)
    tree.setProbHit(p.prob_hit)
    tree.setProbMiss(p.prob_miss)
    tree.setClampingThresMin(p.clamping_min)
    tree.setClampingThresMax(p.clamping_max)
    tree.setOccupancyThres(p.occupancy_threshold)
    return tree


def _encode(keys: np.ndarray) -> np.ndarray:
    """Pack integer cell keys (n, 3), each in [-2^20, 2^20), into sortable int64."""
    k = keys + (1 << 20)
    return (k[:, 0] << 42) | (k[:, 1] << 21) | k[:, 2]


def _keys(centres: np.ndarray, resolution: float) -> np.ndarray:
    return np.floor(centres / resolution).astype(np.int64)


def speckles(centres: np.ndarray, sizes: np.ndarray, resolution: float) -> np.ndarray:
    """Centres of occupied finest leaves without an occupied 26-neighbour. Pruned
    (larger) leaves are never speckles, but count as neighbours through their cells."""
    if centres.shape[0] == 0:
        return np.zeros((0, 3))
    cells = expand_leaves(centres, sizes, resolution)
    table = np.sort(_encode(_keys(cells, resolution)))
    fine = np.rint(sizes / resolution) <= 1
    cand = centres[fine]
    keys = _keys(cand, resolution)
    neigh = _encode((keys[:, None, :] + _NEIGHBOURS[None, :, :]).reshape(-1, 3))
    pos = np.clip(np.searchsorted(table, neigh), 0, table.size - 1)
    has = (table[pos] == neigh).reshape(-1, len(_NEIGHBOURS)).any(axis=1)
    return cand[~has]


class OctomapServer(Component[OctomapServerParams]):
    params_model = OctomapServerParams

    def start(self) -> None:
        self.tree = make_tree(self.params)
        self._clouds = self.ports.subscribe(self.params.cloud_topic)
        self._tf = self.ports.tf_listener()
        self._octree = self.ports.publisher(self.params.octree_topic)
        self._projected = self.ports.publisher(self.params.projected_map_topic)
        self._projected_at: float | None = None
        self.projected_s = 0.0  # wall time spent projecting (the cost, not a decision)
        self.projected_n = 0
        self.n_updates = 0
        self.dropped = 0
        self.speckles_removed = 0
        self.last_stamp: float | None = None

    def insert(self, cloud: PointCloud) -> bool:
        """Integrate one cloud; False (and counted) if TF has no pose at its stamp."""
        p = self.params
        try:
            t_map_from_opt = self._tf.lookup(p.map_frame, cloud.frame_id, cloud.stamp)
        except TfError:
            self.dropped += 1
            return False
        pts = np.asarray(cloud.points, dtype=np.float64).reshape(-1, 3)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        origin = np.ascontiguousarray(t_map_from_opt[:3, 3], dtype=np.float64)
        if pts.shape[0]:
            world = np.ascontiguousarray(transform_points(t_map_from_opt, pts))
            self.tree.insertPointCloud(
                world, origin, max_range=p.max_range_m, discretize=p.discretize
            )
        self._occupied = occupied_leaves(self.tree)
        if p.speckle_filter:
            self.speckles_removed += self._filter_speckles()
        self.n_updates += 1
        self.last_stamp = float(cloud.stamp)
        return True

    def _filter_speckles(self) -> int:
        centres, sizes = self._occupied
        found = speckles(centres, sizes, self.params.resolution)
        for c in found:  # only the (few) speckles themselves are touched one by one
            node = self.tree.search(np.ascontiguousarray(c, dtype=np.float64))
            if node is not None:
                node.setLogOdds(0.0)
        if found.shape[0]:
            self.tree.updateInnerOccupancy()
            # Speckles are finest leaves, so dropping their rows gives the same snapshot
            # a second walk of the tree would.
            keep = ~np.isin(_encode(_keys(centres, self.params.resolution)),
                            _encode(_keys(found, self.params.resolution)))
            self._occupied = (centres[keep], sizes[keep])
        return int(found.shape[0])

    def step(self, t: float) -> None:
        inserted = [c for c in self._clouds.drain() if self.insert(c)]
        if inserted and self.last_stamp is not None:
            centres, sizes = self._occupied
            self._octree.publish(OctreeHandle(
                stamp=self.last_stamp, frame_id=self.params.map_frame,
                resolution=self.params.resolution, tree=self.tree,
                occupied_centres=centres, occupied_sizes=sizes))
            p = self.params
            if self._projected_at is None \
                    or self.last_stamp - self._projected_at >= p.projected_period_s - 1e-9:
                self._projected_at = self.last_stamp
                self._projected.publish(self.project())

    def project(self) -> OccupancyGrid:
        """The tree as it is now, projected to the floor (perception/projected_map.py)."""
        p = self.params
        started = time.perf_counter()
        origin, cells = project_tree(self.tree, p.resolution, p.projected_z_min_m,
                                     p.projected_z_max_m, p.projected_free_z_max_m)
        self.projected_s += time.perf_counter() - started
        self.projected_n += 1
        assert self.last_stamp is not None
        return OccupancyGrid(stamp=self.last_stamp, frame_id=p.map_frame, origin=origin,
                             resolution=p.resolution, cells=cells)
