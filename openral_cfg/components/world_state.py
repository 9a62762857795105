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
``merge_distance_m`` or whose box overlaps it (nearest wins), else into the reported
track of its label that its 2-D box alone shows (one box, one object: a box whose lift
landed on cells in front of the object does not make a second one), else opens a track; a
track that the merge brings within reach of another of its label absorbs it (two tracks
of one object become one, the older id kept, at the place of the track the lift joined).
Only tracks seen at least
``report_after_observations`` times are published: a ghost seen once is never an object.
Position and extent are a running mean over the first 5 observations and then an
exponential average (weight 0.2, so a moved object follows within a few frames);
confidence is the max seen; observations counts merges. Eviction: a track that should be
in view of the camera (its centre in front of the camera and inside the image) but has no
same-label box around its projection in that camera's message counts a miss; after
``evict_after_ticks`` consecutive misses it is dropped. The robot's own arm is reasoned
about (``arm``): its capsules, posed from the joint state at the detection's stamp, are
painted into the camera's image (perception/self_occlusion.py), and a track whose image
box they cover, in front of it, by ``hidden_share`` or more is hidden, not missing: no
miss is counted (and none forgiven). Without a joint state within 0.1 s of the stamp
every unseen track counts, as without ``arm``. Other objects are not reasoned about: one
hidden behind another for that long is forgotten, and re-found when seen again. The track
the grab task declares it holds (``held_topic``) is reported held and never counts a
miss; its place still comes from its lifts, never from the hand's pose, so the kernel's
grasp exclusion box (taken from these tracks) is never moved by what the task believes.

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
    JointState,
    PointCloud,
    SkippedDetection,
    VoxelGrid,
    WorldObjects,
)
from openral_cfg.geometry import Pinhole, invert_transform
from openral_cfg.kinds.world_state import ArmOccluder, LiftCamera, WorldStateParams
from openral_cfg.model.kinematics import CapsuleSet, KinematicTree
from openral_cfg.perception.geometry import ObjectGeometry, box_of, object_points, thin
from openral_cfg.perception.lifter import (
    BoxQuery,
    LiftConfig,
    LiftResult,
    lift_boxes,
    scale_box,
    voxel_set_from_grid,
    voxel_set_from_points,
)
from openral_cfg.perception.self_occlusion import ArmRaster, paint_capsules
from openral_cfg.perception.voxels import box_corners
from openral_cfg.runtime.component import Component
from openral_cfg.runtime.tf import TfError

SkipReason = Literal["stale_voxels", "no_voxels", "tf_missing", "unknown_sensor_id"]
EMA_AFTER = 5
EMA_WEIGHT = 0.2
SKIP_HISTORY = 256
MAX_TRACK_POINTS = 4000  # a track's kept cloud points (5 mm cells): about 20 views' worth
RESET_MOVED_M = 0.05  # a view's box this far from the kept one: the object moved, start over
JOINT_HISTORY = 64  # joint states kept (50 Hz: over a second, past a detection's age)
JOINT_STAMP_SLACK_S = 0.1  # a joint state this far from a detection's stamp poses no arm


@dataclass
class Track:
    track_id: int
    label: str
    xyz: np.ndarray
    extent: np.ndarray
    confidence: float
    observations: int
    last_seen: float
    misses: int = 0
    # The object's own points across views (map frame) and the box measured from them.
    points: np.ndarray | None = None
    supports: list[float] | None = None
    geometry: ObjectGeometry | None = None

    def absorb(self, xyz: np.ndarray, extent: np.ndarray, conf: float, stamp: float) -> None:
        self.observations += 1
        w = 1.0 / self.observations if self.observations <= EMA_AFTER else EMA_WEIGHT
        self.xyz = (1.0 - w) * self.xyz + w * xyz
        self.extent = (1.0 - w) * self.extent + w * extent
        self.confidence = max(self.confidence, conf)
        self.last_seen = max(self.last_seen, stamp)
        self.misses = 0

    def frozen(self, frame_id: str, held: bool = False) -> DetectedObject:
        return DetectedObject(
            track_id=self.track_id, label=self.label,
            xyz=(float(self.xyz[0]), float(self.xyz[1]), float(self.xyz[2])),
            extent=(float(self.extent[0]), float(self.extent[1]), float(self.extent[2])),
            confidence=float(self.confidence), frame_id=frame_id,
            observations=self.observations, last_seen=float(self.last_seen), held=held,
            **_geometry_fields(self.geometry))


def _geometry_fields(g: ObjectGeometry | None) -> dict[str, object]:
    if g is None:
        return {}
    return {"geometry_centre": (float(g.centre[0]), float(g.centre[1]), float(g.centre[2])),
            "geometry_size": (float(g.size[0]), float(g.size[1]), float(g.size[2])),
            "geometry_yaw": float(g.yaw)}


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


class _Arm:
    """The robot's capsules posed at a joint state's time (ArmOccluder)."""

    def __init__(self, spec: ArmOccluder, base_frame: str) -> None:
        self.tree = KinematicTree(spec.joints, base_frame)
        self.capsules = CapsuleSet(spec.collision_geometry, self.tree)
        self.edges = self.tree.edges_to(sorted(set(self.capsules.links)))
        self.states: deque[JointState] = deque(maxlen=JOINT_HISTORY)

    def segments_at(self, stamp: float) -> tuple[np.ndarray, np.ndarray] | None:
        """The capsules' segment ends (G, 3) each, base frame, at the newest joint state
        not after ``stamp`` (within JOINT_STAMP_SLACK_S); None without one."""
        state = next((s for s in reversed(self.states) if s.stamp <= stamp + 1e-9), None)
        if state is None or stamp - state.stamp > JOINT_STAMP_SLACK_S:
            return None
        col = {n: i for i, n in enumerate(state.names)}
        names = self.tree.movable_names
        if not all(n in col for n in names):
            return None
        q = np.array([[state.positions[col[n]] for n in names]], dtype=float)
        start, end = self.capsules.segments(self.tree.link_poses(q, self.edges))
        return start[0], end[0]


class WorldState(Component[WorldStateParams]):
    params_model = WorldStateParams

    def start(self) -> None:
        p = self.params
        self._dets = self.ports.subscribe(p.detections_topic)
        self._voxels = self.ports.subscribe(p.voxels_topic)
        self._tf = self.ports.tf_listener()
        self._clouds = (self.ports.subscribe(p.cloud_topic)
                        if p.cloud_topic is not None else None)
        self._cloud: tuple[float, np.ndarray, np.ndarray] | None = None  # stamp, map pts, cam
        self._out = self.ports.publisher(p.objects_topic)
        self._held_sub = (self.ports.subscribe(p.held_topic)
                          if p.held_topic is not None else None)
        self.held: int | None = None  # the track the grab task says it holds
        self._arm = _Arm(p.arm, p.base_frame) if p.arm is not None else None
        self._joints = (self.ports.subscribe(p.arm.joint_states_topic)
                        if p.arm is not None else None)
        self.hidden = 0  # misses not counted because the arm hid the track
        self.cameras = {c.sensor_id: c for c in p.cameras}
        self.cfg = LiftConfig(min_voxels=p.min_voxels)
        self.cache = _GridCache()
        self.tracks: dict[int, Track] = {}
        self._next_id = 1
        self.skipped: deque[SkippedDetection] = deque(maxlen=SKIP_HISTORY)
        self.lifted = 0

    @property
    def detected_objects(self) -> tuple[DetectedObject, ...]:
        """The confirmed tracks (seen report_after_observations times), by id."""
        n = self.params.report_after_observations
        return tuple(self.tracks[k].frozen(self.params.map_frame, held=k == self.held)
                     for k in sorted(self.tracks) if self.tracks[k].observations >= n)

    def step(self, t: float) -> None:
        if self._joints is not None and self._arm is not None:
            self._arm.states.extend(self._joints.drain())
        if self._held_sub is not None:
            for decl in self._held_sub.drain():
                if decl.active:
                    self.held = decl.track_id
                elif decl.track_id == self.held:
                    self.held = None
        for grid in self._voxels.drain():
            self.cache.update(grid)
        if self._clouds is not None:
            for cloud in self._clouds.drain():
                self._take_cloud(cloud)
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
        shown = self._shown_in(dets, camera, t_cam_from_map)
        skips: list[SkippedDetection] = []
        for i, (det, res) in enumerate(zip(dets, results, strict=True)):
            if isinstance(res, LiftResult):
                track = self._merge(det, res, stamp, shown.get(i))
                self._measure(track, stamp, grid.resolution)
                self.lifted += 1
            else:
                skips.append(SkippedDetection(det.label, sensor_id, stamp, res.reason,
                                              res.detail))
        self._age_tracks(dets, camera, t_cam_from_map, t_cam_from_base, stamp)
        return skips

    # -- memory ------------------------------------------------------------------
    def _near(self, xyz: np.ndarray, extent: np.ndarray, tr: Track) -> float | None:
        """Distance to ``tr``'s centre if a box at xyz/extent belongs to it (within
        merge_distance_m, or the boxes overlap), else None."""
        d = float(np.linalg.norm(tr.xyz - xyz))
        overlap = bool(np.all(np.abs(tr.xyz - xyz) < (tr.extent + extent) / 2.0))
        return d if d < self.params.merge_distance_m or overlap else None

    def _shown_in(self, dets: list[Detection2D], camera: Pinhole,
                  t_cam_from_map: np.ndarray) -> dict[int, int]:
        """Box index -> the one reported track of its label whose centre projects inside
        that box and inside no other box of the label in this message: the object the box
        shows, whatever depth its lift lands at (a box's lift can land on cells in front
        of the object, then on the object again: one box, one object, not two tracks)."""
        n = self.params.report_after_observations
        ids = sorted(k for k, tr in self.tracks.items() if tr.observations >= n)
        if not ids:
            return {}
        xyz = np.array([self.tracks[k].xyz for k in ids])
        cam = xyz @ t_cam_from_map[:3, :3].T + t_cam_from_map[:3, 3]
        z = np.maximum(cam[:, 2], 1e-9)
        u = camera.fx * cam[:, 0] / z + camera.cx
        v = camera.fy * cam[:, 1] / z + camera.cy
        boxes = [scale_box(BoxQuery(d.label, d.bbox_xyxy, (d.image_width, d.image_height)),
                           camera) for d in dets]
        inside: dict[int, list[int]] = {}  # track index -> boxes of its label around it
        for b, (det, box) in enumerate(zip(dets, boxes, strict=True)):
            for j, k in enumerate(ids):
                if (cam[j, 2] > 0.05 and self.tracks[k].label == det.label
                        and box[0] <= u[j] < box[2] and box[1] <= v[j] < box[3]):
                    inside.setdefault(j, []).append(b)
        shown: dict[int, list[int]] = {}
        for j, bs in inside.items():
            if len(bs) == 1:
                shown.setdefault(bs[0], []).append(ids[j])
        return {b: ks[0] for b, ks in shown.items() if len(ks) == 1}

    def _merge(self, det: Detection2D, res: LiftResult, stamp: float,
               shown: int | None = None) -> Track:
        """Join the nearest same-label track in reach (``_near``), else the track this
        box alone shows (``_shown_in``), else open a track."""
        best, best_d = None, np.inf
        for tr in self.tracks.values():
            if tr.label != det.label:
                continue
            d = self._near(res.center_map, res.extent, tr)
            if d is not None and d < best_d:
                best, best_d = tr, d
        if best is None and shown is not None:
            best = self.tracks[shown]
        if best is not None:
            best.absorb(res.center_map, res.extent, det.confidence, stamp)
            return self._fold_into_one(best)
        track = Track(self._next_id, det.label, res.center_map.copy(), res.extent.copy(),
                      det.confidence, 1, stamp)
        self.tracks[self._next_id] = track
        self._next_id += 1
        return track

    # -- geometry ----------------------------------------------------------------
    def _take_cloud(self, cloud: PointCloud) -> None:
        """Keep the newest cloud in the map frame (TF at its own stamp) with the camera's
        position; a cloud TF cannot place is dropped."""
        try:
            t_map_from_cam = self._tf.lookup(self.params.map_frame, cloud.frame_id, cloud.stamp)
        except TfError:
            return
        pts = np.asarray(cloud.points, dtype=float)
        pts = pts @ t_map_from_cam[:3, :3].T + t_map_from_cam[:3, 3]
        self._cloud = (float(cloud.stamp), pts, t_map_from_cam[:3, 3].copy())

    def _measure(self, track: Track, stamp: float, resolution: float) -> None:
        """Add what the newest cloud shows of ``track`` (inside its voxel box + 1 voxel)
        to its points and measure its box again. The cloud must be within the voxel
        staleness of the detection; a view whose own box lies away from the kept one
        means the object moved: its points start over."""
        p = self.params
        if self._cloud is None or p.cloud_pixel_rad is None:
            return
        cloud_stamp, pts, cam = self._cloud
        if abs(cloud_stamp - stamp) > p.voxel_staleness_s:
            return
        found = object_points(pts, track.xyz, track.extent, resolution)
        if found is None:
            return
        obj, support = found
        pixel_m = float(np.median(np.linalg.norm(obj - cam, axis=1))) * p.cloud_pixel_rad
        g = track.geometry
        if g is not None and float(np.linalg.norm(
                box_of(obj, support, pixel_m).centre[:2] - g.centre[:2])) > RESET_MOVED_M:
            # This view's box is elsewhere than the kept one: the object moved. Its old
            # points would make one box of both places (a moved mug read 19.5 cm wide).
            track.points, track.supports = None, None
        kept = obj if track.points is None else np.concatenate([track.points, obj])
        track.points = thin(kept)[-MAX_TRACK_POINTS:]
        track.supports = [*(track.supports or [])[-19:], support]
        track.geometry = box_of(track.points, float(np.median(track.supports)), pixel_m)

    def _fold_into_one(self, moved: Track) -> Track:
        """Tracks of ``moved``'s label now within reach of it are the same object, first
        lifted apart (a box lifted onto its neighbour's cells, then corrected, or an
        object moved): one track, the older id, observations summed, at ``moved``'s
        place (the latest lift's)."""
        same = sorted(tid for tid, tr in self.tracks.items() if tr is not moved
                      and tr.label == moved.label
                      and self._near(moved.xyz, moved.extent, tr) is not None)
        if not same:
            return moved
        group = [moved, *(self.tracks[tid] for tid in same)]
        keep = min(group, key=lambda tr: tr.track_id)
        # Where the object is now: the track the latest lift joined. An observation-
        # weighted mean would pull a moved object's track back to where it stood (the
        # old track holds most of the observations).
        keep.xyz, keep.extent = moved.xyz.copy(), moved.extent.copy()
        keep.observations = sum(tr.observations for tr in group)
        keep.confidence = max(tr.confidence for tr in group)
        keep.last_seen = max(tr.last_seen for tr in group)
        keep.misses = 0
        for tr in group:
            if tr is not keep:
                del self.tracks[tr.track_id]
        if self.held in {tr.track_id for tr in group}:
            self.held = keep.track_id  # the one object, still in the hand
        # Their measured points are of one object: kept together, measured again below.
        clouds = [tr.points for tr in group if tr.points is not None]
        keep.points = thin(np.concatenate(clouds))[-MAX_TRACK_POINTS:] if clouds else None
        keep.supports = [z for tr in group for z in (tr.supports or [])][-20:] or None
        return keep

    def _age_tracks(self, dets: list[Detection2D], camera: Pinhole,
                    t_cam_from_map: np.ndarray, t_cam_from_base: np.ndarray,
                    stamp: float) -> None:
        """Count a miss for every track this camera should see but no same-label box
        covers, unless the arm hides it (module docstring); evict after
        evict_after_ticks consecutive misses."""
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
        # The arm is painted once per message, and only once a track goes unseen.
        raster: ArmRaster | None = None
        painted = False
        for n, tid in enumerate(ids):  # tracks (a handful), not voxels
            if not in_view[n]:
                continue
            tr = self.tracks[tid]
            seen = any(lab == tr.label and b[0] <= u[n] < b[2] and b[1] <= v[n] < b[3]
                       for lab, b in boxes)
            if seen:
                tr.misses = 0
                continue
            if tid == self.held:
                continue  # the hand hides what it holds: not a miss
            if not painted:
                raster, painted = self._arm_raster(camera, t_cam_from_base, stamp), True
            if raster is not None and self._arm_hides(tr, raster, camera, t_cam_from_map):
                self.hidden += 1
                continue
            tr.misses += 1
            if tr.misses >= self.params.evict_after_ticks:
                del self.tracks[tid]

    def _arm_raster(self, camera: Pinhole, t_cam_from_base: np.ndarray, stamp: float
                    ) -> ArmRaster | None:
        """The arm painted into ``camera`` at ``stamp``; None without an arm model or a
        joint state near the stamp (then nothing is hidden)."""
        if self._arm is None:
            return None
        segments = self._arm.segments_at(stamp)
        if segments is None:
            return None
        return paint_capsules(segments[0], segments[1], self._arm.capsules.radius,
                              t_cam_from_base, camera)

    def _arm_hides(self, tr: Track, raster: ArmRaster, camera: Pinhole,
                   t_cam_from_map: np.ndarray) -> bool:
        assert self.params.arm is not None
        half = np.asarray(tr.extent) / 2.0
        corners = box_corners(tr.xyz - half, tr.xyz + half)
        optical = corners @ t_cam_from_map[:3, :3].T + t_cam_from_map[:3, 3]
        return raster.covered_share(optical, camera) >= self.params.arm.hidden_share
