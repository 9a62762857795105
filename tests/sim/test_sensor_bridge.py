"""sim_sensor_bridge against MuJoCo itself: TF, projection, depth, determinism.

Reprojection is checked without assuming anything about object shapes: for each labelled
object, the pixels whose ray (built from the bridge's broadcast TF and robot.yaml's
intrinsics, through pixel centres) first hits that object's geoms are found with
``mj_multiRay``; their centroid must match the centroid of the object's pixels in the
rendered segmentation within 1 px. That is the "centroid of the projected visible
surface", computed independently of the renderer; occlusion is modelled identically by
both, so partly hidden objects are fair game. For a sphere the test also compares the
projection of its centre (the perspective bias of a small sphere is far below 0.25 px).
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterator

import numpy as np
import pytest
from conftest import (
    FIXTURE_ROBOTS,
    FIXTURE_SCENES,
    ROBOTS,
    SCENES,
    Harness,
    compile_robot,
    multi_ray,
    start_harness,
)

from openral_cfg.compiler.plan import RuntimePlan
from openral_cfg.components.sim_sensor_bridge import CameraMismatchError
from openral_cfg.contracts.messages import PointCloud, Segmentation
from openral_cfg.geometry import invert_transform, transform_points
from openral_cfg.kinds.sim_sensor_bridge import BridgeCamera, SimSensorBridgeParams
from openral_cfg.runtime.bus import Bus
from openral_cfg.runtime.component import RuntimeContext
from openral_cfg.runtime.executor import build
from openral_cfg.runtime.tf import TfBuffer, TfExtrapolationError

MOVE = (-0.22, 0.12, 0.15)  # base offset from the start pose: x, y (m), yaw (rad)
MIN_PIXELS = 40


@pytest.fixture(scope="module")
def kitchen(kitchen_plan: RuntimePlan) -> Iterator[Harness]:
    h = start_harness(kitchen_plan, ROBOTS, SCENES, before_run=lambda h: h.move_base(*MOVE))
    yield h
    h.executor.close()


@pytest.fixture(scope="module")
def fixture_plan() -> RuntimePlan:
    return compile_robot(FIXTURE_ROBOTS, "two_cam_sim", "two_cam_room", segment_all=True)


@pytest.fixture(scope="module")
def two_cam(fixture_plan: RuntimePlan) -> Iterator[Harness]:
    h = start_harness(fixture_plan, FIXTURE_ROBOTS, FIXTURE_SCENES,
                      before_run=lambda h: h.move_base(0.1, -0.05, 0.1))
    yield h
    h.executor.close()


def _centroid(mask: np.ndarray, u0: int = 0, v0: int = 0) -> np.ndarray:
    vs, us = np.nonzero(mask)
    return np.array([us.mean() + 0.5 + u0, vs.mean() + 0.5 + v0])  # pixel centres


def _ray_silhouettes(h: Harness, cam: BridgeCamera, seg: Segmentation,
                     ) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """label -> (segmentation centroid, ray-cast centroid, projected object centre)."""
    k = cam.intrinsics
    t_map_opt = h.ctx.tf.lookup("map", cam.frame_id, seg.stamp)
    truth = h.world.ground_truth()
    out = {}
    for idx, label in seg.labels.items():
        mask = seg.ids == idx
        if mask.sum() < MIN_PIXELS:
            continue
        vs, us = np.nonzero(mask)
        u0, u1 = max(us.min() - 3, 0), min(us.max() + 4, k.width)
        v0, v1 = max(vs.min() - 3, 0), min(vs.max() + 4, k.height)
        uu, vv = np.meshgrid(np.arange(u0, u1) + 0.5, np.arange(v0, v1) + 0.5)
        d_opt = np.stack([(uu - k.cx) / k.fx, (vv - k.cy) / k.fy, np.ones_like(uu)], -1)
        d_map = d_opt.reshape(-1, 3) @ t_map_opt[:3, :3].T
        d_map /= np.linalg.norm(d_map, axis=1, keepdims=True)
        geom, _ = multi_ray(h.world, t_map_opt[:3, 3], d_map)
        hit = np.append(h.world.geom_label_ids, 0)[geom].reshape(uu.shape) == idx
        assert hit.sum() >= MIN_PIXELS / 2, f"{label}: rays miss the object"
        iou = (hit & mask[v0:v1, u0:u1]).sum() / (hit | mask[v0:v1, u0:u1]).sum()
        assert iou > 0.85, f"{label}: silhouettes disagree (IoU {iou:.2f})"
        c = transform_points(invert_transform(t_map_opt), truth[label][None])[0]
        centre = np.array([k.fx * c[0] / c[2] + k.cx, k.fy * c[1] / c[2] + k.cy])
        out[label] = (_centroid(mask), _centroid(hit, u0, v0), centre)
    return out


@pytest.mark.parametrize("sensor", ["agentview_left", "agentview_right"])
def test_kitchen_objects_reproject_onto_their_segmentation(kitchen: Harness, sensor: str) -> None:
    cam = kitchen.camera(sensor)
    assert cam.segmentation_topic is not None
    seg = kitchen.run_until(cam.segmentation_topic)
    assert seg.ids.shape == (cam.intrinsics.height, cam.intrinsics.width)
    found = _ray_silhouettes(kitchen, cam, seg)
    assert len(found) >= 4, f"too few kitchen objects visible in {sensor}: {sorted(found)}"
    for label, (seg_c, ray_c, centre) in found.items():
        assert np.linalg.norm(seg_c - ray_c) <= 1.0, (label, seg_c, ray_c)
        vs, us = np.nonzero(seg.ids == next(k for k, v in seg.labels.items() if v == label))
        assert us.min() <= centre[0] <= us.max() + 1 and vs.min() <= centre[1] <= vs.max() + 1


def test_base_really_moved(kitchen: Harness) -> None:
    start = kitchen.world.scene.start_for("panda_mobile")
    t = kitchen.ctx.tf.lookup("odom", "base_link", kitchen.executor.sim_time)
    assert np.hypot(*(t[:2, 3] - np.array(start.xyz[:2]))) > 0.2
    assert np.degrees(np.arctan2(t[1, 0], t[0, 0])) == pytest.approx(
        start.yaw_deg + np.degrees(MOVE[2]), abs=0.5)


def test_only_planned_optical_frames_are_broadcast(kitchen: Harness) -> None:
    kitchen.executor.run(0.1)
    children = {ts.child for msg in kitchen.tf_log for ts in msg.transforms}
    parents = {(ts.parent, ts.child) for msg in kitchen.tf_log for ts in msg.transforms}
    planned = {tf.child for tf in kitchen.plan.tf_broadcasts}
    assert "panda_hand" not in children and "wrist_optical_frame" not in children
    assert children == planned | {"odom", "base_link"}
    assert planned == {"agentview_left_optical_frame", "agentview_right_optical_frame",
                       "front_depth_optical_frame"}
    assert all(p == "base_link" for p, c in parents if c in planned)


def test_depth_points_lie_on_scene_geometry_not_on_the_robot(kitchen: Harness) -> None:
    cam = next(c for c in kitchen.bridge.cameras if c.modality == "depth")
    assert cam.points_topic and cam.depth_topic
    cloud: PointCloud = kitchen.run_until(cam.points_topic)
    depth = kitchen.subs[cam.depth_topic].drain()[-1]
    assert depth.stamp == cloud.stamp and cloud.frame_id == cam.frame_id
    pts = cloud.points
    assert pts.dtype == np.float32 and pts.shape[0] > 1000 and np.all(np.isfinite(pts))
    assert cam.range_min_m <= pts[:, 2].min() and pts[:, 2].max() <= cam.range_max_m
    t_map_opt = kitchen.ctx.tf.lookup("map", cam.frame_id, cloud.stamp)
    origin = t_map_opt[:3, 3]
    vec = transform_points(t_map_opt, pts.astype(np.float64)) - origin
    rng = np.linalg.norm(vec, axis=1)
    geom, dist = multi_ray(kitchen.world, origin, vec / rng[:, None])
    on_surface = (geom >= 0) & (np.abs(dist - rng) < 0.01)
    assert on_surface.mean() >= 0.99, on_surface.mean()
    robot = np.zeros(kitchen.world.model.ngeom + 1, dtype=bool)
    robot[kitchen.world.robot_geom_ids] = True
    assert not np.any(robot[geom] & on_surface), "points on the robot's own geoms"
    # The robot does fill part of this camera's view: removal is doing something.
    assert (depth.data > 0).sum() > pts.shape[0]


def test_same_seed_same_messages(kitchen_plan: RuntimePlan) -> None:
    digests = []
    for _ in range(2):
        h = start_harness(kitchen_plan, ROBOTS, SCENES, seed=11,
                          before_run=lambda h: h.move_base(*MOVE))
        assert h.executor.run(0.3).ok
        h.executor.close()
        digests.append(h.hash.hexdigest())
    assert digests[0] == digests[1] and digests[0] != hashlib.sha256().hexdigest()


def test_tf_lookup_outside_history_or_past_newest_raises(kitchen_plan: RuntimePlan) -> None:
    h = start_harness(kitchen_plan, ROBOTS, SCENES, tf=TfBuffer(history_s=0.2, tolerance_s=0.05))
    assert h.executor.run(0.6).ok
    frame = "agentview_left_optical_frame"
    assert h.ctx.tf.can_transform("map", frame, 0.5)
    with pytest.raises(TfExtrapolationError):
        h.ctx.tf.lookup("map", frame, 0.1)
    with pytest.raises(TfExtrapolationError):
        h.ctx.tf.lookup("map", frame, 0.7)
    h.executor.close()


def test_two_camera_robot_gets_its_frames_with_no_code_change(two_cam: Harness) -> None:
    two_cam.executor.run(0.1)
    children = {ts.child for msg in two_cam.tf_log for ts in msg.transforms}
    assert {"cam_north_optical_frame", "cam_south_optical_frame",
            "scanner_optical_frame"} <= children
    assert "tool_link" not in children  # link-framed camera: never broadcast
    # The optical frame looks along the MJCF camera's -z, with y down.
    world, stamp = two_cam.world, two_cam.executor.sim_time
    t = two_cam.ctx.tf.lookup("map", "cam_north_optical_frame", stamp)
    cam_id = world.camera_id("cam_north")
    mj = world.data.cam_xmat[cam_id].reshape(3, 3)
    np.testing.assert_allclose(t[:3, 2], -mj[:, 2], atol=1e-9)
    np.testing.assert_allclose(t[:3, 1], -mj[:, 1], atol=1e-9)
    np.testing.assert_allclose(t[:3, 3], world.data.cam_xpos[cam_id], atol=1e-9)


@pytest.mark.parametrize(("sensor", "label"), [("north", "ball"), ("south", "crate")])
def test_two_camera_robot_reprojects(two_cam: Harness, sensor: str, label: str) -> None:
    cam = two_cam.camera(sensor)
    seg = two_cam.run_until(cam.segmentation_topic)
    found = _ray_silhouettes(two_cam, cam, seg)
    seg_c, ray_c, centre = found[label]
    assert np.linalg.norm(seg_c - ray_c) <= 1.0
    if label == "ball":  # a sphere: its centre projects to its silhouette's centroid
        # 0.25 px: tight enough to catch a half-pixel (pixel-centre) convention error.
        assert np.linalg.norm(seg_c - centre) <= 0.25, (seg_c, centre)


def test_depth_cloud_is_exact_on_a_plane(two_cam: Harness) -> None:
    """Floor points must lie on z = 0 to 2 mm: a half-pixel error in the back-projection
    (pixel corner vs centre) shifts oblique floor points by ~1 cm, and ray distance
    mistaken for z-depth by several cm at the image edges."""
    cam = two_cam.camera("scanner")
    cloud = two_cam.run_until(cam.points_topic)
    t_map_opt = two_cam.ctx.tf.lookup("map", cam.frame_id, cloud.stamp)
    world_pts = transform_points(t_map_opt, cloud.points.astype(np.float64))
    vec = world_pts - t_map_opt[:3, 3]
    geom, _ = multi_ray(two_cam.world, t_map_opt[:3, 3],
                        vec / np.linalg.norm(vec, axis=1, keepdims=True))
    floor = geom == two_cam.world.model.geom("floor").id
    assert floor.sum() > 2000
    assert np.abs(world_pts[floor, 2]).max() < 2e-3


def test_render_scale_rescales_published_intrinsics(fixture_plan: RuntimePlan) -> None:
    plan = _with_bridge(fixture_plan, render_scale=0.5)
    h = start_harness(plan, FIXTURE_ROBOTS, FIXTURE_SCENES)
    cam = h.camera("north")
    img = h.run_until(cam.image_topic)
    k = cam.intrinsics
    assert img.data.shape == (k.height // 2, k.width // 2, 3) and img.data.dtype == np.uint8
    assert (img.fx, img.fy, img.cx, img.cy) == pytest.approx((k.fx / 2, k.fy / 2, k.cx / 2,
                                                              k.cy / 2))
    assert img.sensor == "north" and img.frame_id == "cam_north_optical_frame"
    h.executor.close()


def test_intrinsics_that_disagree_with_the_mjcf_camera_fault_at_start(
    fixture_plan: RuntimePlan,
) -> None:
    node = fixture_plan.component("sim_sensor_bridge")
    p = node.typed(SimSensorBridgeParams)
    bad = tuple(c.model_copy(update={"intrinsics": c.intrinsics.model_copy(
        update={"fx": c.intrinsics.fx * 1.1})}) if c.sensor == "south" else c for c in p.cameras)
    ex = build(_with_bridge(fixture_plan, cameras=bad), _fixture_ctx())
    fault = ex.start()
    assert fault is not None and isinstance(fault.exception, CameraMismatchError)
    assert "south" in str(fault.exception) and "cam_south" in str(fault.exception)


def test_nothing_renders_without_subscribers(fixture_plan: RuntimePlan) -> None:
    ctx = _fixture_ctx()
    ex = build(fixture_plan, ctx)
    assert ex.run(0.3).ok
    bridge = ex.component("sim_sensor_bridge")
    assert set(bridge.frame_counts().values()) == {0}
    assert ctx.bus.count("/tf") > 0  # TF is broadcast regardless
    ex.close()


def _fixture_ctx() -> RuntimeContext:
    return RuntimeContext(bus=Bus(), tf=TfBuffer(), seed=0, robots_dir=FIXTURE_ROBOTS,
                          scenes_dir=FIXTURE_SCENES, plan_hash="")


def _with_bridge(plan: RuntimePlan, **update: object) -> RuntimePlan:
    nodes = []
    for node in plan.components:
        if node.kind == "sim_sensor_bridge":
            p = node.typed(SimSensorBridgeParams).model_copy(update=update)
            node = node.model_copy(update={"params": p.model_dump(mode="json")})
        nodes.append(node)
    return plan.model_copy(update={"components": tuple(nodes)})


def test_bench_sensors_reports_every_camera() -> None:
    from openral_cfg.bench.sensors import measure, sensor_plan

    plan = sensor_plan(FIXTURE_ROBOTS, "two_cam_sim", False, "two_cam_room")
    out = measure(plan, FIXTURE_ROBOTS, FIXTURE_SCENES, 0.2)
    assert out["ticks"] == 10 and out["bridge_tick_ms"]["p95"] >= out["bridge_tick_ms"]["mean"] > 0
    assert {name: c["frames"] for name, c in out["cameras"].items()} == {
        "north": 2, "south": 2, "tool": 2, "scanner": 2}
    # The render floor: a bare mujoco.Renderer on each camera, and the bridge's ratio to it.
    for name, c in out["cameras"].items():
        assert c["floor_ms_per_frame"] > 0, name
        # Each figure is rounded to 3 decimals; the fixture's frames take tens of µs.
        assert c["over_floor"] == pytest.approx(c["ms_per_frame"] / c["floor_ms_per_frame"],
                                                rel=0.05, abs=2e-3), name
        assert c["floor_same_outputs_ms"] >= c["floor_ms_per_frame"], name
        if c["modality"] == "depth":  # plus the segmentation its pixels are dropped by
            assert c["floor_same_outputs_ms"] > c["floor_ms_per_frame"], name
