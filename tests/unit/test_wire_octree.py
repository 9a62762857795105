"""What "the same octree" means after OctoMap's binary round trip: the same occupied
cells. The binary keeps occupied/free only, so eight occupied children whose log-odds
differed in the sender's tree arrive equal and the reader prunes them into one leaf."""

from __future__ import annotations

import numpy as np
import pyoctomap

from openral_cfg.contracts.messages import OctreeHandle
from openral_cfg.perception.voxels import occupied_leaves
from openral_cfg.wire import convert as wire

RES = 0.05
BLOCK = np.array([[x, y, z] for x in (1.025, 1.075) for y in (0.025, 0.075)
                  for z in (0.925, 0.975)])


def _handle(centres: np.ndarray, sizes: np.ndarray) -> OctreeHandle:
    return OctreeHandle(stamp=1.0, frame_id="map", resolution=RES, tree=None,
                        occupied_centres=centres, occupied_sizes=sizes)


def test_a_real_unpruned_block_and_its_pruned_leaf_are_the_same_occupied_space() -> None:
    tree = pyoctomap.OcTree(RES)
    for n, p in enumerate(BLOCK):  # all occupied, each with a different log-odds
        for _ in range(n + 2):
            tree.updateNode(p, True)
    centres, sizes = occupied_leaves(tree)
    assert len(sizes) == 8 and np.allclose(sizes, RES)  # not pruned: the values differ
    pruned = _handle(np.array([[1.05, 0.05, 0.95]]), np.array([2 * RES]))
    assert wire._same_leaves(_handle(centres, sizes), pruned, "octree") == []


def test_a_missing_or_moved_cell_is_a_difference() -> None:
    sent = _handle(BLOCK, np.full(8, RES))
    missing = _handle(BLOCK[:7], np.full(7, RES))
    moved = _handle(BLOCK + [RES, 0.0, 0.0] * (np.arange(8)[:, None] == 0), np.full(8, RES))
    assert wire._same_leaves(sent, missing, "octree") == [
        "octree: occupied cells differ (8 vs 7)"]
    assert wire._same_leaves(sent, moved, "octree") == [
        "octree: occupied cells differ (8 vs 8)"]
