"""world_state on synthetic data: TF at the detection stamp (moving base), skip reasons,
merging and eviction. The voxel grid is built by hand in the base frame."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

# tests/unit is on sys.path (pytest's prepend import mode, no __init__.py).
from test_lifter import (
    CAM,
    RES,
    box_of,
    camera_pose,
    centre_of,
    cylinder,
    full_cylinder,
    surroundings,
)
from tf_script import TfScript

from openral_cfg.compiler.graph import make_node
from openral_cfg.compiler.plan import ComponentNode
from openral_cfg.components.world_state import WorldState
from openral_cfg.contracts.messages import (
    Detection2D,
    Detections,
    TransformStamped,
    VoxelGrid,
    WorldObjects,
)
from openral_cfg.description.models import (
    CapsuleShape,
    CollisionGeometry,
    Intrinsics,
    JointSpec,
)
from openral_cfg.geometry import invert_transform, make_transform
from openral_cfg.kinds.world_state import ArmOccluder, LiftCamera, WorldStateParams
from openral_cfg.perception.lifter import BoxQuery, LiftResult, lift_boxes
from openral_cfg.perception.recall import recall_object
from openral_cfg.perception.voxels import bin_points, grid_centres, grid_size
from openral_cfg.runtime.bus import Bus
from openral_cfg.runtime.component import RuntimeContext

SPEED = 0.5  # m/s sideways (map y): motion across the view, where a stale pose shows
OBJ_MAP = (2.5, 0.1)  # the object's xy in map: 1 m ahead of the base at t = 1
BOX_MIN = np.array([-0.4, -1.2, -0.1])
BOX_MAX = np.array([2.4, 1.2, 2.0])


def base_xy(t: float) -> np.ndarray:
    return np.array([1.5, -0.5 + SPEED * t, 0.0])


def make_tf(until: float = 3.0, with_camera: bool = True) -> TfScript:
    tf = TfScript()
    tf.set_transform(TransformStamped(0.0, "map", "odom", np.eye(4)), static=True)
    for t in np.arange(0.0, until + 1e-9, 0.02):
        tf.set_transform(TransformStamped(float(t), "odom", "base_link",
                                          make_transform(None, base_xy(t))))
        if with_camera:
            tf.set_transform(TransformStamped(float(t), "base_link", "cam_optical_frame",
                                              invert_transform(camera_pose())))
    return tf


def scene_map() -> tuple[np.ndarray, np.ndarray]:
    """Map-frame surface points (as the depth sensor sees them) and the object outline."""
    shift = base_xy(1.0)
    local = (OBJ_MAP[0] - shift[0], OBJ_MAP[1] - shift[1])  # test_lifter's layout at t=1
    return (np.concatenate([cylinder(local), surroundings()]) + shift,
            full_cylinder(local) + shift)


def grid_at(stamp: float, points_map: np.ndarray) -> VoxelGrid:
    t_base_from_map = make_transform(None, -base_xy(stamp))
    pts = points_map @ t_base_from_map[:3, :3].T + t_base_from_map[:3, 3]
    size = grid_size(BOX_MIN, BOX_MAX, RES)
    return VoxelGrid(stamp=stamp, frame_id="base_link", origin=BOX_MIN, resolution=RES,
                     size=size, occupancy=bin_points(pts, BOX_MIN, RES, size))


def detection(stamp: float, outline_map: np.ndarray, sensor: str = "cam",
              label: str = "mug") -> Detection2D:
    t_cam_from_map = camera_pose() @ make_transform(None, -base_xy(stamp))
    box = box_of(outline_map, t_cam_from_map)
    return Detection2D(label, 0.9, box, sensor, stamp, 320, 240)


def world_state(tf: TfScript, bus: Bus | None = None, **overrides) -> WorldState:
    k = Intrinsics(width=CAM.width, height=CAM.height, fx=CAM.fx, fy=CAM.fy, cx=CAM.cx,
                   cy=CAM.cy)
    params = WorldStateParams(map_frame="map", base_frame="base_link",
                              cameras=(LiftCamera(sensor_id="cam", frame_id="cam_optical_frame",
                                                  intrinsics=k),), **overrides)
    node = make_node("world_state", params)
    ctx = RuntimeContext(bus=bus or Bus(), seed=0, robots_dir=Path("."),
                         scenes_dir=Path("."), plan_hash="")
    ws = WorldState(node, ctx)
    ws.start()
    tf.feed(ctx.bus)  # the world state knows TF only from /tf and /tf_static
    return ws


def feed(ws: WorldState, t: float, grid: VoxelGrid | None, dets: list[Detection2D]) -> None:
    p = ws.params
    if grid is not None:
        ws.ctx.bus.publish(p.voxels_topic, grid)
    if dets:
        ws.ctx.bus.publish(p.detections_topic, Detections(dets[0].stamp, dets[0].sensor_id,
                                                          tuple(dets)))
    ws.step(t)


def truth_map() -> np.ndarray:
    return centre_of(OBJ_MAP)


def test_lift_uses_tf_at_the_detection_stamp_while_the_base_moves():
    tf = make_tf()
    points, outline = scene_map()
    ws = world_state(tf, report_after_observations=1)  # one lift, reported as it is
    stamp = 1.0
    # The grid is 0.2 s older than the detection: the base moved 10 cm in between.
    feed(ws, 1.2, grid_at(0.8, points), [detection(stamp, outline)])
    (obj,) = ws.detected_objects
    at_stamp_error = np.linalg.norm(np.array(obj.xyz) - truth_map())
    assert at_stamp_error < 0.03

    # The same lift with the latest TF (what a "lookup latest" would give at t = 1.2).
    latest = 1.2
    grid = grid_at(0.8, points)
    centres_grid = grid_centres(grid.occupancy, grid.origin, grid.resolution)
    t_map_from_base_latest = tf.lookup("map", "base_link", latest)
    t_map_from_grid = tf.lookup("map", "base_link", 0.8)
    t_base_from_grid = invert_transform(t_map_from_base_latest) @ t_map_from_grid
    centres = centres_grid @ t_base_from_grid[:3, :3].T + t_base_from_grid[:3, 3]
    det = detection(stamp, outline)
    (wrong,) = lift_boxes(centres, RES, CAM, tf.lookup("cam_optical_frame", "base_link", latest),
                          t_map_from_base_latest, [BoxQuery("mug", det.bbox_xyxy, (320, 240))])
    # 0.2 s at 0.5 m/s is 10 cm of base motion across the view.
    assert not isinstance(wrong, LiftResult) or \
        np.linalg.norm(wrong.center_map - truth_map()) > max(0.05, 2 * at_stamp_error)


def test_skip_reasons_no_voxels_stale_unknown_sensor_and_tf_missing():
    points, outline = scene_map()
    ws = world_state(make_tf())
    feed(ws, 1.0, None, [detection(1.0, outline)])
    assert [s.reason for s in ws.skipped] == ["no_voxels"]
    feed(ws, 2.0, grid_at(0.5, points), [detection(2.0, outline)])
    assert ws.skipped[-1].reason == "stale_voxels"
    feed(ws, 1.0, grid_at(1.0, points), [detection(1.0, outline, sensor="front_depth")])
    assert ws.skipped[-1].reason == "unknown_sensor_id"
    assert ws.detected_objects == ()

    no_cam = world_state(make_tf(with_camera=False))
    feed(no_cam, 1.0, grid_at(1.0, points), [detection(1.0, outline)])
    assert no_cam.skipped[-1].reason == "tf_missing"
    # A stamp the TF buffer cannot answer (beyond its newest transform) is refused too.
    ws2 = world_state(make_tf(until=1.0))
    feed(ws2, 2.0, grid_at(1.5, points), [detection(1.5, outline)])
    assert ws2.skipped[-1].reason == "tf_missing"


def test_over_capacity_grid_is_no_voxels():
    _, outline = scene_map()
    ws = world_state(make_tf())
    grid = VoxelGrid(stamp=1.0, frame_id="base_link", origin=BOX_MIN, resolution=RES,
                     size=(1, 1, 1), occupancy=np.zeros((0, 0, 0), np.uint8),
                     status="over_capacity", detail="too big")
    feed(ws, 1.0, grid, [detection(1.0, outline)])
    assert ws.skipped[-1].reason == "no_voxels"
    assert "over_capacity" in ws.skipped[-1].detail


def test_repeated_detections_merge_into_one_track_and_publish_each_tick():
    points, outline = scene_map()
    bus = Bus()
    ws = world_state(make_tf(), bus)
    for i, t in enumerate((1.0, 1.2, 1.4)):
        feed(ws, t, grid_at(t, points), [detection(t, outline)])
        msg = bus.latest(ws.params.objects_topic)
        assert isinstance(msg, WorldObjects) and msg.stamp == t
        if i == 0:  # seen once: not an object yet (report_after_observations = 2)
            assert msg.objects == () and len(ws.tracks) == 1
            continue
        assert len(msg.objects) == 1 and msg.objects[0].observations == i + 1
    ws.step(1.6)  # no new detection: still published, memory kept
    assert bus.latest(ws.params.objects_topic).stamp == 1.6
    (obj,) = ws.detected_objects
    assert obj.observations == 3 and obj.last_seen == pytest.approx(1.4)
    assert recall_object(ws.detected_objects, "mug").found


def test_track_in_view_but_not_seen_is_evicted():
    points, outline = scene_map()
    ws = world_state(make_tf(), evict_after_ticks=3, report_after_observations=1)
    feed(ws, 1.0, grid_at(1.0, points), [detection(1.0, outline)])
    assert len(ws.detected_objects) == 1
    for k in range(3):  # frames that show a bowl in a corner and no mug
        stamp = 1.1 + 0.02 * k
        assert len(ws.detected_objects) == 1
        feed(ws, stamp, grid_at(1.1, points),
             [Detection2D("bowl", 0.8, (0.0, 0.0, 10.0, 10.0), "cam", stamp, 320, 240)])
    assert ws.detected_objects == ()


def test_a_ghost_seen_once_is_never_an_object_and_a_second_sighting_confirms_it():
    points, outline = scene_map()
    ws = world_state(make_tf())
    # One frame in which the detector calls the mug a bowl (a false detection), then
    # frames of the mug only.
    feed(ws, 1.0, grid_at(1.0, points), [detection(1.0, outline, label="bowl")])
    assert ws.detected_objects == () and [t.label for t in ws.tracks.values()] == ["bowl"]
    for t in (1.1, 1.2, 1.3):
        feed(ws, t, grid_at(t, points), [detection(t, outline)])
    assert [(o.label, o.observations) for o in ws.detected_objects] == [("mug", 3)]
    assert not recall_object(ws.detected_objects, "bowl").found
    # The ghost is one sighting short of an object: with the threshold at 1 it would be.
    assert "bowl" in {t.label for t in ws.tracks.values()}
    assert ws.params.report_after_observations == 2


@pytest.mark.parametrize("held", [None, 7])
def test_two_tracks_of_one_object_become_one_with_the_older_id(held: int | None):
    """With ``held`` the hand holds the younger of the two: the one object stays held."""
    from openral_cfg.components.world_state import Track

    points, outline = scene_map()
    ws = world_state(make_tf())
    truth = truth_map()
    tiny = np.full(3, 0.01)
    # Two tracks 9 cm apart: beyond merge_distance_m (8 cm) and not overlapping, as two
    # first lifts of one object on either side of it leave them.
    ws.tracks = {
        4: Track(4, "mug", truth + np.array([0.045, 0, 0]), tiny.copy(), 0.5, 1, 0.9),
        7: Track(7, "mug", truth - np.array([0.045, 0, 0]), tiny.copy(), 0.6, 2, 0.9),
    }
    ws._next_id = 8
    ws.held = held
    assert ws._near(ws.tracks[4].xyz, tiny, ws.tracks[7]) is None
    feed(ws, 1.0, grid_at(1.0, points), [detection(1.0, outline)])
    # The lift joins one track and pulls it within 8 cm of the other: one object.
    (obj,) = ws.detected_objects
    assert obj.track_id == 4 and obj.observations == 4 and obj.confidence == 0.9
    assert list(ws.tracks) == [4]
    assert np.linalg.norm(np.array(obj.xyz) - truth) < 0.03
    assert (obj.held, ws.held) == ((False, None) if held is None else (True, 4))



def _camera_in_map(stamp: float) -> np.ndarray:
    t_cam_from_map = camera_pose() @ make_transform(None, -base_xy(stamp))
    return invert_transform(t_cam_from_map)[:3, 3]


@pytest.mark.parametrize(("ahead_m", "aside_m", "tracks_after"), [
    (0.30, 0.0, [4]),        # on the box's ray, 30 cm in front: the object the box shows
    (0.30, 0.25, [4, 5]),    # 25 cm beside the ray: outside the box, another object
])
def test_a_lift_that_lands_away_from_the_object_its_box_shows_joins_that_track(
        ahead_m: float, aside_m: float, tracks_after: list[int]):
    """Issue 17 part 4: after a mug grab the banana was reported twice. Its box's lift
    alternated between the banana and cells in front of it, the track drifted onto those,
    and the next true lift, 17 cm from the drifted track, opened a second banana. One box
    shows one object: a lift that joins no track in reach joins the reported track its
    box alone shows."""
    from openral_cfg.components.world_state import Track

    points, outline = scene_map()
    ws = world_state(make_tf())
    truth = truth_map()
    towards_camera = _camera_in_map(1.0) - truth
    towards_camera /= np.linalg.norm(towards_camera)
    beside = np.cross(towards_camera, [0.0, 0.0, 1.0])
    beside /= np.linalg.norm(beside)
    away = truth + ahead_m * towards_camera + aside_m * beside
    tiny = np.full(3, 0.01)
    ws.tracks = {4: Track(4, "mug", away, tiny.copy(), 0.5, 2, 0.9)}
    ws._next_id = 5
    assert ws._near(truth, tiny, ws.tracks[4]) is None  # beyond reach of the lift
    feed(ws, 1.0, grid_at(1.0, points), [detection(1.0, outline)])
    assert sorted(ws.tracks) == tracks_after
    if tracks_after == [4]:
        assert ws.tracks[4].observations == 3
        # It moves towards the lift (the running mean over the first observations).
        assert np.linalg.norm(ws.tracks[4].xyz - truth) < 0.7 * ahead_m


def test_a_held_track_is_reported_held_and_not_evicted_while_the_hand_hides_it():
    from openral_cfg import topics as T
    from openral_cfg.contracts.messages import GraspDeclaration

    points, outline = scene_map()
    ws = world_state(make_tf(), evict_after_ticks=3, report_after_observations=1,
                     held_topic=T.HELD)
    feed(ws, 1.0, grid_at(1.0, points), [detection(1.0, outline)])
    (obj,) = ws.detected_objects
    assert not obj.held
    ws.ctx.bus.publish(T.HELD, GraspDeclaration(1.05, obj.track_id, "mug", True, "task"))

    def unseen(k: int) -> None:  # frames that show a bowl in a corner and no mug
        stamp = 1.1 + 0.02 * k
        feed(ws, stamp, grid_at(1.1, points),
             [Detection2D("bowl", 0.8, (0.0, 0.0, 10.0, 10.0), "cam", stamp, 320, 240)])

    for k in range(5):
        unseen(k)
    (obj,) = ws.detected_objects
    assert obj.held and obj.track_id == ws.held
    # Let go: the next 3 frames that miss it evict it, as any track.
    ws.ctx.bus.publish(T.HELD, GraspDeclaration(1.3, obj.track_id, "mug", False, "task"))
    for k in range(5, 7):
        unseen(k)
        assert [o.held for o in ws.detected_objects] == [False]
    unseen(7)
    assert ws.detected_objects == ()


def arm_occluder() -> ArmOccluder:
    """One capsule on a link that turns about the base's z: at 0 rad it stands between
    the camera (base (0, 0, 1.2)) and the object (about 1 m ahead, on the counter); at
    90 deg it is beside the robot, out of the camera's view."""
    joint = JointSpec(name="arm_yaw", joint_type="revolute", parent_link="base_link",
                      child_link="arm_link", position_limits=(-3.0, 3.0), velocity_limit=1.0)
    shape = CapsuleShape(shape="capsule", radius_m=0.08, length_m=0.1)
    return ArmOccluder(joints=(joint,), collision_geometry=(CollisionGeometry(
        link_name="arm_link", shape=shape, origin_xyz_rpy=(0.5, 0.025, 1.03, 0, 0, 0)),))


def test_a_track_the_arm_hides_is_not_missing_and_is_evicted_once_the_arm_moves_away():
    from openral_cfg import topics as T
    from openral_cfg.contracts.messages import JointState

    points, outline = scene_map()
    ws = world_state(make_tf(), evict_after_ticks=3, report_after_observations=1,
                     arm=arm_occluder())
    feed(ws, 1.0, grid_at(1.0, points), [detection(1.0, outline)])
    (obj,) = ws.detected_objects

    def unseen(k: int, yaw: float) -> None:  # a bowl in a corner and no mug
        stamp = 1.1 + 0.02 * k
        ws.ctx.bus.publish(T.JOINT_STATES, JointState(stamp, ("arm_yaw",), np.array([yaw]),
                                                      np.zeros(1)))
        feed(ws, stamp, grid_at(1.1, points),
             [Detection2D("bowl", 0.8, (0.0, 0.0, 10.0, 10.0), "cam", stamp, 320, 240)])

    for k in range(6):
        unseen(k, 0.0)
    assert [o.track_id for o in ws.detected_objects] == [obj.track_id]
    assert ws.hidden == 6
    for k in range(6, 8):  # the arm turned away: the same frames are misses now
        unseen(k, np.pi / 2)
        assert [o.track_id for o in ws.detected_objects] == [obj.track_id]
    unseen(8, np.pi / 2)
    assert ws.detected_objects == () and ws.hidden == 6


def test_without_a_joint_state_near_the_stamp_the_arm_hides_nothing():
    from openral_cfg import topics as T
    from openral_cfg.contracts.messages import JointState

    points, outline = scene_map()
    ws = world_state(make_tf(), evict_after_ticks=3, report_after_observations=1,
                     arm=arm_occluder())
    feed(ws, 1.0, grid_at(1.0, points), [detection(1.0, outline)])
    # The arm's last state is 0.12 s older than the frames: more than the 0.1 s allowed.
    ws.ctx.bus.publish(T.JOINT_STATES, JointState(0.98, ("arm_yaw",), np.zeros(1),
                                                  np.zeros(1)))
    for k in range(3):
        stamp = 1.1 + 0.02 * k
        feed(ws, stamp, grid_at(1.1, points),
             [Detection2D("bowl", 0.8, (0.0, 0.0, 10.0, 10.0), "cam", stamp, 320, 240)])
    assert ws.detected_objects == () and ws.hidden == 0


# -- the (sim) detector that feeds it ---------------------------------------------------

def detector(seed: int = 0, **overrides):
    from openral_cfg.components.object_detector import ObjectDetector
    from openral_cfg.kinds.object_detector import ObjectDetectorParams

    params = ObjectDetectorParams(sensor_id="cam", image_topic="/openral/cameras/cam/image",
                                  segmentation_topic="/openral/cameras/cam/segmentation",
                                  min_visible_pixels=4, **overrides)
    n = ComponentNode(name="object_detector", kind="object_detector",
                      params=params.model_dump(mode="json"),
                      publishes=(params.detections_topic,),
                      subscribes=(params.image_topic, params.segmentation_topic))
    ctx = RuntimeContext(bus=Bus(), seed=seed, robots_dir=Path("."),
                         scenes_dir=Path("."), plan_hash="")
    d = ObjectDetector(n, ctx)
    d.start()
    return d


def frame(stamp: float, sensor: str = "cam"):
    from openral_cfg.contracts.messages import Image, Segmentation

    ids = np.zeros((240, 320), dtype=np.int32)
    ids[100:120, 10:20] = 1  # mug: columns 10..19, rows 100..119
    ids[5:6, 5:7] = 2  # two pixels of a bowl: below min_visible_pixels
    img = Image(stamp, sensor, f"{sensor}_optical_frame", np.zeros((240, 320, 3), np.uint8),
                CAM.fx, CAM.fy, CAM.cx, CAM.cy)
    return img, Segmentation(stamp, sensor, ids, {1: "mug", 2: "bowl"})


def run_detector(d, *frames):
    out = d.ctx.bus.subscribe(d.params.detections_topic, "probe")
    for img, seg in frames:
        d.ctx.bus.publish(d.params.image_topic, img)
        d.ctx.bus.publish(d.params.segmentation_topic, seg)
        d.step(img.stamp)
    return out.drain()


def test_detector_boxes_are_exclusive_and_stamped_with_its_camera_and_the_image():
    (msg,) = run_detector(detector(), frame(0.4))
    (det,) = msg.detections
    assert det.label == "mug" and det.bbox_xyxy == (10.0, 100.0, 20.0, 120.0)
    assert det.sensor_id == "cam" and det.stamp == 0.4 and msg.stamp == 0.4
    assert (det.image_width, det.image_height) == (320, 240)
    assert not hasattr(det, "xyz")  # no 3-D ground truth leaves the detector


def test_detector_ignores_images_of_another_sensor():
    assert run_detector(detector(), frame(0.4, sensor="front_depth")) == []


def test_detector_noise_is_seeded_per_component():
    noisy = {"box_jitter_px": 2.0, "false_positive_rate": 1.0}
    boxes = [tuple(d.bbox_xyxy for d in m.detections)
             for m in run_detector(detector(7, **noisy), frame(0.2), frame(0.4))]
    again = [tuple(d.bbox_xyxy for d in m.detections)
             for m in run_detector(detector(7, **noisy), frame(0.2), frame(0.4))]
    other = [tuple(d.bbox_xyxy for d in m.detections)
             for m in run_detector(detector(8, **noisy), frame(0.2), frame(0.4))]
    assert boxes == again and boxes != other
    assert all(m.detections == () for m in run_detector(
        detector(drop_probability=0.999999), frame(0.2)))
