"""The task controller keeps the depth clouds' highest point per map cell for the plan
(perception/cell_tops.py), with the kernel's voxel check off only."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from grab_fixtures import task_params
from tf_script import BusTf

from openral_cfg.compiler.graph import make_node
from openral_cfg.components.task_controller import MAX_PENDING_CLOUDS, TaskController
from openral_cfg.contracts.messages import PointCloud, TransformStamped, VoxelGrid
from openral_cfg.geometry import make_transform
from openral_cfg.runtime.bus import Bus
from openral_cfg.runtime.component import RuntimeContext

RES = 0.05
BASE_XY = np.array([1.0, 0.5, 0.0])
SENSOR = "front_depth_optical_frame"


def _controller(check_on: bool) -> tuple[TaskController, Bus]:
    params = task_params(check_on)
    bus = Bus()
    ctx = RuntimeContext(bus=bus, seed=0, robots_dir=Path("."), scenes_dir=Path("."),
                         plan_hash="")
    tc = TaskController(make_node("task_controller", params), ctx)
    tc.start()
    tf = BusTf(bus)
    tf.set_transform(TransformStamped(0.0, "map", "odom", np.eye(4)), static=True)
    # The sensor 1 m up on the base, its axes the base's (the points are given in it).
    tf.set_transform(TransformStamped(0.0, "base_link", SENSOR,
                                      make_transform(None, np.array([0.0, 0.0, 1.0]))),
                     static=True)
    for t in np.arange(0.0, 2.01, 0.02):
        tf.set_transform(TransformStamped(float(t), "odom", "base_link",
                                          make_transform(None, BASE_XY)))
    return tc, bus


def _grid(stamp: float) -> VoxelGrid:
    occ = np.zeros((8, 8, 30), np.uint8)
    occ[2:6, 2:6, 20] = 1  # the layer 0.90-0.95 (origin z -0.1)
    return VoxelGrid(stamp=stamp, frame_id="base_link", origin=np.array([0.0, 0.0, -0.1]),
                     resolution=RES, size=occ.shape, occupancy=occ)


def _cloud(stamp: float, z_map: float) -> PointCloud:
    """A level patch at map height z_map over base x, y in [0.11, 0.29]."""
    xs, ys = np.meshgrid(np.linspace(0.11, 0.29, 10), np.linspace(0.11, 0.29, 10))
    pts = np.column_stack([xs.ravel(), ys.ravel(), np.full(xs.size, z_map - 1.0)])
    return PointCloud(stamp=stamp, sensor="front_depth", frame_id=SENSOR,
                      points=pts.astype(np.float32))


def _step(tc: TaskController, bus: Bus, t: float, *msgs: tuple[str, object]) -> None:
    for topic, msg in msgs:
        bus.publish(topic, msg)
    tc.step(t)


def test_every_cloud_counts_from_the_first_and_the_cells_are_lowered_to_it() -> None:
    tc, bus = _controller(check_on=False)
    spec = tc.spec
    assert spec.cloud_topic == "/openral/cameras/front_depth/points"
    # A cloud before the first grid waits for the map's lattice; it is not lost.
    _step(tc, bus, 0.1, (spec.cloud_topic, _cloud(0.1, 0.9301)))
    _step(tc, bus, 0.2, (spec.voxels_topic, _grid(0.2)), (spec.cloud_topic, _cloud(0.2, 0.9001)))
    vox = tc._observe(0.2).voxels
    assert vox is not None and vox.point_tops is not None
    heights = tc.task._cell_heights(vox)
    # The first cloud's 0.9301 is the highest point in those cells: 3.01 cm + 1 cm margin.
    np.testing.assert_allclose(heights[2:6, 2:6, 20], 0.0401, atol=1e-6)
    assert np.all(heights[:, :, :20] == RES) and np.all(heights[:, :, 21:] == RES)


def test_with_the_check_on_no_cloud_is_read_and_the_cubes_stay_whole() -> None:
    tc, bus = _controller(check_on=True)
    assert tc.spec.cloud_topic is None and tc._clouds_sub is None
    _step(tc, bus, 0.2, (tc.spec.voxels_topic, _grid(0.2)))
    vox = tc._observe(0.2).voxels
    assert vox is not None and vox.point_tops is None
    assert tc.task.cfg.cell_cubes is False  # the plan measures by the kernel's rule


def test_a_map_that_never_comes_keeps_no_tops_at_all() -> None:
    tc, bus = _controller(check_on=False)
    for i in range(MAX_PENDING_CLOUDS + 1):
        _step(tc, bus, 0.02 * (i + 1), (tc.spec.cloud_topic, _cloud(0.02 * (i + 1), 0.9)))
    assert tc._tops_off and tc._pending == []
    _step(tc, bus, 0.7, (tc.spec.voxels_topic, _grid(0.7)), (tc.spec.cloud_topic, _cloud(0.7, 0.9)))
    vox = tc._observe(0.7).voxels
    assert vox is not None and vox.point_tops is None
    assert (tc.task._cell_heights(vox) == vox.resolution).all()  # whole cubes
