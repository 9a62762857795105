"""The octree projected to the floor (perception/projected_map.py): a tree with known
free and occupied leaves gives exact cell values (-1 unknown, 0 free, 100 occupied)."""

from __future__ import annotations

import numpy as np
import pyoctomap

from openral_cfg.perception.projected_map import FREE, OCCUPIED, UNKNOWN, project_tree

RES = 0.05
LOW = (0.075, 0.125, 0.175, 0.225, 0.275)  # the low slab's cell centres (0.06 .. 0.30)


def _tree() -> pyoctomap.OcTree:
    t = pyoctomap.OcTree(RES)
    return t


def _set(t: pyoctomap.OcTree, x: float, y: float, z: float, occupied: bool) -> None:
    for _ in range(6):  # past the clamping threshold either way
        t.updateNode(np.array([x, y, z]), occupied)


def _grid(t: pyoctomap.OcTree) -> tuple[np.ndarray, np.ndarray]:
    return project_tree(t, RES, 0.06, 1.55, 0.30, lo_xy=np.array([0.0, 0.0]),
                        hi_xy=np.array([0.3, 0.3]))


def _at(origin: np.ndarray, grid: np.ndarray, x: float, y: float) -> int:
    i, j = np.floor((np.array([x, y]) - origin) / RES).astype(int)
    return int(grid[i, j])


def test_cells_are_free_only_where_the_whole_low_slab_was_seen_free() -> None:
    t = _tree()
    for z in LOW:  # column (0.025, 0.025): the whole low slab seen free
        _set(t, 0.025, 0.025, z, False)
    for z in LOW[:-1]:  # column (0.075, 0.025): its top low cell never seen
        _set(t, 0.075, 0.025, z, False)
    for z in LOW:  # column (0.125, 0.025): free low slab, occupied at 1.0 (in the band)
        _set(t, 0.125, 0.025, z, False)
    _set(t, 0.125, 0.025, 1.0, True)
    for z in LOW:  # column (0.175, 0.025): free low slab, occupied at 1.7 (above the band)
        _set(t, 0.175, 0.025, z, False)
    _set(t, 0.175, 0.025, 1.7, True)
    _set(t, 0.225, 0.025, 0.025, True)  # the floor's cell only (below the band): unknown
    origin, grid = _grid(t)
    assert origin.tolist() == [0.0, 0.0] and grid.shape == (6, 6) and grid.dtype == np.int8
    assert _at(origin, grid, 0.025, 0.025) == FREE
    assert _at(origin, grid, 0.075, 0.025) == UNKNOWN
    assert _at(origin, grid, 0.125, 0.025) == OCCUPIED
    assert _at(origin, grid, 0.175, 0.025) == FREE
    assert _at(origin, grid, 0.225, 0.025) == UNKNOWN
    assert _at(origin, grid, 0.275, 0.275) == UNKNOWN  # never seen
    assert int((grid == FREE).sum()) == 2 and int((grid == OCCUPIED).sum()) == 1


def test_a_pruned_free_block_covers_every_column_it_spans() -> None:
    """Eight equal children prune to one 10 cm leaf: it covers 2 x 2 columns and two
    layers of the low slab; with the rest of the slab free the four columns are free."""
    t = _tree()
    for x in (0.125, 0.175):
        for y in (0.125, 0.175):
            for z in LOW:
                _set(t, x, y, z, False)
    t.updateInnerOccupancy()
    # pyoctomap prunes equal siblings on update: a leaf larger than a cell is in the tree.
    sizes = {round(leaf.getSize(), 3) for leaf in t.begin_leafs()}
    assert max(sizes) > RES
    origin, grid = _grid(t)
    for x in (0.125, 0.175):
        for y in (0.125, 0.175):
            assert _at(origin, grid, x, y) == FREE
    assert int((grid == FREE).sum()) == 4


def test_an_occupied_leaf_anywhere_in_the_band_overrides_free() -> None:
    t = _tree()
    for z in LOW:
        _set(t, 0.025, 0.025, z, False)
    _set(t, 0.025, 0.025, 0.175, True)  # re-hit: occupied inside the low slab
    for _ in range(6):
        t.updateNode(np.array([0.025, 0.025, 0.175]), True)
    origin, grid = _grid(t)
    assert _at(origin, grid, 0.025, 0.025) == OCCUPIED
