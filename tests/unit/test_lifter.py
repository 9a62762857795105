"""runtime/lifter.py on synthetic voxel scenes: a camera 1.2 m up looking along +x of the
base, pitched 30 degrees down, at cylinders standing on a counter in front of a wall."""

from __future__ import annotations

import numpy as np
import pytest

from openral_cfg.geometry import Pinhole, invert_transform, make_transform, rot_y
from openral_cfg.perception.lifter import BoxQuery, LiftResult, LiftSkip, lift_boxes

RES = 0.05
CAM = Pinhole(320, 240, 207.8461, 207.8461, 160.0, 120.0)
COUNTER_Z = 0.9


def camera_pose(x: float = 0.0, pitch_deg: float = 30.0) -> np.ndarray:
    """T_cam_from_base for an optical camera at (x, 0, 1.2) looking along +x."""
    base_from_opt0 = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    t_base_from_cam = make_transform(rot_y(np.radians(pitch_deg)) @ base_from_opt0,
                                     [x, 0.0, 1.2])
    return invert_transform(t_base_from_cam)


def voxelise(points: np.ndarray) -> np.ndarray:
    keys = np.unique(np.floor(points / RES).astype(np.int64), axis=0)
    return (keys + 0.5) * RES


SENSOR = np.array([-0.1, 0.2, 1.0])  # the depth sensor that built the map (not the camera)


def cylinder(centre_xy, radius=0.04, height=0.1, n=6000, seed=0) -> np.ndarray:
    """Surface points (side and top) of an upright cylinder on the counter, as a depth
    sensor at SENSOR sees them: only the surface facing the sensor gets voxels."""
    rng = np.random.default_rng(seed)
    th = rng.uniform(0, 2 * np.pi, n)
    side = np.column_stack([centre_xy[0] + radius * np.cos(th), centre_xy[1] + radius * np.sin(th),
                            COUNTER_Z + 0.005 + rng.uniform(0, height, n)])
    side_n = np.column_stack([np.cos(th), np.sin(th), np.zeros(n)])
    r = radius * np.sqrt(rng.uniform(0, 1, n // 3))
    t2 = rng.uniform(0, 2 * np.pi, n // 3)
    top = np.column_stack([centre_xy[0] + r * np.cos(t2), centre_xy[1] + r * np.sin(t2),
                           np.full(n // 3, COUNTER_Z + 0.005 + height)])
    top_n = np.tile([0.0, 0.0, 1.0], (n // 3, 1))
    pts, normals = np.concatenate([side, top]), np.concatenate([side_n, top_n])
    return pts[np.einsum("ij,ij->i", normals, SENSOR - pts) > 0]


def full_cylinder(centre_xy, radius=0.04, height=0.1) -> np.ndarray:
    """Corner points of the whole cylinder, for the 2-D box (the camera sees its outline)."""
    th = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    ring = np.column_stack([centre_xy[0] + radius * np.cos(th), centre_xy[1] + radius * np.sin(th)])
    z0, z1 = COUNTER_Z + 0.005, COUNTER_Z + 0.005 + height
    return np.concatenate([np.column_stack([ring, np.full(64, z0)]),
                           np.column_stack([ring, np.full(64, z1)])])


def surroundings() -> np.ndarray:
    g = np.mgrid[0.5:1.8:0.02, -0.8:0.8:0.02].reshape(2, -1).T
    counter = np.column_stack([g, np.full(len(g), COUNTER_Z - 0.01)])
    w = np.mgrid[-0.8:0.8:0.02, 0.9:2.0:0.02].reshape(2, -1).T
    wall = np.column_stack([np.full(len(w), 1.8), w])
    return np.concatenate([counter, wall])


def box_of(points: np.ndarray, t_cam_from_base: np.ndarray) -> tuple[float, ...]:
    p = points @ t_cam_from_base[:3, :3].T + t_cam_from_base[:3, 3]
    u = CAM.fx * p[:, 0] / p[:, 2] + CAM.cx
    v = CAM.fy * p[:, 1] / p[:, 2] + CAM.cy
    return (float(np.floor(u.min())), float(np.floor(v.min())),
            float(np.floor(u.max()) + 1), float(np.floor(v.max()) + 1))


def centre_of(xy, height=0.1) -> np.ndarray:
    return np.array([xy[0], xy[1], COUNTER_Z + 0.005 + height / 2])


def lift(voxels, boxes, t_cam=None, size=(320, 240), **kw):
    t_cam = camera_pose() if t_cam is None else t_cam
    queries = [BoxQuery(f"o{i}", b, size) for i, b in enumerate(boxes)]
    return lift_boxes(voxels, RES, CAM, t_cam, np.eye(4), queries, **kw)


@pytest.mark.parametrize("xy", [(1.0, 0.0), (1.2, 0.3), (0.9, -0.35), (1.4, -0.1)])
def test_centre_within_tolerance(xy):
    obj = cylinder(xy)
    voxels = voxelise(np.concatenate([obj, surroundings()]))
    (res,) = lift(voxels, [box_of(full_cylinder(xy), camera_pose())])
    assert isinstance(res, LiftResult)
    assert np.linalg.norm(res.center_map - centre_of(xy)) < 0.04
    assert res.n_voxels >= 2


def test_several_boxes_share_one_projection_and_keep_order():
    xys = [(1.0, 0.0), (1.2, 0.35), (0.9, -0.35)]
    objs = [cylinder(xy, seed=i) for i, xy in enumerate(xys)]
    voxels = voxelise(np.concatenate([*objs, surroundings()]))
    results = lift(voxels, [box_of(full_cylinder(xy), camera_pose()) for xy in xys])
    assert [r.label for r in results] == ["o0", "o1", "o2"]
    for r, xy in zip(results, xys, strict=True):
        assert isinstance(r, LiftResult)
        assert np.linalg.norm(r.center_map - centre_of(xy)) < 0.04


def test_voxels_behind_the_camera_are_ignored():
    obj = cylinder((1.0, 0.0))
    voxels = voxelise(np.concatenate([obj, surroundings()]))
    box = box_of(full_cylinder((1.0, 0.0)), camera_pose())
    # Point-mirror everything through the camera centre: behind the camera, these
    # project onto exactly the same pixels (with negative depth) and, if not culled,
    # would be nearer than anything in front.
    t_base_from_cam = invert_transform(camera_pose())
    origin = t_base_from_cam[:3, 3]
    mirrored = 2 * origin - voxels
    (clean,) = lift(voxels, [box])
    (noisy,) = lift(np.concatenate([voxels, mirrored]), [box])
    assert isinstance(clean, LiftResult) and isinstance(noisy, LiftResult)
    np.testing.assert_allclose(noisy.center_map, clean.center_map, atol=1e-9)
    (only_behind,) = lift(mirrored, [box])
    assert isinstance(only_behind, LiftSkip) and only_behind.reason == "too_few_voxels"


def test_occluded_background_cluster_is_not_chosen_over_the_visible_object():
    xy = (0.9, 0.0)
    obj = cylinder(xy)
    box = box_of(full_cylinder(xy), camera_pose())
    # A big block hidden right behind the object, filling the rest of the box's view.
    rng = np.random.default_rng(3)
    hidden = rng.uniform([1.05, -0.12, COUNTER_Z], [1.3, 0.12, COUNTER_Z + 0.3], (20000, 3))
    voxels = voxelise(np.concatenate([obj, hidden, surroundings()]))
    (res,) = lift(voxels, [box])
    assert isinstance(res, LiftResult)
    assert np.linalg.norm(res.center_map - centre_of(xy)) < 0.04
    # The occlusion-blind estimate (every voxel projecting into the box) is far off.
    t = camera_pose()
    p = voxels @ t[:3, :3].T + t[:3, 3]
    u, v = CAM.fx * p[:, 0] / p[:, 2] + CAM.cx, CAM.fy * p[:, 1] / p[:, 2] + CAM.cy
    inside = (p[:, 2] > 0) & (u >= box[0]) & (u < box[2]) & (v >= box[1]) & (v < box[3])
    assert np.linalg.norm(voxels[inside].mean(axis=0) - centre_of(xy)) > 0.05


def test_box_from_a_detector_image_of_another_size_is_rescaled():
    obj = cylinder((1.1, 0.15))
    voxels = voxelise(np.concatenate([obj, surroundings()]))
    box = box_of(full_cylinder((1.1, 0.15)), camera_pose())
    (native,) = lift(voxels, [box])
    (scaled,) = lift(voxels, [tuple(2 * c for c in box)], size=(640, 480))
    assert isinstance(native, LiftResult) and isinstance(scaled, LiftResult)
    np.testing.assert_allclose(scaled.center_map, native.center_map, atol=1e-9)
    # Not rescaling would point at a different place altogether.
    (wrong,) = lift(voxels, [tuple(2 * c for c in box)], size=(320, 240))
    assert not isinstance(wrong, LiftResult) or \
        np.linalg.norm(wrong.center_map - native.center_map) > 0.1


def test_box_over_empty_space_is_skipped_with_a_reason():
    voxels = voxelise(cylinder((1.0, 0.0)))
    (res,) = lift(voxels, [(0.0, 0.0, 20.0, 20.0)])
    assert isinstance(res, LiftSkip) and res.reason == "too_few_voxels"
    assert lift(np.zeros((0, 3)), [(0.0, 0.0, 20.0, 20.0)])[0].reason == "too_few_voxels"
    assert lift(voxels, []) == []


def test_map_frame_output_uses_t_map_from_base():
    xy = (1.0, 0.1)
    obj = cylinder(xy)
    voxels = voxelise(np.concatenate([obj, surroundings()]))
    t_map_from_base = make_transform(np.eye(3), [3.0, -2.0, 0.0])
    (res,) = lift_boxes(voxels, RES, CAM, camera_pose(), t_map_from_base,
                        [BoxQuery("o", box_of(full_cylinder(xy), camera_pose()), (320, 240))])
    assert isinstance(res, LiftResult)
    assert np.linalg.norm(res.center_map - np.add(centre_of(xy), [3.0, -2.0, 0.0])) < 0.04
    assert np.all(res.extent > 0)


def lift_internals_kept(voxels: np.ndarray, boxes_px: np.ndarray) -> int:
    from openral_cfg.perception.lifter import LiftConfig, _project

    return len(_project(voxels, RES, CAM, camera_pose(), boxes_px, LiftConfig()).index)


def brute_zbuffer(p, ncx: int, ncy: int, cfg, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Reference z-buffer: every (voxel, footprint cell) pair enumerated explicitly
    (footprints capped at max_footprint_cells from their first cell), one minimum.at,
    and visibility as "within tol of the minimum in at least one of its cells"."""
    cap = cfg.max_footprint_cells
    w = np.minimum(p.cell_x1 - p.cell_x0 + 1, cap)
    h = np.minimum(p.cell_y1 - p.cell_y0 + 1, cap)
    oy, ox = np.mgrid[0:cap, 0:cap]
    inside = (ox[None] < w[:, None, None]) & (oy[None] < h[:, None, None])
    owner, yy, xx = np.nonzero(inside)
    cells = (p.cell_y0[owner] + yy) * ncx + p.cell_x0[owner] + xx
    zbuf = np.full(ncy * ncx, np.inf, dtype=np.float32)
    np.minimum.at(zbuf, cells, p.depth[owner])
    near = p.depth[owner] <= zbuf[cells] + np.float32(tol)
    visible = np.zeros(p.depth.size, dtype=bool)
    visible[owner[near]] = True
    return zbuf.reshape(ncy, ncx), visible


def test_pyramid_z_buffer_equals_the_per_cell_splat():
    from openral_cfg.perception.lifter import LiftConfig, _Projected, _zbuffer

    rng = np.random.default_rng(11)
    ncx, ncy, k = 80, 60, 4000
    cfg = LiftConfig(max_footprint_cells=9)  # some footprints exceed the cap
    # Footprints of every size 1..14 cells, many of them at and clipped by the edges.
    x0 = rng.integers(0, ncx, k).astype(np.int32)
    y0 = rng.integers(0, ncy, k).astype(np.int32)
    x1 = np.minimum(x0 + rng.integers(0, 14, k), ncx - 1).astype(np.int32)
    y1 = np.minimum(y0 + rng.integers(0, 14, k), ncy - 1).astype(np.int32)
    # Coarse depths: ties and near-ties at the tolerance are common.
    depth = (rng.integers(20, 80, k) * 0.025).astype(np.float32)
    p = _Projected(np.arange(k), depth, x0, x1, y0, y1)
    for tol in (0.0, 0.05):
        zbuf, visible = _zbuffer(p, ncx, ncy, cfg, tol)
        ref_zbuf, ref_visible = brute_zbuffer(p, ncx, ncy, cfg, tol)
        np.testing.assert_array_equal(zbuf, ref_zbuf)
        np.testing.assert_array_equal(visible, ref_visible)
        assert 0 < visible.sum() < k  # both outcomes really occur
    zbuf, visible = _zbuffer(_Projected(*(a[:0] for a in (p.index, depth, x0, x1, y0, y1))),
                             ncx, ncy, cfg, 0.05)
    assert np.isinf(zbuf).all() and visible.size == 0


def test_hidden_voxels_behind_objects_lift_like_the_per_cell_z_buffer(monkeypatch):
    from openral_cfg.perception import lifter

    xys = [(1.0, 0.0), (1.2, 0.35), (0.9, -0.35)]
    objs = [cylinder(xy, seed=i) for i, xy in enumerate(xys)]
    # Thousands of voxels right behind the objects along the camera's rays (inside their
    # boxes, hidden): the z-buffer must reject them all.
    rng = np.random.default_rng(5)
    front = voxelise(np.concatenate(objs))
    origin = invert_transform(camera_pose())[:3, 3]
    rays = (front - origin) / np.linalg.norm(front - origin, axis=1, keepdims=True)
    pick = rng.integers(0, len(front), 20000)
    behind = front[pick] + rays[pick] * rng.uniform(0.15, 2.0, (20000, 1))
    behind += rng.normal(0.0, 0.03, behind.shape)
    voxels = voxelise(np.concatenate([*objs, surroundings(), behind]))
    boxes_px = np.array([box_of(full_cylinder(xy), camera_pose()) for xy in xys])
    assert lift_internals_kept(voxels, boxes_px) > 2000  # many voxels reach the z-buffer
    boxes = [box_of(full_cylinder(xy), camera_pose()) for xy in xys]
    fast = lift(voxels, boxes)
    monkeypatch.setattr(lifter, "_zbuffer", brute_zbuffer)
    ref = lift(voxels, boxes)
    for a, b in zip(fast, ref, strict=True):
        assert isinstance(a, LiftResult) and isinstance(b, LiftResult)
        np.testing.assert_array_equal(a.center_map, b.center_map)
        assert a.n_voxels == b.n_voxels


def test_voxel_set_from_points_or_grid_lifts_like_the_plain_array():
    from openral_cfg.perception.lifter import voxel_set_from_grid, voxel_set_from_points
    from openral_cfg.perception.voxels import bin_points, grid_centres, grid_size

    xys = [(1.0, 0.0), (1.2, 0.35), (0.9, -0.35)]
    objs = [cylinder(xy, seed=i) for i, xy in enumerate(xys)]
    pts = np.concatenate([*objs, surroundings()])
    # Far-away clutter behind the camera and beside the view, in blocks of its own.
    rng = np.random.default_rng(9)
    clutter = rng.uniform([-3.0, -3.0, 0.0], [-0.5, 3.0, 2.0], (5000, 3))
    origin, top = np.array([-3.0, -3.0, 0.0]), np.array([2.0, 3.0, 2.5])
    size = grid_size(origin, top, RES)
    occ = bin_points(np.concatenate([pts, clutter]), origin, RES, size)
    centres = grid_centres(occ, origin, RES)
    boxes = [box_of(full_cylinder(xy), camera_pose()) for xy in xys]
    plain = lift(centres, boxes)
    for voxel_set in (voxel_set_from_grid(occ, origin, RES),
                      voxel_set_from_points(centres, RES)):
        assert voxel_set.size == centres.shape[0]
        # Every voxel lies inside its block's bounding sphere (the culling's premise).
        for i in range(voxel_set.starts.size - 1):
            block = voxel_set.rows[:, voxel_set.starts[i]:voxel_set.starts[i + 1]]
            dist = np.linalg.norm(block - voxel_set.block_centres[:, i:i + 1], axis=0)
            assert dist.max() <= voxel_set.block_radius
        for a, b in zip(lift(voxel_set, boxes), plain, strict=True):
            assert isinstance(a, LiftResult) and isinstance(b, LiftResult)
            np.testing.assert_allclose(a.center_map, b.center_map, atol=1e-6)
    empty = voxel_set_from_points(np.zeros((0, 3)), RES)
    assert lift(empty, boxes)[0].reason == "too_few_voxels"


@pytest.mark.parametrize("near", [0.05, 0.025, 1e-8])
def test_depth_threshold_folds_the_translation_exactly(near):
    """The plain input's depth pass tests s > s_star instead of fl32(s + t_z) > near;
    both must agree on every float32 s, in particular the ones next to the threshold."""
    from openral_cfg.perception.lifter import _sum_threshold

    rng = np.random.default_rng(3)
    near32 = np.float32(near)
    for t in [*rng.uniform(-5.0, 5.0, 40), *rng.uniform(-1e-3, 1e-3, 10), 0.0, np.inf]:
        t32 = np.float32(t)
        s_star = _sum_threshold(t32, near32)
        with np.errstate(invalid="ignore", over="ignore"):
            base = near32 - t32
            ulp = np.spacing(base) if np.isfinite(base) else np.float32(1.0)
            probes = np.concatenate([
                base + np.arange(-2000, 2000, dtype=np.float32) * ulp,
                rng.uniform(-10.0, 10.0, 5000), [np.inf, -np.inf, np.nan]]).astype(np.float32)
            np.testing.assert_array_equal(probes > s_star, probes + t32 > near32)


def test_footprint_box_test_equals_the_brute_force_overlap():
    """_touches_boxes (summed-area table over float cell edges) against the overlap of
    each footprint rectangle with each box's cells, one rectangle at a time."""
    from openral_cfg.perception.lifter import _box_cells_all, _touches_boxes

    rng = np.random.default_rng(4)
    ncx, ncy, block = 80, 60, 4
    boxes = np.array([[10.0, 20.0, 60.5, 41.0], [200.0, 150.0, 233.0, 239.9],
                      [0.0, 0.0, 3.0, 3.0]])
    x0 = rng.integers(0, ncx, 3000)
    y0 = rng.integers(0, ncy, 3000)
    x1 = np.minimum(x0 + rng.integers(0, 6, 3000), ncx - 1)
    y1 = np.minimum(y0 + rng.integers(0, 6, 3000), ncy - 1)
    cells = np.stack([x0, x1, y0, y1]).astype(np.float32)
    got = _touches_boxes(cells, boxes, block, ncx, ncy)
    bc = _box_cells_all(boxes, block, ncx, ncy)
    want = np.zeros(3000, dtype=bool)
    for bx0, by0, bx1, by1 in bc:
        want |= (x1 >= bx0) & (x0 <= bx1) & (y1 >= by0) & (y0 <= by1)
    np.testing.assert_array_equal(got, want)
    assert want.any() and not want.all()


def test_row_by_row_and_whole_array_paths_lift_identically(monkeypatch):
    """Above _WIDE voxels the optical rows and frustum planes are computed row by row;
    both ways must give the same bits (and the plain input the VoxelSet's)."""
    import openral_cfg.perception.lifter as lifter

    xys = [(1.0, 0.0), (1.2, 0.35), (0.9, -0.35)]
    pts = np.concatenate([*(cylinder(xy, seed=i) for i, xy in enumerate(xys)), surroundings()])
    centres = np.unique(np.floor(pts / RES), axis=0) * RES + RES / 2
    boxes = [box_of(full_cylinder(xy), camera_pose()) for xy in xys]
    voxel_set = lifter.voxel_set_from_points(centres, RES)
    runs = []
    for wide in (1 << 30, 0):
        monkeypatch.setattr(lifter, "_WIDE", wide)
        runs.append([lift(centres, boxes), lift(voxel_set, boxes)])
    results = [r for run in runs for r in run]
    for lifted in results[1:]:
        for a, b in zip(results[0], lifted, strict=True):
            assert isinstance(a, LiftResult) and isinstance(b, LiftResult)
            np.testing.assert_array_equal(a.center_map, b.center_map)
            np.testing.assert_array_equal(a.extent, b.extent)
            assert (a.n_voxels, a.front_depth_m) == (b.n_voxels, b.front_depth_m)
