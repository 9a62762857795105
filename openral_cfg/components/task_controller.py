"""task_controller: holds home, plays a timed script, or runs the grab task (``--grab``).

It publishes a JointCommand on ``command_topic`` every tick; the safety kernel is its only
reader, so nothing it sends reaches the robot unchecked.

Script semantics: waypoints are the home configuration at t = 0 followed by the script's
targets in time order. Between consecutive waypoints each joint is interpolated linearly
in time; two targets with the same ``t`` make a step (the later one wins from that time
on). A joint a target does not name keeps its previous waypoint value. After the last
target the controller holds it. The published names are home's joints plus every joint a
target names, sorted, so the command layout never changes during a run.

Grab: a thin shell around ``openral_cfg.task.grab.GrabTask``. Each tick it hands the task
what arrived on its own topics (joint states, world_state's objects, the voxel grid, TF)
and publishes what the task returns: a full joint target and, when the kernel has the
grasp exclusion, the grasp declaration. It never reads the simulator.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from openral_cfg.contracts.messages import (
    GraspDeclaration,
    JointCommand,
    JointState,
    OccupancyGrid,
    PointCloud,
    VoxelGrid,
    WorldObjects,
)
from openral_cfg.contracts.report import GrabPhase, GrabView
from openral_cfg.geometry import Pinhole
from openral_cfg.kinds.task_controller import RECHECK_SLACK_M, GrabSpec, TaskControllerParams
from openral_cfg.model.collision import self_collision_pairs
from openral_cfg.model.kinematics import CapsuleSet
from openral_cfg.perception.cell_tops import PointTops
from openral_cfg.perception.recall import recall_object
from openral_cfg.runtime.component import Component
from openral_cfg.task import compiled
from openral_cfg.task.grab import GrabConfig, GrabTask, Observation, SeenView, VoxelView
from openral_cfg.task.grasp import GripperModel
from openral_cfg.task.ik import ArmModel
from openral_cfg.task.navigation import Footprint
from openral_cfg.task.trajectory import Limits
from openral_cfg.task.views import ViewCamera


def waypoint_table(params: TaskControllerParams) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
    """(names, times (W,), positions (W, n)): the script as dense waypoints."""
    targets = sorted(params.script, key=lambda s: s.t)  # stable: equal t keep their order
    names = tuple(sorted(set(params.home_joint_positions).union(
        *(s.positions for s in targets))))
    col = {n: i for i, n in enumerate(names)}
    current = np.array([params.home_joint_positions.get(n, 0.0) for n in names])
    times, rows = [0.0], [current.copy()]
    for target in targets:
        for name, value in target.positions.items():
            current[col[name]] = value
        times.append(target.t)
        rows.append(current.copy())
    return names, np.array(times), np.stack(rows)


def sample(times: np.ndarray, rows: np.ndarray, t: float) -> np.ndarray:
    """Positions at time ``t``: linear between waypoints, the first row before the start
    (a DDS node can be stepped at a negative time before the clock's first tick), the
    last row past the end. ``side="right"`` makes a repeated time select its last
    waypoint (a step)."""
    k = int(np.searchsorted(times, t, side="right"))
    if k == 0:  # before the first waypoint: rows[-1] and 0/0 would be read below
        return rows[0]
    if k >= len(times):
        return rows[-1]
    t0, t1 = times[k - 1], times[k]
    u = (t - t0) / (t1 - t0)  # t1 > t0 here: equal times were stepped over by side="right"
    return rows[k - 1] + u * (rows[k] - rows[k - 1])


# Depth clouds kept until the first voxel grid gives the map's lattice (5 s at 5 Hz).
MAX_PENDING_CLOUDS = 25
GRIPPER_OPEN_INSET_M = 0.002  # open just short of the limit, where the kernel trips
# After the grab task aborted, a run goes on this long (the robot is seen to stay) before
# it ends; after ``done`` it ends at once. One rule for both transports (run_may_end).
ABORT_LINGER_S = 1.0


def grab_config(spec: GrabSpec, params: TaskControllerParams) -> GrabConfig:
    """Everything the task needs, from the plan node alone."""
    arm = ArmModel(spec.joints, spec.base_frame, spec.tcp_link, spec.tcp_offset_xyz)
    tree = arm.tree
    by_name = {j.name: j for j in spec.joints}
    movable = [by_name[n] for n in tree.movable_names]
    lo = np.array([j.position_limits[0] if j.position_limits else -np.inf for j in movable])
    hi = np.array([j.position_limits[1] if j.position_limits else np.inf for j in movable])
    vmax = np.array([max(j.velocity_limit or 0.0, 1e-6) for j in movable])
    base = [tree.column(j.name) for j in movable if j.role == "base"]
    if len(base) != 3:
        raise ValueError(f"the grab task drives a planar base of 3 joints (x, y, yaw); "
                         f"this robot has {len(base)} base joints")
    grip = np.array([tree.column(j.name) for j in movable if j.role == "gripper"], dtype=np.intp)
    capsules = CapsuleSet(spec.collision_geometry, tree)
    hand = np.array([link in set(spec.hand_links) for link in capsules.links], dtype=bool)
    return GrabConfig(
        label=spec.label, arm=arm, capsules=capsules, hand_capsules=hand,
        limits=Limits(lo=lo, hi=hi, vmax=vmax), speed_fraction=spec.speed_fraction,
        base_cols=(int(base[0]), int(base[1]), int(base[2])),  # type: ignore[arg-type]
        gripper_cols=grip, gripper_open=hi[grip] - GRIPPER_OPEN_INSET_M,
        gripper_closed=lo[grip],
        gripper=GripperModel(max_opening_m=spec.gripper_max_opening_m,
                             finger_half_length_m=params.finger_half_length_m,
                             hand_depth_m=params.hand_underside_m),
        footprint=Footprint(min_xy=(-params.footprint_back_m, -params.footprint_half_width_m),
                            max_xy=(params.footprint_front_m, params.footprint_half_width_m),
                            margin=params.footprint_margin_m),
        obstacle_band=(0.06, 1.55),
        standoff_distances=(0.52, 0.56, 0.6, 0.62, 0.64, 0.67, 0.7, 0.74, 0.78, 0.82, 0.86, 0.9),
        voxel_clearance_m=spec.voxel_clearance_m,
        recheck_clearance_m=spec.kernel_margin_m + RECHECK_SLACK_M,
        keep_clearance_m=spec.keep_clearance_m,
        # keep_clearance_m is more than contact only with the kernel's voxel check on
        # (kinds/task_controller.keep_clearance): then the kernel stops on voxels, and
        # the motion toward the object is watched for cells that appear in its way.
        guard_clearance_m=spec.keep_clearance_m if spec.keep_clearance_m > 0 else None,
        # With the check off nothing stops the arm on voxels, and the plan measures to
        # each cell's cube, not to the kernel's bounding sphere of it.
        cell_cubes=spec.keep_clearance_m == 0,
        grasp_lift_allowance_m=spec.grasp_lift_allowance_m,
        recall_timeout_s=params.recall_timeout_s, hold_s=params.hold_s, lift_m=params.lift_m,
        search=params.search, look_after_s=params.look_after_s,
        view_dwell_s=params.view_dwell_s, seen_map=params.seen_map,
        start_clear_m=params.start_clear_m,
        self_pairs=self_collision_pairs(capsules.links, spec.allowed_collision_pairs),
    )


class TaskController(Component[TaskControllerParams]):
    params_model = TaskControllerParams

    def __init__(self, node: Any, ctx: Any) -> None:
        super().__init__(node, ctx)
        self.published = 0
        p = self.params
        self._out = self.ports.publisher(p.command_topic)
        # The measured state, for tasks that close the loop on it (the scripted
        # controller only keeps the newest; it plays its script open loop).
        self._states = self.ports.subscribe(p.joint_states_topic)
        self.joint_state: JointState | None = None
        spec = p.grab
        self.task: GrabTask | None = None
        if spec is None:
            self.names, self._times, self._rows = waypoint_table(p)
            return
        self.spec = spec
        self.task = GrabTask(grab_config(spec, p))
        compiled.load()  # numba's start here, not in the first plan's time
        self.names = self.task.cfg.arm.tree.movable_names
        # Only what the robot perceives: world_state's tracks, the voxel map and TF.
        self._objects_sub = self.ports.subscribe(spec.objects_topic)
        self._voxels_sub = self.ports.subscribe(spec.voxels_topic)
        self._seen_sub = self.ports.subscribe(spec.projected_map_topic)
        self._seen: OccupancyGrid | None = None
        self._tf = self.ports.tf_listener()
        # The declaration port exists only when the kernel has the grasp exclusion.
        self._grasp_out = (self.ports.publisher(spec.grasp_topic)
                           if spec.grasp_topic is not None else None)
        self._held_out = self.ports.publisher(spec.held_topic)
        self._clouds_sub = (self.ports.subscribe(spec.cloud_topic)
                            if spec.cloud_topic is not None else None)
        self._tops: PointTops | None = None  # every cloud's highest point per map cell
        self._pending: list[np.ndarray] = []  # map-frame clouds before the first grid
        self._tops_off = False  # set for good when _pending overflowed
        self._objects: WorldObjects | None = None
        self._grid: VoxelGrid | None = None
        self._held: int | None = None
        self._declared: int | None = None
        self._views: tuple[ViewCamera, ...] | None = None

    @property
    def finished(self) -> bool:
        return self.task is not None and self.task.phase in ("done", "aborted")

    def run_may_end(self, t: float) -> bool:
        """Whether a ``--grab`` run may end after the tick at sim time ``t``: the task is
        done, or aborted at least ABORT_LINGER_S ago (never for a scripted controller)."""
        task = self.task
        if task is None or not self.finished or not task.records:
            return False
        return task.phase == "done" or t - task.records[-1].start >= ABORT_LINGER_S

    def grab_state(self) -> dict[str, Any] | None:
        """The task's own account, as JSON (None without a grab): its phase, outcome,
        phase records and search views, in the report's form (contracts/report.py). The
        in-process run reads it off this component, a DDS run off its result file."""
        task = self.task
        if task is None:
            return None
        phases = [GrabPhase(phase=r.phase, start_s=round(r.start, 4),
                            end_s=None if r.end is None else round(r.end, 4),
                            planning_ms=round(r.planning_ms, 2), detail=r.detail)
                  for r in task.records]
        views = [GrabView(t_s=round(v.t, 4), base_xy_yaw=(round(v.base[0], 4),
                                                          round(v.base[1], 4),
                                                          round(math.degrees(v.base[2]), 2)),
                          arm=v.arm, seen=v.seen, detail=v.detail)
                 for v in task.views]
        return {"phase": task.phase, "outcome": task.outcome,
                "outcome_kind": task.outcome_kind,
                "phases": [p.model_dump(mode="json") for p in phases],
                "views": [v.model_dump(mode="json") for v in views]}

    def step(self, t: float) -> None:
        for msg in self._states.drain():
            self.joint_state = msg
        if self.task is None:
            if not self.names:
                return
            positions = np.array(sample(self._times, self._rows, t))  # copy: messages are kept
            self._publish(t, positions)
            return
        for o in self._objects_sub.drain():
            self._objects = o
        for g in self._voxels_sub.drain():
            self._grid = g
        for s in self._seen_sub.drain():
            self._seen = s
        if self._clouds_sub is not None:
            for c in self._clouds_sub.drain():
                self._keep_cloud(c)
        cmd = self.task.update(self._observe(t))
        if self._grasp_out is not None:
            self._declare(self._grasp_out, self._declared, cmd.grasp_track, t)
        self._declared = cmd.grasp_track
        self._declare(self._held_out, self._held, cmd.held_track, t)
        self._held = cmd.held_track
        if cmd.positions is not None:
            self._publish(t, cmd.positions)

    def _declare(self, out: Any, was: int | None, now: int | None, t: float) -> None:
        """On a change of the declared track: declare ``now``, or withdraw ``was``."""
        if now == was:
            return
        track = now if now is not None else was
        assert track is not None
        out.publish(GraspDeclaration(stamp=t, track_id=track, label=self.spec.label,
                                     active=now is not None, source=self.name))

    def _publish(self, t: float, positions: np.ndarray) -> None:
        self._out.publish(JointCommand(stamp=t, names=self.names, positions=positions,
                                       source=self.name))
        self.published += 1

    def _keep_cloud(self, cloud: PointCloud) -> None:
        """Add ``cloud``'s points, in the map frame as TF had its frame at its stamp, to
        the tops (a cloud TF cannot place is dropped, as octomap_server drops it)."""
        if self._tops_off:
            return
        try:
            map_from_sensor = self._tf.lookup(self.spec.map_frame, cloud.frame_id,
                                              cloud.stamp)
        except LookupError:
            return
        pts = np.asarray(cloud.points, dtype=float)
        pts = pts @ map_from_sensor[:3, :3].T + map_from_sensor[:3, 3]
        # The tops' lattice is the map's (the grids' resolution is the octree's): until
        # the first grid says what it is, the clouds wait.
        if self._tops is None:
            if self._grid is None:
                # Bounded: a run whose map never comes keeps whole cubes (no tops at all,
                # rather than tops that miss the clouds let go).
                if len(self._pending) < MAX_PENDING_CLOUDS:
                    self._pending.append(pts)
                else:
                    self._tops_off, self._pending = True, []
                return
            self._tops = PointTops.empty(float(self._grid.resolution))
            pts = np.concatenate([*self._pending, pts])
            self._pending = []
        self._tops = self._tops.with_points(pts)

    def _observe(self, t: float) -> Observation:
        spec, s = self.spec, self.joint_state
        q = map_from_base = None
        if s is not None and t - s.stamp <= 0.1:
            col = {n: i for i, n in enumerate(s.names)}
            if all(n in col for n in self.names):
                q = np.array([s.positions[col[n]] for n in self.names], dtype=float)
            try:
                map_from_base = self._tf.lookup(spec.map_frame, spec.base_frame, s.stamp)
            except LookupError:
                map_from_base = None
        result = recall_object(self._objects, spec.label)
        target = result.best
        want = self.task.tracked_id if self.task is not None else None
        if want is not None:
            target = next((m for m in result.matches if m.track_id == want), target)
        voxels = None
        g = self._grid
        if g is not None and g.status == "ok":
            try:
                voxels = VoxelView(g.occupancy, np.asarray(g.origin, dtype=float),
                                   float(g.resolution),
                                   self._tf.lookup(spec.map_frame, g.frame_id, g.stamp),
                                   self._tops)
            except LookupError:
                voxels = None
        seen = None if self._seen is None or self._seen.frame_id != spec.map_frame else \
            SeenView(np.asarray(self._seen.origin, dtype=float), float(self._seen.resolution),
                     self._seen.cells)
        return Observation(t=t, q=q, map_from_base=map_from_base, target=target,
                           target_reason=result.reason, voxels=voxels, seen=seen,
                           views=self._view_cameras())

    def _view_cameras(self) -> tuple[ViewCamera, ...]:
        """The view cameras' mounts in the base frame, once /tf_static has them all
        (fixed mounts: looked up once)."""
        if self._views is None:
            spec = self.spec
            try:
                self._views = tuple(
                    ViewCamera(c.sensor_id, self._tf.lookup(spec.base_frame, c.frame_id, 0.0),
                               Pinhole.of(c.intrinsics)) for c in spec.view_cameras)
            except LookupError:
                return ()
        return self._views
