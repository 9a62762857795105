"""world_state: lifts 2-D detections against the voxel map and keeps an object memory.

Per Detections message (one camera, one stamp):

- intrinsics by ``sensor_id`` from the plan's ``cameras`` (unknown -> "unknown_sensor_id");
- the newest VoxelGrid: none or without usable cells -> "no_voxels"; its stamp more
  than ``voxel_staleness_s`` from the detection's -> "stale_voxels";
- TF AT THE DETECTION'S STAMP: T_cam_from_base = lookup(camera frame, base, stamp) and
  T_map_from_base = lookup(map, base, stamp); plus T_map_from_grid at the GRID's stamp,
  because the grid's cells are base-frame coordinates of the base pose when the grid was
  made, and the base may have moved since (any TfError -> "tf_missing"). The camera pose
  is never taken from "latest": at 0.5 m/s one 5 Hz tick of lag is 10 cm.
- one lifter call for all boxes of the message (projection shared), lifter.lift_boxes.

Memory: a lifted object merges into the track with the same label whose centre is within
``merge_distance_m`` or whose box overlaps it (nearest wins), else opens a track.
Position and extent are a running mean over the first 5 observations and then an
exponential average (weight 0.2, so a moved object follows within a few frames);
confidence is the max seen; observations counts merges. Eviction: a track that should be
in view of the camera (its centre in front of the camera and inside the image) but has no
same-label box around its projection in that camera's message counts a miss; after
``evict_after_ticks`` consecutive misses it is dropped (without a depth box, no
occlusion reasoning: an object hidden behind another for that long is forgotten, and
re-found when seen again).

Geometry (issue 17, perception/object_geometry.py): with a ``cloud_topic``, each lifted
box also gets the depth camera's points inside its frustum (cloud put in map with TF at
the cloud's stamp, projected through the detection camera at the detection's stamp),
segmented in 3-D and fitted with a tight oriented box on the support surface. A track
keeps its object points (union over views) and refits, so the box improves with views;
the points are reset when the object has moved. A reported track's xyz, extent (along
its axis, across, height) and yaw are that box; without geometry, the lifter's centre
and map-axis-aligned extent (yaw 0). Association still uses the lifted centre and box.

Tracks that stay true: a track is reported once observed ``min_observations`` times,
and dropped at its first miss until then (a one-frame false detection never shows);
once reported, a track with a depth box counts a miss only when the depth cloud shows
its spot empty (the arm hiding it from the detection camera is not the object gone);
after every message, two tracks of one label whose lifted centres are within
``merge_distance_m`` or whose boxes overlap merge into the older one; the track the
task controller declares grasped (``grasp_topic``) is reported ``held``, is never
evicted while held and keeps its last geometry (the hand is in its box), and a
same-label lift within ``HELD_GATE_M`` of it is the held object moving with the hand.

Publishes WorldObjects on ``objects_topic`` every tick (the bus keeps the latest), and
exposes ``detected_objects`` and ``skipped`` (recent skips, newest last).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Literal

import numpy as np

from openral_cfg.contracts.messages import (
    DetectedObject,
    Detection2D,
    Detections,
    GraspDeclaration,
    PointCloud,
    SkippedDetection,
    VoxelGrid,
    WorldObjects,
)
from openral_cfg.geometry import Pinhole, invert_transform, oriented_box_aabb
from openral_cfg.kinds.world_state import LiftCamera, WorldStateParams
from openral_cfg.perception.lifter import (
    BoxQuery,
    LiftConfig,
    LiftResult,
    lift_boxes,
    scale_box,
    voxel_set_from_grid,
    voxel_set_from_points,
)
from openral_cfg.perception.object_geometry import (
    GeometryConfig,
    ObjectGeometry,
    cloud_to_map,
    fit_box,
    in_box,
    pixel_footprint,
    project,
    select_object,
    thin,
)
from openral_cfg.runtime.component import Component
from openral_cfg.runtime.tf import TfError

SkipReason = Literal["stale_voxels", "no_voxels", "tf_missing", "unknown_sensor_id"]
EMA_AFTER = 5
EMA_WEIGHT = 0.2
SKIP_HISTORY = 256
CLOUD_HISTORY = 4  # clouds kept to pair with detections (5 Hz depth, 5 Hz detector)
MOVED_M = 0.03  # a view's box centre this far from the track's: the object moved
HELD_GATE_M = 0.3  # a held object moves with the hand
SPOT_MIN_POINTS = 4  # depth points in a box's inner footprint to judge it empty or not
SPOT_ABOVE_M = 0.01  # higher than this above the support: the object, not the support


@dataclass(frozen=True)
class ViewPoints:
    """One view's segmented object points (map) and what fitting them needs."""

    points: np.ndarray  # (k, 3)
    support_z: float
    pixel_m: float  # one depth pixel's footprint at the object


@dataclass
class Track:
    track_id: int
    label: str
    xyz: np.ndarray  # lifted centre (association)
    extent: np.ndarray  # lifted map-axis-aligned box (association)
    confidence: float
    observations: int
    last_seen: float
    misses: int = 0
    held: bool = False
    points: np.ndarray | None = None  # (k, 3) object points of every view so far
    support_z: float = 0.0
    pixel_m: float = 0.0
    geometry: ObjectGeometry | None = None

    def absorb(self, xyz: np.ndarray, extent: np.ndarray, conf: float, stamp: float) -> None:
        self.observations += 1
        w = 1.0 / self.observations if self.observations <= EMA_AFTER else EMA_WEIGHT
        self.xyz = (1.0 - w) * self.xyz + w * xyz
        self.extent = (1.0 - w) * self.extent + w * extent
        self.confidence = max(self.confidence, conf)
        self.last_seen = max(self.last_seen, stamp)
        self.misses = 0

    def absorb_view(self, view: ViewPoints, cap: int) -> None:
        """Add one view's object points and refit; start over if the object moved."""
        if self.held:
            return  # the hand is in the object's box: its points are not the object's
        single = fit_box(view.points, view.support_z, view.pixel_m)
        g = self.geometry
        if self.points is None or g is None or \
                float(np.linalg.norm(single.centre[:2] - g.centre[:2])) > MOVED_M:
            self.points, self.support_z, self.pixel_m = view.points, view.support_z, view.pixel_m
            self.geometry = single
            return
        self.points = thin(np.concatenate([self.points, view.points]))[-cap:]
        self.support_z = 0.8 * self.support_z + 0.2 * view.support_z
        self.pixel_m = min(self.pixel_m, view.pixel_m)  # the finest view's pixel
        self.geometry = fit_box(self.points, self.support_z, self.pixel_m)

    def frozen(self, frame_id: str) -> DetectedObject:
        g = self.geometry
        xyz, extent, yaw = (self.xyz, self.extent, 0.0) if g is None else \
            (g.centre, g.size, g.yaw)
        return DetectedObject(
            track_id=self.track_id, label=self.label,
            xyz=(float(xyz[0]), float(xyz[1]), float(xyz[2])),
            extent=(float(extent[0]), float(extent[1]), float(extent[2])),
            confidence=float(self.confidence), frame_id=frame_id,
            observations=self.observations, last_seen=float(self.last_seen),
            yaw=float(yaw), held=self.held)


def pinhole(cam: LiftCamera) -> Pinhole:
    k = cam.intrinsics
    return Pinhole.of(k)


class _GridCache:
    """The latest grid's occupied cells as a lifter VoxelSet (block-grouped float32
    rows), built once per grid and shared by every lift until the next grid."""

    def __init__(self) -> None:
        self.grid: VoxelGrid | None = None
        self.voxels = voxel_set_from_points(np.zeros((0, 3)), 1.0)

    def update(self, grid: VoxelGrid) -> None:
        if grid is self.grid:
            return
        self.grid = grid
        if grid.status == "ok":
            self.voxels = voxel_set_from_grid(grid.occupancy, grid.origin, grid.resolution)
        else:
            self.voxels = voxel_set_from_points(np.zeros((0, 3)), grid.resolution)


class WorldState(Component[WorldStateParams]):
    params_model = WorldStateParams

    def start(self) -> None:
        p = self.params
        self._dets = self.ports.subscribe(p.detections_topic)
        self._voxels = self.ports.subscribe(p.voxels_topic)
        self._tf = self.ports.tf_listener()
        self._out = self.ports.publisher(p.objects_topic)
        self.cameras = {c.sensor_id: c for c in p.cameras}
        self.cfg = LiftConfig(min_voxels=p.min_voxels)
        self.geometry_cfg = GeometryConfig()
        self._clouds = self.ports.subscribe(p.cloud_topic) if p.cloud_topic else None
        self._grasps = self.ports.subscribe(p.grasp_topic) if p.grasp_topic else None
        self.cloud_history: deque[PointCloud] = deque(maxlen=CLOUD_HISTORY)
        self._cloud_map: dict[float, tuple[np.ndarray, np.ndarray] | None] = {}
        self._merged_into: dict[int, int] = {}
        self.cache = _GridCache()
        self.tracks: dict[int, Track] = {}
        self._next_id = 1
        self.skipped: deque[SkippedDetection] = deque(maxlen=SKIP_HISTORY)
        self.lifted = 0

    @property
    def detected_objects(self) -> tuple[DetectedObject, ...]:
        """The reported tracks: observed min_observations times, or held."""
        n = self.params.min_observations
        return tuple(self.tracks[k].frozen(self.params.map_frame) for k in sorted(self.tracks)
                     if self.tracks[k].observations >= n or self.tracks[k].held)

    def step(self, t: float) -> None:
        for grid in self._voxels.drain():
            self.cache.update(grid)
        if self._clouds is not None:
            for cloud in self._clouds.drain():
                self.cloud_history.append(cloud)
        if self._grasps is not None:
            for decl in self._grasps.drain():
                self._declare(decl)
        tick_skips: list[SkippedDetection] = []
        for msg in self._dets.drain():
            tick_skips.extend(self.process(msg))
        self.skipped.extend(tick_skips)
        self._out.publish(WorldObjects(
            stamp=t, objects=self.detected_objects, skipped=tuple(tick_skips)))

    # -- one message -------------------------------------------------------------
    def process(self, msg: Detections) -> list[SkippedDetection]:
        by_sensor: dict[tuple[str, float], list[Detection2D]] = {}
        for det in msg.detections:
            by_sensor.setdefault((det.sensor_id, float(det.stamp)), []).append(det)
        skips: list[SkippedDetection] = []
        for (sensor_id, stamp), dets in by_sensor.items():
            skips.extend(self._process_camera(sensor_id, stamp, dets))
        return skips

    def _process_camera(self, sensor_id: str, stamp: float, dets: list[Detection2D]
                        ) -> list[SkippedDetection]:
        def skip_all(reason: SkipReason, detail: str) -> list[SkippedDetection]:
            return [SkippedDetection(d.label, sensor_id, stamp, reason, detail) for d in dets]

        cam = self.cameras.get(sensor_id)
        if cam is None:
            return skip_all("unknown_sensor_id", f"no lift camera {sensor_id!r} in the plan "
                            f"(known: {', '.join(sorted(self.cameras)) or 'none'})")
        grid = self.cache.grid
        if grid is None or grid.status != "ok":
            detail = "no voxel grid received" if grid is None else \
                f"voxel grid status {grid.status}: {grid.detail}"
            return skip_all("no_voxels", detail)
        age = abs(stamp - grid.stamp)
        if age > self.params.voxel_staleness_s:
            return skip_all("stale_voxels", f"voxel grid is {age:.3f} s from the detection "
                            f"(limit {self.params.voxel_staleness_s:g} s)")
        p = self.params
        try:
            t_cam_from_base = self._tf.lookup(cam.frame_id, p.base_frame, stamp)
            t_map_from_base = self._tf.lookup(p.map_frame, p.base_frame, stamp)
            t_map_from_grid = self._tf.lookup(p.map_frame, grid.frame_id, grid.stamp)
        except TfError as exc:
            return skip_all("tf_missing", str(exc))
        # Grid cells -> base at the detection stamp (the base may have moved since).
        t_base_from_grid = invert_transform(t_map_from_base) @ t_map_from_grid
        camera = pinhole(cam)
        queries = [BoxQuery(d.label, d.bbox_xyxy, (d.image_width, d.image_height))
                   for d in dets]
        results = lift_boxes(self.cache.voxels, grid.resolution, camera,
                             t_cam_from_base @ t_base_from_grid, t_map_from_grid, queries,
                             self.cfg)
        t_cam_from_map = t_cam_from_base @ invert_transform(t_map_from_base)
        cloud = self._cloud_near(stamp)
        # The cloud in this camera's pixels, once for all boxes of the message.
        seen = None if cloud is None else (*cloud, project(cloud[0], t_cam_from_map, camera))
        skips: list[SkippedDetection] = []
        for det, res in zip(dets, results, strict=True):
            if isinstance(res, LiftResult):
                view = None if seen is None else self._view(seen, det, res, camera)
                self._merge(det, res, stamp, view)
                self.lifted += 1
            else:
                skips.append(SkippedDetection(det.label, sensor_id, stamp, res.reason,
                                              res.detail))
        self._age_tracks(dets, camera, t_cam_from_map, cloud)
        self._merge_tracks()
        return skips

    # -- geometry ------------------------------------------------------------------
    def _cloud_near(self, stamp: float) -> tuple[np.ndarray, np.ndarray] | None:
        """(map points, camera origin in map) of the cloud nearest ``stamp`` within
        voxel_staleness_s, TF at the cloud's own stamp; cached per cloud."""
        if not self.cloud_history:
            return None
        cloud = min(self.cloud_history, key=lambda c: abs(c.stamp - stamp))
        if abs(cloud.stamp - stamp) > self.params.voxel_staleness_s:
            return None
        key = float(cloud.stamp)
        if key not in self._cloud_map:
            try:
                t = self._tf.lookup(self.params.map_frame, cloud.frame_id, cloud.stamp)
                self._cloud_map[key] = (cloud_to_map(cloud.points, t), t[:3, 3].copy())
            except TfError:
                self._cloud_map[key] = None
            for old in sorted(self._cloud_map)[:-CLOUD_HISTORY]:
                del self._cloud_map[old]
        return self._cloud_map[key]

    def _view(self, cloud: tuple[np.ndarray, np.ndarray, np.ndarray], det: Detection2D,
              res: LiftResult, camera: Pinhole) -> ViewPoints | None:
        """This box's object points from the cloud (map points, the depth camera's
        origin in map, their pixels in the detection camera)."""
        points, origin, uv = cloud
        box = scale_box(BoxQuery(det.label, det.bbox_xyxy, (det.image_width,
                                                           det.image_height)), camera)
        inside = points[in_box(uv, box)]
        found = select_object(inside, res.center_map, self.geometry_cfg)
        if found is None:
            return None
        obj, support = found
        k = self.params.cloud_intrinsics
        f = min(k.fx, k.fy) if k is not None else camera.fx
        return ViewPoints(obj, support, pixel_footprint(obj, origin, f))

    def _declare(self, decl: GraspDeclaration) -> None:
        tid = self._merged_into.get(decl.track_id, decl.track_id)
        for tr in self.tracks.values():
            if decl.active and tr.track_id == tid and tr.label == decl.label:
                tr.held = True
            elif not decl.active and tr.track_id == tid:
                tr.held = False

    # -- memory ------------------------------------------------------------------
    def _merge(self, det: Detection2D, res: LiftResult, stamp: float,
               view: ViewPoints | None = None) -> None:
        best, best_d = None, np.inf
        for tr in self.tracks.values():
            if tr.label != det.label:
                continue
            d = float(np.linalg.norm(tr.xyz - res.center_map))
            overlap = bool(np.all(np.abs(tr.xyz - res.center_map)
                                  < (tr.extent + res.extent) / 2.0))
            if (d < self.params.merge_distance_m or overlap or (tr.held and d < HELD_GATE_M)) \
                    and d < best_d:
                best, best_d = tr, d
        if best is None:
            best = Track(self._next_id, det.label, res.center_map.copy(), res.extent.copy(),
                         det.confidence, 1, stamp)
            self.tracks[self._next_id] = best
            self._next_id += 1
        else:
            best.absorb(res.center_map, res.extent, det.confidence, stamp)
        if view is not None:
            best.absorb_view(view, self.geometry_cfg.max_track_points)

    def _merge_tracks(self) -> None:
        """Two tracks of one label whose lifted centres are within merge_distance_m, or
        whose boxes overlap, are one object: the younger joins the older."""
        ids = sorted(self.tracks)
        for i, a in enumerate(ids):
            for b in ids[i + 1:]:
                ta, tb = self.tracks.get(a), self.tracks.get(b)
                if ta is None or tb is None or ta.label != tb.label:
                    continue
                d = float(np.linalg.norm(ta.xyz - tb.xyz))
                if d < self.params.merge_distance_m or _boxes_overlap(ta, tb):
                    self._join(ta, tb)

    def _join(self, keep: Track, gone: Track) -> None:
        if gone.held and not keep.held:
            keep, gone = gone, keep  # the declared track keeps its id (kernel, task)
        n = keep.observations + gone.observations
        keep.xyz = (keep.observations * keep.xyz + gone.observations * gone.xyz) / n
        keep.extent = np.maximum(keep.extent, gone.extent)
        keep.observations = n
        keep.confidence = max(keep.confidence, gone.confidence)
        keep.last_seen = max(keep.last_seen, gone.last_seen)
        keep.misses = min(keep.misses, gone.misses)
        keep.held = keep.held or gone.held
        if keep.geometry is None and gone.geometry is not None:
            keep.points, keep.support_z, keep.pixel_m = gone.points, gone.support_z, gone.pixel_m
            keep.geometry = gone.geometry
        del self.tracks[gone.track_id]
        self._merged_into[gone.track_id] = keep.track_id

    def _age_tracks(self, dets: list[Detection2D], camera: Pinhole,
                    t_cam_from_map: np.ndarray,
                    cloud: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        """Count a miss for every track this camera should see but no same-label box
        covers; evict after evict_after_ticks consecutive misses. A reported track with
        a depth box counts a miss only when the depth cloud shows its spot empty (the
        support seen where it stood): the arm hiding it from the detection camera is no
        evidence it is gone (the robot's pixels are not in the cloud)."""
        if not self.tracks:
            return
        ids = sorted(self.tracks)
        xyz = np.array([self.tracks[i].xyz for i in ids])
        cam = xyz @ t_cam_from_map[:3, :3].T + t_cam_from_map[:3, 3]
        z = np.maximum(cam[:, 2], 1e-9)
        u = camera.fx * cam[:, 0] / z + camera.cx
        v = camera.fy * cam[:, 1] / z + camera.cy
        in_view = (cam[:, 2] > 0.05) & (u >= 0) & (u < camera.width) & (v >= 0) \
            & (v < camera.height)
        boxes = [(d.label, scale_box(BoxQuery(d.label, d.bbox_xyxy,
                                              (d.image_width, d.image_height)), camera))
                 for d in dets]
        for n, tid in enumerate(ids):  # tracks (a handful), not voxels
            if not in_view[n]:
                continue
            tr = self.tracks[tid]
            if tr.held:
                continue  # in the hand: hidden by it or carried, not lost
            seen = any(lab == tr.label and b[0] <= u[n] < b[2] and b[1] <= v[n] < b[3]
                       for lab, b in boxes)
            if seen:
                tr.misses = 0
                continue
            confirmed = tr.observations >= self.params.min_observations
            if confirmed and cloud is not None and tr.geometry is not None \
                    and _spot_empty(tr.geometry, cloud[0]) is not True:
                continue  # still there, or hidden from the depth camera too
            tr.misses += 1
            # Below min_observations a track is a candidate: its first miss ends it.
            if tr.misses >= self.params.evict_after_ticks \
                    or tr.observations < self.params.min_observations:
                del self.tracks[tid]


def _spot_empty(g: ObjectGeometry, points_map: np.ndarray) -> bool | None:
    """Whether the depth cloud shows the box's inner footprint empty: True when the
    points there lie on the support, False when most are above it (the object), None
    when the depth camera sees nothing there (hidden, or out of its view)."""
    d = points_map[:, :2] - g.centre[:2]
    c, s = np.cos(g.yaw), np.sin(g.yaw)
    a = d[:, 0] * c + d[:, 1] * s
    b = -d[:, 0] * s + d[:, 1] * c
    inner = (np.abs(a) < 0.35 * g.size[0]) & (np.abs(b) < 0.35 * g.size[1]) \
        & (points_map[:, 2] < g.support_z + g.size[2] + 0.05)
    z = points_map[inner, 2]
    if z.size < SPOT_MIN_POINTS:
        return None
    return bool(np.mean(z > g.support_z + SPOT_ABOVE_M) < 0.2)


def _boxes_overlap(a: Track, b: Track) -> bool:
    """Whether two tracks' depth boxes (their map-axis-aligned bounds) intersect."""
    if a.geometry is None or b.geometry is None:
        return False
    ea = oriented_box_aabb(a.geometry.size, a.geometry.yaw)
    eb = oriented_box_aabb(b.geometry.size, b.geometry.yaw)
    return bool(np.all(np.abs(a.geometry.centre - b.geometry.centre) < (ea + eb) / 2.0))
