"""octomap_server + voxel_bridge on the real pyoctomap OcTree: insertion with TF at the
cloud's stamp, free-space clearing, speckle filter, lowering into the base-frame grid
(pruned leaves, capacity, stamps, a rotated base)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyoctomap
import pytest
from tf_script import TfScript as TfBuffer

from openral_cfg.compiler.graph import make_node
from openral_cfg.compiler.plan import ComponentNode
from openral_cfg.components.octomap_server import OctomapServer, speckles
from openral_cfg.components.voxel_bridge import VoxelBridge, lower
from openral_cfg.contracts.messages import OctreeHandle, PointCloud, TransformStamped, VoxelGrid
from openral_cfg.geometry import make_transform, rot_z
from openral_cfg.kinds.octomap_server import OctomapServerParams
from openral_cfg.kinds.voxel_bridge import VoxelBridgeParams
from openral_cfg.perception.voxels import expand_leaves, grid_centres, occupied_leaves
from openral_cfg.runtime.bus import Bus
from openral_cfg.runtime.component import RuntimeContext

RES = 0.05
CLOUD = "/openral/cameras/depth/points"
# Optical frame at 1 m height looking along map +x: optical z = map x, x = -y, y = -z.
R_MAP_FROM_OPT = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def ctx_with(bus: Bus | None = None) -> RuntimeContext:
    return RuntimeContext(bus=bus or Bus(), seed=0, robots_dir=Path("."),
                          scenes_dir=Path("."), plan_hash="")


def node(kind: str, params) -> ComponentNode:
    return make_node(kind, params)  # type: ignore[arg-type]


def tf_buffer(base_xyz=(0.3, 0.0, 0.0), yaw=0.0, stamps=(0.0, 1.0)) -> TfBuffer:
    tf = TfBuffer()
    tf.set_transform(TransformStamped(0.0, "map", "odom", np.eye(4)), static=True)
    for s in stamps:
        tf.set_transform(TransformStamped(s, "odom", "base_link",
                                          make_transform(rot_z(yaw), base_xyz)))
    tf.set_transform(TransformStamped(0.0, "map", "depth_optical_frame",
                                      make_transform(R_MAP_FROM_OPT, [0.0, 0.0, 1.0])),
                     static=True)
    return tf


def wall_cloud(x: float = 1.0, stamp: float = 0.5, half: float = 0.5) -> PointCloud:
    """A (2·half) x (1.2·half) wall at map x = ``x`` around the sensor's axis, in the
    optical frame, dense enough to hit every cell it crosses."""
    ys, zs = np.meshgrid(np.arange(-half, half, 0.01),
                         np.arange(1 - 0.6 * half, 1 + 0.6 * half, 0.01))
    pts_map = np.column_stack([np.full(ys.size, x), ys.ravel(), zs.ravel()])
    pts_opt = (pts_map - [0.0, 0.0, 1.0]) @ R_MAP_FROM_OPT  # R^T (p - t)
    return PointCloud(stamp, "depth", "depth_optical_frame", pts_opt.astype(np.float32))


def server(tf: TfBuffer, bus: Bus, **kw) -> OctomapServer:
    p = OctomapServerParams(map_frame="map", sensor_frame="depth_optical_frame",
                            cloud_topic=CLOUD, resolution=RES, **kw)
    s = OctomapServer(node("octomap_server", p), ctx_with(bus))
    s.start()
    tf.feed(bus)  # components know TF only from /tf and /tf_static
    return s


def bridge(tf: TfBuffer, bus: Bus, **kw) -> VoxelBridge:
    p = VoxelBridgeParams(base_frame="base_link", map_frame="map", **kw)
    b = VoxelBridge(node("voxel_bridge", p), ctx_with(bus))
    b.start()
    tf.feed(bus)
    return b


def occupied_map_x(tree) -> np.ndarray:
    c, s = occupied_leaves(tree, np.array([-5.0, -5, -5]), np.array([5.0, 5, 5]))
    return expand_leaves(c, s, RES)[:, 0]


def test_server_inserts_with_tf_at_the_stamp_and_clears_free_space():
    bus, tf = Bus(), tf_buffer()
    srv = server(tf, bus)
    bus.publish(CLOUD, wall_cloud(1.0))
    srv.step(0.5)
    handle = bus.latest(srv.params.octree_topic)
    assert isinstance(handle, OctreeHandle) and handle.stamp == 0.5 and srv.n_updates == 1
    xs = occupied_map_x(handle.tree)
    assert xs.size > 100 and np.all(np.abs(xs - 1.0) <= RES)
    # The wall moves back (and is seen wider): rays through the old wall clear it.
    for k in range(6):
        bus.publish(CLOUD, wall_cloud(1.6, stamp=0.6 + 0.01 * k, half=1.0))
        srv.step(0.6 + 0.01 * k)
    xs = occupied_map_x(srv.tree)
    assert np.all(np.abs(xs - 1.6) <= RES)


def test_cloud_without_tf_at_its_stamp_is_dropped():
    bus = Bus()
    tf = TfBuffer()  # nothing known
    srv = server(tf, bus)
    bus.publish(CLOUD, wall_cloud())
    srv.step(0.5)
    assert srv.dropped == 1 and bus.latest(srv.params.octree_topic) is None


def test_speckle_filter_removes_isolated_voxels_only():
    centres = np.array([[0.025, 0.025, 0.025], [0.075, 0.025, 0.025], [1.025, 1.025, 1.025]])
    found = speckles(centres, np.full(3, RES), RES)
    np.testing.assert_allclose(found, [[1.025, 1.025, 1.025]])
    # A big pruned leaf is never a speckle, and it is a neighbour of what touches it.
    found = speckles(np.array([[0.05, 0.05, 0.05], [0.125, 0.025, 0.025]]),
                     np.array([2 * RES, RES]), RES)
    assert found.shape == (0, 3)

    bus, tf = Bus(), tf_buffer()
    srv = server(tf, bus)
    cloud = wall_cloud(1.0)
    stray = np.array([[0.3, 0.3, 2.0]], dtype=np.float32)  # optical: 2 m ahead, alone
    bus.publish(CLOUD, PointCloud(cloud.stamp, cloud.sensor, cloud.frame_id,
                                  np.concatenate([cloud.points, stray])))
    srv.step(0.5)
    assert srv.speckles_removed >= 1
    xs = occupied_map_x(srv.tree)
    assert np.all(np.abs(xs - 1.0) <= RES)  # the stray return at map x = 2 is gone


def test_bridge_lowers_into_the_base_frame_at_the_octree_stamp():
    bus, tf = Bus(), tf_buffer(base_xyz=(0.3, 0.0, 0.0))
    srv = server(tf, bus)
    br = bridge(tf, bus)
    bus.publish(CLOUD, wall_cloud(1.0))
    srv.step(0.5)
    br.step(0.5)
    grid = bus.latest(br.params.voxels_topic)
    assert isinstance(grid, VoxelGrid) and grid.status == "ok"
    assert grid.frame_id == "base_link" and grid.stamp == 0.5 and grid.resolution == RES
    assert grid.occupancy.shape == grid.size and grid.occupancy.dtype == np.uint8
    c = grid_centres(grid.occupancy, grid.origin, grid.resolution)
    assert np.all(np.abs(c[:, 0] - 0.7) <= RES)  # the wall is 0.7 m ahead of the base
    n = br.published
    br.step(0.6)  # nothing new in the octree: no fresh-looking copy
    assert br.published == n


def test_pruned_leaves_fill_every_cell_they_cover():
    tree = pyoctomap.OcTree(RES)
    # All eight children of one 2x2x2 block occupied the same way -> OctoMap prunes them.
    block = np.array([[x, y, z] for x in (0.025, 0.075) for y in (0.025, 0.075)
                      for z in (0.025, 0.075)])
    for _ in range(20):
        for p in block:
            tree.updateNode(p, True)
    tree.updateInnerOccupancy()
    centres, sizes = occupied_leaves(tree, np.array([-1.0, -1, -1]), np.array([1.0, 1, 1]))
    assert sizes.max() >= 2 * RES - 1e-9  # really pruned
    cells = expand_leaves(centres, sizes, RES)
    assert sorted(map(tuple, np.round(cells, 4))) == sorted(map(tuple, np.round(block, 4)))


def test_over_capacity_is_reported_never_truncated():
    bus, tf = Bus(), tf_buffer()
    srv = server(tf, bus)
    br = bridge(tf, bus, max_cells=1000)
    bus.publish(CLOUD, wall_cloud(1.0))
    srv.step(0.5)
    br.step(0.5)
    grid = bus.latest(br.params.voxels_topic)
    assert grid.status == "over_capacity" and grid.occupancy.size == 0
    assert "1000" in grid.detail


def test_no_tf_at_the_octree_stamp_publishes_nothing():
    bus = Bus()
    tf = tf_buffer(stamps=(2.0, 3.0))  # base pose only known later than the octree
    srv = server(tf, bus)
    br = bridge(tf, bus)
    bus.publish(CLOUD, wall_cloud(1.0))
    srv.step(0.5)
    br.step(0.5)
    assert bus.latest(br.params.voxels_topic) is None and br.tf_missing == 1


def test_rotated_base_grid_has_no_holes():
    bus, tf = Bus(), tf_buffer(base_xyz=(0.0, 0.0, 0.0), yaw=np.radians(30.0))
    srv = server(tf, bus)
    br = bridge(tf, bus, box_min_base=(-0.5, -1.5, 0.5), box_max_base=(1.5, 1.0, 1.5))
    bus.publish(CLOUD, wall_cloud(1.0))
    srv.step(0.5)
    br.step(0.5)
    grid = bus.latest(br.params.voxels_topic)
    occ = grid.occupancy.astype(bool)
    # The wall is a slanted plane in base; every base column (i, k) it crosses between
    # its ends is occupied in at least one cell along y: no gaps from the lattices.
    c = grid_centres(grid.occupancy, grid.origin, grid.resolution)
    z_layers = np.unique(np.floor((c[:, 2] - grid.origin[2]) / RES)).astype(int)
    for k in z_layers[1:-1]:
        cols = np.flatnonzero(occ[:, :, k].any(axis=1))
        assert cols.size and np.all(np.diff(cols) == 1)


def _scattered_tree(seed: int = 3) -> tuple[OctreeHandle, np.ndarray]:
    """A real OcTree with 150 scattered occupied cells (some neighbours, some alone)
    around map (1, 0, 1), and the finest occupied cells' centres."""
    rng = np.random.default_rng(seed)
    tree = pyoctomap.OcTree(RES)
    for p in rng.uniform([0.6, -0.4, 0.6], [1.4, 0.4, 1.4], size=(150, 3)):
        for _ in range(5):
            tree.updateNode(p, True)
    tree.updateInnerOccupancy()
    centres, sizes = occupied_leaves(tree)
    handle = OctreeHandle(stamp=0.5, frame_id="map", resolution=RES, tree=tree,
                          occupied_centres=centres, occupied_sizes=sizes)
    return handle, expand_leaves(centres, sizes, RES)


BOX = (np.array([-0.4, -1.2, -0.1]), np.array([1.6, 1.2, 2.0]))


def _base_facing_scatter(yaw_deg: float, offset: tuple[float, float]) -> np.ndarray:
    """T_base_from_map of a base 0.7 m from the scatter's centre, facing it, shifted by
    ``offset`` (off the map lattice)."""
    a = np.radians(yaw_deg)
    xyz = (1.0 - 0.7 * np.cos(a) + offset[0], -0.7 * np.sin(a) + offset[1], 0.0)
    return np.linalg.inv(make_transform(rot_z(a), xyz))


@pytest.mark.parametrize("offset", [(0.03, 0.0), (0.0, 0.0), (-0.012, 0.071)])
@pytest.mark.parametrize("yaw_deg", [0.0, 90.0, 180.0])
def test_at_a_lattice_yaw_every_map_cube_is_exactly_one_base_cell(
        offset: tuple[float, float], yaw_deg: float) -> None:
    """Base translated off the map's 5 cm lattice: the grid's origin moves down onto
    the lattice, by less than a cell, and the occupied base cells are the map cells
    themselves, one for one."""
    handle, cells = _scattered_tree()
    base_from_map = _base_facing_scatter(yaw_deg, offset)
    occ, origin = lower(handle, base_from_map, *BOX)
    assert np.all(origin <= BOX[0] + 1e-12) and np.all(origin > BOX[0] - RES)
    got = grid_centres(occ, origin, RES)
    want = cells @ base_from_map[:3, :3].T + base_from_map[:3, 3]
    top = origin + np.asarray(occ.shape) * RES
    want = want[np.all((want > origin) & (want < top), axis=1)]
    assert len(want) > 20 and len(got) == len(want)
    np.testing.assert_allclose(np.sort(got.round(6), axis=0), np.sort(want.round(6), axis=0),
                               atol=1e-6)


@pytest.mark.parametrize("yaw_deg", [0.0, 17.0, 30.0, 45.0, 133.0])
def test_every_point_of_an_occupied_map_cube_lies_in_an_occupied_base_cell(
        yaw_deg: float) -> None:
    """What the kernel's voxel check relies on (it treats a marked cell as filled out to
    its corners, so nothing occupied may reach past the marked cells): 6 x 6 x 6 points
    spanning each map cube, 0.11 mm inside its faces (overlaps under 0.1 mm do not
    count), all fall in marked cells. Binning
    only the cube's centre (the bridge before) failed this by up to half a cell."""
    handle, cells = _scattered_tree(seed=11)
    base_from_map = _base_facing_scatter(yaw_deg, (0.03, 0.02))
    occ, origin = lower(handle, base_from_map, *BOX)
    u = np.linspace(-0.5 * RES + 1.1e-4, 0.5 * RES - 1.1e-4, 6)
    offsets = np.stack(np.meshgrid(u, u, u, indexing="ij"), -1).reshape(-1, 3)
    pts_map = (cells[:, None, :] + offsets[None]).reshape(-1, 3)
    pts = pts_map @ base_from_map[:3, :3].T + base_from_map[:3, 3]
    ijk = np.floor((pts - origin) / RES).astype(int)
    inside = np.all((ijk >= 0) & (ijk < occ.shape), axis=1)
    assert inside.mean() > 0.9  # the scatter is in the box at every yaw
    ijk = ijk[inside]
    assert occ[ijk[:, 0], ijk[:, 1], ijk[:, 2]].all()
    if yaw_deg == 0.0:  # and at a lattice yaw it marks nothing more than the cubes
        assert int(occ.sum()) == len(cells)
