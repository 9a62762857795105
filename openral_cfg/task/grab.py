"""The grab task: recall -> pre-grasp posture -> navigate -> approach -> close -> lift -> hold.

``GrabTask.update(obs)`` is the whole task: one Observation in (sim time, measured joints,
the base pose from TF, the best recall match, the latest voxel map), one TaskCommand out
(a full joint target, and the track the controller declares it is grasping). It never
sees the simulator; the component shell only feeds it what arrives on its topics.

Phases and what ends them:

- ``recall``: wait for world_state to hold the label (at least ``min_observations``);
  none within ``look_after_s`` -> ``search`` (with ``search`` off: none within
  ``recall_timeout_s`` -> ``aborted``, nothing moved).
- ``search``: a view the task chooses, its motion through the kernel like any other: the
  arm to the look posture where the base stands: of hand-down postures over the base's
  footprint, the one whose capsules hide the least of the detection and depth cameras'
  images (task/views.py; the home pose and the carry posture hide part of the counter),
  else the carry posture (high and close to the base). It waits
  ``view_dwell_s`` there for the label (the arm's motion is finished first: stopped half
  way it would still hide part of the view). Not found: the base slides sideways, the arm
  kept in that posture, to each of ``search_slides_m`` from where the search began
  (left, then right), on the same base planner and with the same clearance as the drive
  to a standoff, and waits there again. Found -> ``plan``; every view taken ->
  ``aborted`` ("not found after 4 views"). The base is not turned: a turn sweeps space
  behind the base that no sensor of this robot has seen; on the map of seen space
  (``seen_map``) no turn is reachable from the kitchen's starts (docs/grab.md).
- ``plan`` (one tick): grasp choice, standoff candidates nearest first; the first whose
  footprint is free, whose base path exists, whose pre-grasp/grasp/lift configurations
  solve, and whose every planned configuration clears the voxels -> the trajectories.
  No plan, before any motion toward the object (and ``search`` on; not for an object too
  wide for the gripper): one more look first,
  a ``search`` view with the arm clear of the cameras' views, waited out for
  ``view_dwell_s`` whatever it sees (the map and the object's box fill in where the home
  pose hid them), then ``plan`` once more; no plan then -> ``aborted``.
- ``pregrasp``: the arm goes to its pre-grasp posture at the current base pose (the hand
  high, so nothing sweeps low over a counter while the base drives).
- ``navigate``: the base follows the planned path with that posture.
- Before ``approach`` the object is recalled again: moved more than ``moved_tol_m`` ->
  back to ``plan`` (re-recall, at most ``max_replans`` times, then ``aborted``); not in
  the world state for ``lost_timeout_s`` -> ``aborted``.
- ``approach``: straight line down the approach axis (IK at every waypoint), the grasp
  declared to the kernel from here on.
- ``close``: the fingers to closed; ``lift``: straight up ``lift_m``; ``hold``:
  ``hold_s`` -> ``done``.
``aborted`` holds the last target: the robot stops where it is (no motion is invented).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from openral_cfg.contracts.report import GrabAbortKind as AbortKind
from openral_cfg.model.collision import capsule_pair_clearance, exclude_object_cells
from openral_cfg.model.kinematics import CapsuleSet
from openral_cfg.perception.cell_tops import PointTops
from openral_cfg.perception.recall import RecallMatch
from openral_cfg.task.grasp import (
    GraspChoice,
    GraspRefusal,
    GripperModel,
    MeasuredBox,
    grasp_options,
    overhead_is_free,
    standoff_candidates,
)
from openral_cfg.task.ik import ArmModel, look_rotation, rotation_error, solve_ik
from openral_cfg.task.navigation import (
    Footprint,
    Lattice,
    ObstacleMap,
    for_planning,
    obstacle_map,
    plan_base_path,
    traversable_mask,
)
from openral_cfg.task.trajectory import Limits, Trajectory, timed
from openral_cfg.task.views import ViewCamera, hidden_fraction, look_targets

PHASES = ("recall", "search", "plan", "carry", "navigate", "pregrasp", "approach", "retreat",
          "close", "lift", "hold", "done", "aborted")


@dataclass(frozen=True)
class VoxelView:
    """The latest grid and where it sits: T_map_from_grid at the grid's stamp; with the
    highest depth point of every map cell so far when the plan lowers each cell to it
    (GrabConfig.cell_cubes, perception/cell_tops.py)."""

    occupancy: np.ndarray
    origin: np.ndarray
    resolution: float
    map_from_grid: np.ndarray
    point_tops: PointTops | None = None


@dataclass(frozen=True)
class SeenView:
    """The latest map of seen space (map frame): an OccupancyGrid's cells."""

    origin: np.ndarray  # (2,)
    resolution: float
    cells: np.ndarray  # (nx, ny) int8: -1 unknown, 0 free, 100 occupied


@dataclass(frozen=True)
class Observation:
    t: float
    q: np.ndarray | None  # measured, tree.movable_names order
    map_from_base: np.ndarray | None
    target: RecallMatch | None
    target_reason: str
    voxels: VoxelView | None
    seen: SeenView | None = None
    # The cameras a search view keeps the arm out of, once their mounts are known (TF).
    views: tuple[ViewCamera, ...] = ()


@dataclass(frozen=True)
class TaskCommand:
    positions: np.ndarray | None  # full target (tree.movable_names), None = send nothing
    grasp_track: int | None  # the track declared as being grasped
    # The track the gripper closed on, from the lift on (the task has no release: it
    # holds it to the end). world_state reports it held; the kernel never reads it.
    held_track: int | None = None


@dataclass(frozen=True)
class GrabConfig:
    label: str
    arm: ArmModel
    capsules: CapsuleSet
    hand_capsules: np.ndarray  # (G,) bool: capsules on the hand links
    limits: Limits
    speed_fraction: float
    base_cols: tuple[int, int, int]  # forward, side, yaw columns
    gripper_cols: np.ndarray
    gripper_open: np.ndarray
    gripper_closed: np.ndarray
    gripper: GripperModel
    footprint: Footprint
    obstacle_band: tuple[float, float]
    standoff_distances: tuple[float, ...]
    voxel_clearance_m: float  # what a plan keeps from every voxel it must not touch
    recheck_clearance_m: float  # what it must still keep at the declaration (kernel + 3 mm)
    # What the plan under way must keep to go on when that recheck's re-plan finds
    # nothing (kinds/task_controller.keep_clearance); None: abort as before.
    keep_clearance_m: float | None = None
    # From the pre-grasp to the grasp pose, what the rest of the motion must still keep
    # from the voxel map as it grows under the moving arm (None: not watched). With the
    # kernel's voxel check on, its margin + 3 mm: the kernel E-stops on the first command
    # that comes within its margin, so the task stops short of that and plans again.
    guard_clearance_m: float | None = None
    # How a clearance to an occupied cell is measured. False: the kernel's rule, to the
    # cell's centre less its half diagonal (model/collision.capsules_vs_grid), which a plan
    # the kernel checks against voxels must keep. True: to the cell's cube exactly
    # (capsules_vs_cells), up to 1.8 cm more at 5 cm cells; for the kernel's voxel check
    # off, where nothing else judges the arm against the cells.
    cell_cubes: bool = False
    # With cell_cubes and the points' tops, each cell's box ends this far above the
    # highest point the depth camera put in it (perception/cell_tops.py): the depth noise
    # and what the camera's sampling (about 1 cm between pixels at 1 m) can miss.
    cell_top_margin_m: float = 0.01
    grasp_lift_allowance_m: float = 0.0  # the kernel's (0 without the exclusion)
    max_arm_attempts: int = 60  # IK-planned (standoff, grasp) pairs per plan: bounds its time
    min_observations: int = 5
    recall_timeout_s: float = 12.0
    search: bool = True  # not in the world state after look_after_s: look (the arm view)
    look_after_s: float = 2.0  # recall this long where the robot starts, then search
    view_dwell_s: float = 4.0  # each search view waits this long for the label
    # The base's sideways slides after the first view, from where the search began (+:
    # the base's left), in order. 0.7 m apart: the detection camera's view across the
    # counter is about 0.8 m wide. In the kitchen the back counter runs 1.4 m to the
    # left of the default start (the stove from 0.8 m on, where nothing may stand) and
    # 2.0 m to its right. A slide whose goal is outside the voxel grid (it follows the
    # base, 2.4 m across) goes back where the search began first, without a wait.
    search_slides_m: tuple[float, ...] = (0.7, -0.7, -1.4)
    search_backoffs_m: tuple[float, ...] = tuple(round(0.05 * i, 2) for i in range(9))
    seen_map: bool = False  # plan the base on the map of seen space (Lattice)
    start_clear_m: float = 0.0  # declared clear floor around the start footprint
    moved_tol_m: float = 0.05
    lost_timeout_s: float = 2.0
    max_replans: int = 2
    approach_speed_mps: float = 0.06
    lift_speed_mps: float = 0.03
    settle_after_move_s: float = 3.0  # hold this long before re-planning for a moved object
    replan_wait_s: float = 7.0  # after a move, keep re-trying the plan this long
    replan_every_s: float = 0.5
    lift_m: float = 0.10
    pregrasp_m: float = 0.10
    tilts_rad: tuple[float, ...] = (0.0, 0.3, 0.5, 0.7, 0.9)
    side_pitches_rad: tuple[float, ...] = (0.0, 0.26, 0.52)
    carry_tcp_base: tuple[float, float, float] = (0.35, 0.0, 1.15)
    # The capsule pairs the kernel's self-collision check tests (model/collision
    # .self_collision_pairs of the description's allowed pairs), and what a look posture
    # and the way to it keep between them.
    self_pairs: tuple[np.ndarray, np.ndarray] | None = None
    self_clearance_m: float = 0.02
    look_heights_m: tuple[float, ...] = (1.05, 1.2)
    escape_up_m: float = 0.08
    hold_s: float = 1.5
    close_s: float = 1.0
    overhead_clearance_m: float = 0.35
    settle_tol: float = 0.03
    settle_timeout_s: float = 3.0


@dataclass
class PhaseRecord:
    phase: str
    start: float
    end: float | None = None
    planning_ms: float = 0.0
    detail: str = ""


@dataclass
class SearchView:
    """One view the search took: where the base stood, the arm, when, and what it saw."""

    t: float
    base: tuple[float, float, float]  # map frame x, y, yaw
    arm: str  # "as it was" or "carry"
    seen: bool = False  # the label was in the world state during this view
    detail: str = ""


@dataclass
class _Plan:
    target: RecallMatch
    grasp: GraspChoice
    standoff: tuple[float, float, float]
    q_carry: list[np.ndarray]  # to the arm high and close to the base, for the drive
    pregrasp: list[np.ndarray]  # carry -> pre-grasp at the standoff, IK waypoints
    base_path: list[tuple[float, float, float]]
    approach: list[np.ndarray]
    lift: list[np.ndarray]


@dataclass
class GrabTask:
    cfg: GrabConfig
    phase: str = "recall"
    records: list[PhaseRecord] = field(default_factory=list)
    outcome: str = ""
    outcome_kind: AbortKind | None = None  # set with ``outcome`` when the task aborts
    replans: int = 0
    _plan: _Plan | None = None
    _traj: Trajectory | None = None
    _hold: np.ndarray | None = None
    _map_from_origin: np.ndarray | None = None
    _lost_since: float | None = None
    _declared: int | None = None
    _held: int | None = None
    _phase_t0: float = 0.0
    _refined: bool = False
    _next_plan_t: float = 0.0
    _settled: bool = False
    _capsule_edges: tuple[Any, ...] | None = None  # the FK walk to the capsules' links
    _heights: np.ndarray | None = None  # _cell_heights' result, for the grid _heights_of
    _heights_of: VoxelView | None = None
    # _without_object's result: the grid, the object's box, and the grid without it.
    _masked: tuple[VoxelView, tuple[Any, Any], np.ndarray] | None = None
    _short_m: float = math.inf  # this plan's least pre-grasp IK position error
    # The target the wrist bound missed least (excess, 4x4 base frame): _within_reach
    _wrist_short: tuple[float, np.ndarray] | None = None
    views: list[SearchView] = field(default_factory=list)  # the search's views, in order
    _view_t0: float | None = None  # when the current view's wait began (None: moving)
    _relook: bool = False  # the current search view is the look before a second plan
    _relooked: bool = False  # that look was taken (once per task)
    _slides_tried: int = 0  # how many of cfg.search_slides_m were tried (taken or refused)
    _transit: bool = False  # the base is on its way back where the search began (no view)
    _under_way: _Plan | None = None  # the plan a failed recheck sent back to planning
    # What the motion under way was last checked on: the grid's cells (the shell makes a
    # new VoxelView every tick around the same array) and the object's box.
    _guarded: tuple[np.ndarray, tuple[float, ...], tuple[float, ...]] | None = None
    _pre_start: np.ndarray | None = None  # where the pre-grasp motion began (the standoff)
    # The object's box (lo, hi; map) when the grasp was declared: the kernel verifies the
    # declaration on it and keeps it in its exclusion, joined with the track's box now.
    _declared_box: tuple[np.ndarray, np.ndarray] | None = None
    _recheck_floor: float | None = None  # set when that plan was kept: what it must clear
    # The carry posture's IK for the arm configuration it was solved from.
    _carry_cache: tuple[bytes, np.ndarray | None] | None = None
    # The look posture chosen from the arm configuration it was solved from (_look_rows).
    _look_cache: tuple[bytes, tuple[list[np.ndarray], str] | None] | None = None
    _no_plan_kind: AbortKind = "no_arm_plan"  # what the last failed _make_plan ran into
    # Where the robot has been: map cells (global lattice keys) under its grown footprint
    # at every pose it was measured at (it stood there), and the declared start zone.
    _own: set[tuple[int, int]] = field(default_factory=set)
    _own_at: tuple[float, float, float] | None = None

    @property
    def tracked_id(self) -> int | None:
        """The world_state track the current plan is about (the shell prefers it)."""
        return self._plan.target.track_id if self._plan is not None else None

    # -- the tick ------------------------------------------------------------------------
    def update(self, obs: Observation) -> TaskCommand:
        if obs.q is None or obs.map_from_base is None:
            return TaskCommand(self._hold, self._declared, self._held)  # blind: hold
        if self._hold is None:
            self._hold = obs.q.copy()  # start from where the robot is: no jump
            self._enter("recall", obs.t)
        if self._map_from_origin is None:
            self._map_from_origin = obs.map_from_base @ self._base_from_origin(obs.q)
        if self.cfg.seen_map and obs.seen is not None:
            self._note_own(obs.map_from_base, obs.seen.resolution)
        self._dispatch()[self.phase](obs)
        return TaskCommand(self._hold.copy(), self._declared, self._held)

    # -- phases --------------------------------------------------------------------------
    def _dispatch(self) -> dict[str, Callable[[Observation], None]]:
        return {"recall": self._recall, "search": self._search, "plan": self._plan_phase,
                "carry": self._carry,
                "pregrasp": self._pregrasp,
                "navigate": self._navigate, "approach": self._approach,
                "retreat": self._retreat, "close": self._close,
                "lift": self._lift, "hold": self._hold_phase, "done": self._idle,
                "aborted": self._idle}

    def _recall(self, obs: Observation) -> None:
        m = obs.target
        if m is not None and self._observations_ok(m):
            self._found(obs.t, m)
        elif self.cfg.search and m is None \
                and obs.t - self._phase_t0 > self.cfg.look_after_s:
            self._start_search(obs)
        elif obs.t - self._phase_t0 > self.cfg.recall_timeout_s:
            self._abort(obs.t, f"recall_object({self.cfg.label!r}) found nothing within "
                        f"{self.cfg.recall_timeout_s} s: {obs.target_reason}", "not_found")

    def _found(self, t: float, m: RecallMatch) -> None:
        self._enter("plan", t, f"track {m.track_id} at "
                    f"({m.xyz[0]:.3f}, {m.xyz[1]:.3f}, {m.xyz[2]:.3f})")

    # -- search --------------------------------------------------------------------------
    def _start_search(self, obs: Observation, relook: bool = False) -> None:
        """The view: the arm to the look posture where the base stands (``_look_rows``;
        the home pose hides part of the counter from the cameras on the base), or to the
        carry posture where the cameras' mounts are not known. ``relook``: the view is
        the look before a second plan (``_plan_phase``), not a search for the label."""
        assert obs.map_from_base is not None
        here = _pose_of(obs.map_from_base)
        arm, rows, shown = "carry", None, ""
        look = self._look_rows(obs, here)
        if look is not None:
            (rows, shown), arm = look, "look"
        else:
            carry = self._carry_posture()
            rows = None if carry is None or obs.voxels is None else \
                self._carry_rows(carry, here, obs.voxels)
        self._relook = relook
        self._enter("search", obs.t, "the arm clear of the cameras' views, to plan again"
                    if relook else "the arm clear of the detection camera's view")
        why = "to plan again" if relook else ""
        if rows is None:
            self.views.append(SearchView(obs.t, here, "as it was", detail=", ".join(
                w for w in (why, "no carry posture clear of the map") if w)))
            self._traj = self._timed(obs.t, [self._hold, self._hold])
        else:
            self.views.append(SearchView(obs.t, here, arm,
                                         detail=", ".join(w for w in (why, shown) if w)))
            self._traj = self._timed(obs.t, [self._hold, *rows])
        self._view_t0 = None

    def _search(self, obs: Observation) -> None:
        m, view = obs.target, self.views[-1]
        if m is not None and not self._transit:
            view.seen = True
        if self._relook:
            # Waited out whatever it sees: what is missing is the map around the object.
            if self._view_t0 is None:
                if not self._follow(obs):
                    return
                self._view_t0 = obs.t
            if obs.t - self._view_t0 >= self.cfg.view_dwell_s:
                self._enter("plan", obs.t, "after a second look")
            return
        if m is not None and self._observations_ok(m):
            self._found(obs.t, m)
            return
        if self._view_t0 is None:
            if not self._follow(obs):
                return
            self._view_t0 = obs.t  # arrived (or stopped): wait for the label
        if self._transit:
            self._transit = False  # back where the search began: on to the slide
        elif obs.t - self._view_t0 < self.cfg.view_dwell_s:
            return
        self._search_failed(obs)

    def _search_failed(self, obs: Observation) -> None:
        """The view waited out without the label: the next slide, or, every view taken,
        aborted with what was seen."""
        if self._slide(obs):
            return
        n = len(self.views)
        views = f"{n} view{'s' if n != 1 else ''}"
        if any(v.seen for v in self.views):
            why = (f"the {self.cfg.label} was seen but not {self.cfg.min_observations} "
                   f"times")
        else:
            why = f"the label {self.cfg.label!r} was never detected"
        self._abort(obs.t, f"not found after {views}: {why} ({obs.target_reason})",
                    "not_found")

    def _slide(self, obs: Observation) -> bool:
        """Start the next sideways slide of the search that has a base path, with the arm
        held as it is; False when none is left. The path is the base planner's, as for
        a standoff (the lattice of seen space with ``seen_map``), and the held arm must
        keep ``voxel_clearance_m`` (or, where the robot already stands closer, no less
        than it does now) at every pose along it."""
        cfg, vox = self.cfg, obs.voxels
        if vox is None or not self.views or self._hold is None:
            return False
        assert obs.map_from_base is not None
        here = _pose_of(obs.map_from_base)
        maps = self._base_maps(vox, obs.seen, here)
        if maps is None:
            return False
        omap, footprint, lattice = maps
        floor = min(cfg.voxel_clearance_m, self._clearance(self._hold, here, vox, None))

        def beside(off: float) -> tuple[list[tuple[float, float, float]] | None, bool]:
            """The path to ``off`` beside where the search began, or as little further
            back as it takes for a free footprint (the kitchen's default start is within
            the planning margin of the counter), clear for the held arm; and whether
            the goal lay outside the grid."""
            x0, y0, yaw0 = self.views[0].base
            outside = False
            for back in cfg.search_backoffs_m:
                goal = (x0 - back * math.cos(yaw0) - off * math.sin(yaw0),
                        y0 - back * math.sin(yaw0) + off * math.cos(yaw0), yaw0)
                path = None
                if lattice is not None:
                    if lattice.pose_free(*goal):
                        path = lattice.path(here, goal)
                elif not omap.contains(goal[0], goal[1]):
                    outside = True
                elif footprint.free(omap, *goal):
                    path = plan_base_path(omap, footprint, here, goal)
                path = self._clear_drive(path, vox, floor)
                if path is not None:
                    return path, False
            return None, outside

        while self._slides_tried < len(cfg.search_slides_m):
            off = cfg.search_slides_m[self._slides_tried]
            path, outside = beside(off)
            if path is None and outside and not self._transit:
                back, _ = beside(0.0)
                if back is not None and math.dist(back[-1][:2], here[:2]) > 0.05:
                    self._transit = True
                    self._traj = self._timed(obs.t, self._drive_rows(back))
                    self._view_t0 = None
                    return True
            self._slides_tried += 1
            if path is None:
                continue
            side = "left" if off > 0 else "right"
            self.views.append(SearchView(obs.t, path[-1], self.views[-1].arm,
                                         detail=f"the base {abs(off):.2f} m to the {side}"))
            self._traj = self._timed(obs.t, self._drive_rows(path))
            self._view_t0 = None
            return True
        return False

    def _base_maps(self, vox: VoxelView, seen: SeenView | None,
                   here: tuple[float, float, float],
                   ) -> tuple[ObstacleMap, Footprint, Lattice | None] | None:
        """What the base is planned on: the voxel map's cells in the obstacle band and the
        planning footprint, and with ``seen_map`` the lattice of seen space (None when
        that map has not arrived)."""
        cfg = self.cfg
        omap = obstacle_map(vox.occupancy, vox.origin, vox.resolution, vox.map_from_grid,
                            *cfg.obstacle_band)
        footprint = for_planning(cfg.footprint, vox.resolution)
        if not cfg.seen_map:
            return omap, footprint, None
        if seen is None:
            return None
        return omap, footprint, self._lattice(seen, here)

    def _clear_drive(self, path: list[tuple[float, float, float]] | None, vox: VoxelView,
                     floor: float) -> list[tuple[float, float, float]] | None:
        """``path`` iff the held configuration keeps ``floor`` from the voxels at every
        pose along it (half a cell apart)."""
        assert self._hold is not None
        if path is None or any(self._clearance(self._hold, pose, vox, None) < floor  # type: ignore[arg-type]
                               for pose in _densify(path, vox.resolution / 2)):
            return None
        return path

    def _drive_rows(self, path: list[tuple[float, float, float]]) -> list[np.ndarray]:
        """The held configuration at each pose of a base path (its first is where the
        base is)."""
        assert self._hold is not None
        rows = [self._hold]
        yaw_col = self.cfg.base_cols[2]
        for pose in path[1:]:
            row = self._hold.copy()
            row[list(self.cfg.base_cols)] = self._base_joints(pose)
            # The yaw joint turns the way the path was checked (no 2 pi jump).
            prev = rows[-1][yaw_col]
            row[yaw_col] = prev + math.remainder(row[yaw_col] - prev, 2 * math.pi)
            rows.append(row)
        return rows

    def _plan_phase(self, obs: Observation) -> None:
        if obs.t < self._next_plan_t:
            return
        started = time.perf_counter()
        result = self._make_plan(obs)
        self.records[-1].planning_ms += (time.perf_counter() - started) * 1e3
        if isinstance(result, str):
            refining = self.records[-1].detail.startswith("refine")
            if refining and self._plan is not None:
                # Nothing better from here: keep the plan the robot is executing; the
                # check at the declaration below decides whether it is still clear.
                self._enter("navigate", obs.t, f"keep the first plan ({result[:80]})")
                self._traj = self._timed(obs.t, [self._hold, self._hold])
                return
            if self.replans > 0 and obs.t - self._phase_t0 < self.cfg.replan_wait_s:
                # The world just changed (the object moved): OctoMap needs a few updates
                # to clear where it was. Hold and try again.
                self._next_plan_t = obs.t + self.cfg.replan_every_s
                return
            if self._keep_under_way(obs, result):
                return
            # Not for a width: the object's own measured box is what refused it.
            if self.cfg.search and self._plan is None and self.replans == 0 \
                    and not self._relooked and self._no_plan_kind != "too_wide":
                self._relooked = True
                self._start_search(obs, relook=True)
                return
            self._abort(obs.t, f"no grasp plan: {result}", self._no_plan_kind)
            return
        self._plan = result
        self._under_way = None
        self._recheck_floor = None
        self._enter("carry", obs.t, f"{result.grasp.kind} grasp ({result.grasp.reason}) "
                    f"from base pose ({result.standoff[0]:.2f}, {result.standoff[1]:.2f}, "
                    f"{math.degrees(result.standoff[2]):.0f} deg)")
        self._traj = self._timed(obs.t, [self._hold, *result.q_carry])

    def _carry(self, obs: Observation) -> None:
        if self._follow(obs):
            p = self._plan
            assert p is not None
            self._enter("navigate", obs.t, f"{len(p.base_path)} waypoints")
            self._traj = self._timed(obs.t, self._drive_rows(p.base_path))

    def _object_still_there(self, obs: Observation) -> bool:
        """Re-recall: True iff the object is where the plan put it. Moved more than
        moved_tol_m -> back to plan (at most max_replans times, then abort); missing from
        the world state for lost_timeout_s -> abort (holding). False while waiting."""
        p = self._plan
        assert p is not None
        m = obs.target
        if m is None:
            if self._lost_since is None:
                self._lost_since = obs.t
            if obs.t - self._lost_since > self.cfg.lost_timeout_s:
                self._declared = None
                self._abort(obs.t, f"the {self.cfg.label} disappeared from the world state "
                            f"before the approach ({obs.target_reason}); holding", "lost")
            return False
        self._lost_since = None
        moved = float(np.linalg.norm(np.subtract(m.xyz, p.target.xyz)))
        if moved <= self.cfg.moved_tol_m:
            return True
        self._replan(obs.t, f"the {self.cfg.label} moved {moved:.3f} m: re-recall and "
                     "re-plan", "moved")
        # world_state's track follows a moved object over a few frames: let it settle.
        self._next_plan_t = obs.t + self.cfg.settle_after_move_s
        return False

    def _replan(self, t: float, why: str, kind: AbortKind) -> None:
        """Back to planning, or, with the re-plans spent, aborted with ``kind``."""
        self._declared = None
        if self.replans >= self.cfg.max_replans:
            self._abort(t, f"{why}, but {self.replans} re-plans are spent; holding", kind)
            return
        self.replans += 1
        self._enter("plan", t, f"{why} ({self.replans})")

    def _navigate(self, obs: Observation) -> None:
        if not self._follow(obs) or not self._object_still_there(obs):
            return
        p = self._plan
        assert p is not None
        if not self._refined:
            # Seen from the standoff the map and the object's box are better than from
            # where the plan was made: plan once more from here (a short plan: the
            # nearest standoff is this one) before the hand goes near the object.
            self._refined = True
            self._enter("plan", obs.t, "refine the grasp from the standoff")
            return
        # The map has grown and the track has been refined since planning: what the
        # hand will do next must still be clear with the object's box as world_state
        # has it NOW, the same box the kernel takes when it accepts the declaration.
        m = obs.target
        floor = self.cfg.recheck_clearance_m if self._recheck_floor is None \
            else self._recheck_floor
        if m is not None and obs.voxels is not None and \
                self._least_clearance(p, obs.voxels, m) < floor:
            self._replan(obs.t, "the grasp is no longer clear of the voxel map", "no_arm_plan")
            self._under_way = p if self.phase == "plan" else None
            return
        # From the pre-grasp on, the hand works next to the object: declared, so the
        # kernel (if it has the grasp exclusion) leaves the object's own cells to it.
        self._declared = p.target.track_id
        self._enter("pregrasp", obs.t)
        self._pre_start = self._hold.copy()
        self._declared_box = None
        if m is not None:
            c, e = np.array(m.xyz, dtype=float), np.array(m.extent, dtype=float)
            self._declared_box = (c - e / 2, c + e / 2)
        self._traj = self._timed(obs.t, [self._hold, *p.pregrasp])

    def _least_clearance(self, p: _Plan, vox: VoxelView, m: RecallMatch) -> float:
        """The least clearance of what the hand does from the pre-grasp on, with the
        object's box as world_state has it now (the box the kernel's exclusion takes)."""
        return self._least_of([*p.pregrasp, *p.approach, *p.lift], p, vox, m)

    def _keep_under_way(self, obs: Observation, why: str) -> bool:
        """After a failed recheck and a re-plan that found nothing: go on with the plan
        under way iff it still clears keep_clearance_m on the map as it is now (with the
        kernel's voxel check off, contact; with it on, the kernel's margin + 3 mm, which it
        just failed, so never). True iff it goes on."""
        p, floor = self._under_way, self.cfg.keep_clearance_m
        if p is None or floor is None or obs.target is None or obs.voxels is None:
            return False
        least = self._least_clearance(p, obs.voxels, obs.target)
        if least < floor:
            return False
        self._plan, self._under_way, self._recheck_floor = p, None, floor
        self._enter("navigate", obs.t, f"keep the plan under way: {least * 100:.1f} cm clear "
                    f"(no better plan: {why[:80]})")
        self._traj = self._timed(obs.t, [self._hold, self._hold])
        return True

    def _clear_ahead(self, obs: Observation) -> bool:
        """On each new voxel map, from the pre-grasp to the grasp pose: the rest of the
        motion under way (from the command of now to the grasp pose) must still keep
        ``guard_clearance_m`` from the map as it is, with the object's box as the kernel
        leaves it to the hand (``_exclusion_as_the_kernel_has_it``). The map grows as
        the arm moves and the camera sees past it; a cell that appeared in the way stops
        the hand where it is and sends the task back to planning, before the kernel would
        E-stop on the first command into it. True iff the motion goes on."""
        floor, vox, m, p, traj = (self.cfg.guard_clearance_m, obs.voxels, obs.target,
                                  self._plan, self._traj)
        if floor is None or vox is None or m is None or p is None or traj is None:
            return True
        g = self._guarded
        if g is not None and g[0] is vox.occupancy and g[1] == m.xyz and g[2] == m.extent:
            return True  # nothing new: the rest of the motion was checked on this map
        self._guarded = (vox.occupancy, tuple(m.xyz), tuple(m.extent))
        m = self._exclusion_as_the_kernel_has_it(m)
        now = traj.sample(obs.t)
        later = list(traj.rows[traj.times > obs.t])
        if self.phase == "pregrasp":  # and the approach after it, down to the grasp pose
            later += list(p.approach)
        # The kernel judges every command, so the segments in between too: 4 per row.
        # The whole rest, not a horizon: watching only 0.6 s ahead backed the hand off
        # later, nearer the object, and the mug at (1.564, 0.426) found no plan after.
        rows = _between([now, *later], 4) or [now]
        least = self._least_of(rows, p, vox, m)
        if least >= floor:
            return True
        why = (f"the voxel map grew within {max(least, 0.0) * 100:.1f} cm of the "
               f"{self.phase} under way (it keeps {floor * 100:.1f} cm)")
        self._hold = now
        if self.phase == "retreat":  # already on the way back: stop there
            self._traj = self._timed(obs.t, [now, now])
            self._abort(obs.t, f"{why}; holding", "no_arm_plan")
            return False
        # Back the way the hand came, still declared (next to the object the kernel
        # leaves its cells to the hand only while it is), to where the pre-grasp motion
        # began; planning again starts there. That way must clear the map as it is now.
        back = [now, *traj.rows[traj.times <= obs.t][::-1]]
        if self.phase == "approach" and p.pregrasp:
            back += [*p.pregrasp[::-1]]
        if self._pre_start is not None:
            back.append(self._pre_start)
        dense = _between(back, 4)
        if dense and self._least_of(dense, p, vox, m) < floor:
            self._traj = self._timed(obs.t, [now, now])
            self._abort(obs.t, f"{why}, and so is the way back; holding", "no_arm_plan")
            return False
        self._enter("retreat", obs.t, why)
        self._traj = self._timed(obs.t, back, self.cfg.pregrasp_m / self.cfg.approach_speed_mps)
        return False

    def _exclusion_as_the_kernel_has_it(self, m: RecallMatch) -> RecallMatch:
        """The object with the box the kernel leaves to the hand (safety/decide.py,
        ``_exclusion_box``): the box at the declaration joined with the track's box now.
        With the box now alone, cells the kernel leaves out counted, and the watch
        stopped approaches the kernel accepted."""
        if self._declared_box is None:
            return m
        c, e = np.array(m.xyz, dtype=float), np.array(m.extent, dtype=float)
        lo = np.minimum(self._declared_box[0], c - e / 2)
        hi = np.maximum(self._declared_box[1], c + e / 2)
        return dataclasses.replace(m, xyz=tuple(((lo + hi) / 2).tolist()),
                                   extent=tuple((hi - lo).tolist()))

    def _least_of(self, rows: list[np.ndarray], p: _Plan, vox: VoxelView,
                  m: RecallMatch) -> float:
        return float(self._clearances(rows, [p.standoff], vox, m).min())

    def _retreat(self, obs: Observation) -> None:
        if not self._clear_ahead(obs):
            return
        if self._follow(obs):
            why = self.records[-1].detail
            self._declared = None  # back at the standoff: the object's cells count again
            self._replan(obs.t, why, "no_arm_plan")

    def _pregrasp(self, obs: Observation) -> None:
        if not self._clear_ahead(obs):
            return
        if not self._follow(obs) or not self._object_still_there(obs):
            return
        self._enter("approach", obs.t)
        p = self._plan
        assert p is not None
        self._traj = self._timed(obs.t, [self._hold, *p.approach],
                                 self.cfg.pregrasp_m / self.cfg.approach_speed_mps)

    def _approach(self, obs: Observation) -> None:
        if not self._clear_ahead(obs):
            return
        if self._follow(obs) and not self._settled:
            # The hand did not get to the grasp pose (something is in the way, e.g. a
            # finger on the object's rim): do not close on it.
            self._declared = None
            self._abort(obs.t, "the hand did not reach the grasp pose; holding",
                        "not_reached")
            return
        if self._traj is not None and obs.t >= self._traj.end and self._settled:
            closed = self._hold.copy()
            closed[self.cfg.gripper_cols] = self.cfg.gripper_closed
            self._enter("close", obs.t)
            self._traj = self._timed(obs.t, [self._hold, closed])

    def _close(self, obs: Observation) -> None:
        if self._traj is not None and obs.t >= self._traj.end:
            self._hold = self._traj.rows[-1].copy()
            if obs.t >= self._traj.end + self.cfg.close_s:  # squeeze before lifting
                p = self._plan
                assert p is not None
                rows = [self._hold]
                for r in p.lift:
                    row = r.copy()
                    row[self.cfg.gripper_cols] = self.cfg.gripper_closed
                    rows.append(row)
                self._enter("lift", obs.t)
                self._held = p.target.track_id
                # Slowly: world_state's track of the object follows it with a lag, and the
                # kernel's exclusion box follows the track (HZ-012).
                self._traj = self._timed(obs.t, rows, self.cfg.lift_m / self.cfg.lift_speed_mps)
        elif self._traj is not None:
            self._hold = self._traj.sample(obs.t)

    def _lift(self, obs: Observation) -> None:
        if self._follow(obs):
            self._enter("hold", obs.t)

    def _hold_phase(self, obs: Observation) -> None:
        if obs.t - self._phase_t0 >= self.cfg.hold_s:
            self._enter("done", obs.t)
            self.outcome = "done"

    def _idle(self, obs: Observation) -> None:
        pass  # done or aborted: hold the last target

    # -- the map of seen space -------------------------------------------------------------
    def _note_own(self, map_from_base: np.ndarray, res: float) -> None:
        """Add the cells under the grown footprint at the measured pose (at the first pose
        also the declared start zone), whenever the base has moved a centimetre or a
        hundredth of a radian since the last."""
        pose = _pose_of(map_from_base)
        last = self._own_at
        if last is not None and math.hypot(pose[0] - last[0], pose[1] - last[1]) < 0.01 \
                and abs(math.remainder(pose[2] - last[2], 2 * math.pi)) < 0.01:
            return
        fp = for_planning(self.cfg.footprint, res)
        if last is None and self.cfg.start_clear_m > 0:
            g = self.cfg.start_clear_m
            fp = Footprint((fp.min_xy[0] - g, fp.min_xy[1] - g),
                           (fp.max_xy[0] + g, fp.max_xy[1] + g), fp.margin, fp.sweep)
        r = fp.corner_radius()
        k0 = np.floor((np.array(pose[:2]) - r) / res).astype(int)
        k1 = np.floor((np.array(pose[:2]) + r) / res).astype(int)
        ki, kj = np.meshgrid(np.arange(k0[0], k1[0] + 1), np.arange(k0[1], k1[1] + 1),
                             indexing="ij")
        keys = np.stack([ki.ravel(), kj.ravel()], axis=1)
        inside = fp.hits((keys + 0.5) * res, *pose)
        self._own.update((int(a), int(b)) for a, b in keys[inside])
        self._own_at = pose

    def _lattice(self, seen: SeenView, here: tuple[float, float, float]) -> Lattice:
        """The lattice over the seen map grown to cover where the robot has been (and a
        corner radius beyond it, unknown): a pose is never refused for lying off a grid
        that only covers what the camera saw. Occupied cells whose centres lie under the
        robot's bare footprint where it stands now are its own body (the arm over the
        base, seen by its camera), not obstacles: free."""
        res = seen.resolution
        fp = for_planning(self.cfg.footprint, res)
        base = np.rint(seen.origin / res).astype(int)
        lo, hi = base.copy(), base + np.asarray(seen.cells.shape)
        if self._own:
            keys = np.array(sorted(self._own))
            lo, hi = np.minimum(lo, keys.min(axis=0)), np.maximum(hi, keys.max(axis=0) + 1)
        pad = math.ceil(fp.corner_radius() / res) + 1
        lo, hi = lo - pad, hi + pad
        cells = np.full(tuple(int(v) for v in hi - lo), -1, dtype=np.int8)
        i0, j0 = (base - lo).tolist()
        cells[i0:i0 + seen.cells.shape[0], j0:j0 + seen.cells.shape[1]] = seen.cells
        own = np.zeros(cells.shape, dtype=bool)
        if self._own:
            own[keys[:, 0] - lo[0], keys[:, 1] - lo[1]] = True
        ok = traversable_mask(cells, own)
        idx = np.argwhere(np.ones(cells.shape, dtype=bool))
        body = Footprint(self.cfg.footprint.min_xy, self.cfg.footprint.max_xy, 0.0)
        under = body.hits((lo + idx + 0.5) * res, *here).reshape(cells.shape)
        return Lattice(ok | under, lo * res, res, fp)

    # -- planning ------------------------------------------------------------------------
    def _make_plan(self, obs: Observation) -> _Plan | str:
        cfg, m = self.cfg, obs.target
        if m is None:
            self._no_plan_kind = "lost"
            return f"the {cfg.label} is no longer in the world state ({obs.target_reason})"
        if obs.voxels is None:
            self._no_plan_kind = "no_map"
            return "no voxel map to plan the base path on"
        vox = obs.voxels
        base_now = _pose_of(obs.map_from_base)
        maps = self._base_maps(vox, obs.seen, base_now)
        if maps is None:
            self._no_plan_kind = "no_map"
            return "no map of seen space to plan the base path on"
        omap, footprint, lattice = maps
        pts_map = _occupied_points_map(vox)
        centre, extent = np.array(m.xyz), np.array(m.extent)
        # The object's own box, when world_state has measured it from the depth cloud:
        # the grasp's width, axis and the pads' place across it come from it
        # (grasp_options). The voxel box (extent) stays what the overhead test and every
        # clearance check take.
        measured = None if m.geometry_size is None or m.geometry_centre is None \
            or m.geometry_yaw is None else MeasuredBox(np.array(m.geometry_centre),
                                                       np.array(m.geometry_size),
                                                       float(m.geometry_yaw))
        overhead = overhead_is_free(
            pts_map, centre, extent, cfg.overhead_clearance_m, vox.resolution,
            None if measured is None else float(measured.centre[2] + measured.size[2] / 2))
        reasons: list[str] = []
        self._short_m = math.inf
        self._wrist_short = None
        paths: dict[tuple[float, float, float], list[tuple[float, float, float]] | None] = {}
        # Every standoff with the grasps closing across the approach first; the ones with
        # the fingers a quarter turn round only if none of those gives a plan (they put a
        # finger toward the base, where a handle may be that a voxel box does not show).
        for turned in (False, True):
            attempts = 0
            for cand in standoff_candidates(centre[:2], np.array(base_now[:2]),
                                            cfg.standoff_distances, base_yaw=base_now[2]):
                if lattice is not None:
                    if not lattice.pose_free(*cand):
                        continue
                elif not omap.contains(cand[0], cand[1]) or not footprint.free(omap, *cand):
                    continue
                # The base path first: it is cheap, and without one no arm plan matters.
                if cand not in paths:
                    paths[cand] = plan_base_path(omap, footprint, base_now, cand) \
                        if lattice is None else lattice.path(base_now, cand)
                    if paths[cand] is None:
                        reasons.append("no free base path")
                path = paths[cand]
                if path is None:
                    continue
                options = grasp_options(centre, extent, vox.resolution, np.array(cand[:2]),
                                        cfg.gripper, overhead_free=overhead,
                                        tilts_rad=cfg.tilts_rad, pregrasp_m=cfg.pregrasp_m,
                                        side_pitches_rad=cfg.side_pitches_rad,
                                        lift_m=cfg.lift_m, measured=measured,
                                        measured_heights=self._heights_measured(measured,
                                                                                vox))
                if isinstance(options, GraspRefusal):
                    self._no_plan_kind = options.kind
                    return f"the {cfg.label} {options.reason}"
                for grasp in options:
                    if grasp.turned != turned:
                        continue
                    if attempts >= cfg.max_arm_attempts:
                        break
                    if not self._within_reach(cand, grasp):
                        reasons.append("beyond the arm's reach")
                        continue
                    attempts += 1
                    plan = self._arm_plan(obs, cand, path, grasp, vox, m, reasons)
                    if plan is not None:
                        return plan
        detail = "; ".join(f"{r} x{reasons.count(r)}" for r in sorted(set(reasons)))
        reach = {"pre-grasp out of reach", "beyond the arm's reach"}
        if not math.isfinite(self._short_m) and self._wrist_short is not None:
            assert self._hold is not None
            self._short_m = solve_ik(cfg.arm, self._wrist_short[1], self._hold,
                                     extra_seeds=3).pos_err_m
        if reasons and set(reasons) <= reach | {"no free base path"} \
                and math.isfinite(self._short_m):
            # Nothing failed but the reach: say by how much (the best pre-grasp IK's
            # remaining position error, over every free standoff with a base path).
            self._no_plan_kind = "out_of_reach"
            return (f"the {cfg.label} is {self._short_m * 100:.1f} cm beyond the arm's reach "
                    f"from every free base pose with a path ({detail})")
        # Nothing but footprints and base paths in the way: no base pose to work from;
        # nothing but those and the reach (the bound alone, no IK tried): out of reach;
        # anything else (IK lines, the arm's clearance): no arm plan from the base poses.
        self._no_plan_kind = "no_base_pose" if set(reasons) <= {"no free base path"} \
            else "out_of_reach" if set(reasons) <= reach | {"no free base path"} \
            else "no_arm_plan"
        return ("no standoff pose with a free footprint, a base path and a reachable, "
                f"collision-free arm ({detail or 'every footprint collides'})")

    def _arm_plan(self, obs: Observation, cand: tuple[float, float, float],
                  path: list[tuple[float, float, float]], grasp: GraspChoice, vox: VoxelView,
                  m: RecallMatch, reasons: list[str]) -> _Plan | None:
        cfg = self.cfg
        assert self._hold is not None
        hand_y_now = (obs.map_from_base[:3, :3] @ cfg.arm.tcp_poses(self._hold)[0][:3, 1])
        closing = grasp.closing if float(grasp.closing @ hand_y_now) >= 0 else -grasp.closing
        # A parallel gripper is symmetric about its closing axis: both signs are the same
        # grasp. The one nearer the hand's current roll first, the other if that fails.
        for sign in (1.0, -1.0):
            plan = self._arm_plan_rolled(obs, cand, path, grasp, sign * closing, vox, m,
                                         reasons)
            if plan is not None:
                return plan
        return None

    def _arm_plan_rolled(self, obs: Observation, cand: tuple[float, float, float],
                         path: list[tuple[float, float, float]], grasp: GraspChoice,
                         closing: np.ndarray, vox: VoxelView, m: RecallMatch,
                         reasons: list[str]) -> _Plan | None:
        cfg = self.cfg
        assert self._hold is not None
        base_from_map = np.linalg.inv(_pose_matrix(cand))
        rot = base_from_map[:3, :3] @ look_rotation(grasp.approach, closing)

        def target(p_map: np.ndarray) -> np.ndarray:
            t = np.eye(4)
            t[:3, :3] = rot
            t[:3, 3] = base_from_map[:3, :3] @ p_map + base_from_map[:3, 3]
            return t

        seed = self._hold.copy()
        pre = solve_ik(cfg.arm, target(grasp.pregrasp), seed, extra_seeds=3)
        if not pre.ok:
            reasons.append("pre-grasp out of reach")
            self._short_m = min(self._short_m, pre.pos_err_m)
            return None
        carry = self._carry_posture()
        if carry is None:
            reasons.append("no carry posture")
            return None
        # Carry -> pre-grasp as a Cartesian move of the TCP (position on a line, rotation
        # about one axis), so the hand stays as high as the two ends and does not swing
        # through neighbouring objects the way a joint-space blend can.
        carry_tcp = cfg.arm.tcp_poses(carry)[0]
        pre_tcp = target(grasp.pregrasp)
        # The carry posture's gripper is open, and IK moves only the arm: every row
        # below keeps it open.
        pre_path = self._ik_rows([_blend(carry_tcp, pre_tcp, float(u))
                                  for u in np.linspace(0.0, 1.0, 7)[1:]], carry)
        if pre_path is None:
            reasons.append("pre-grasp line out of reach")
            return None
        base_vals = self._base_joints(cand)
        for row in pre_path:
            row[list(cfg.base_cols)] = base_vals
            row[cfg.gripper_cols] = cfg.gripper_open
        # Every planned configuration must clear the voxels by voxel_clearance_m (below).
        # The move to the pre-grasp is checked as soon as it is known: most standoffs that
        # fail, fail there, and the approach and lift IK would be wasted on them (with
        # the voxel check on, this halved the mug's planning time).
        need = cfg.voxel_clearance_m
        dense_pre = _between([carry, *pre_path], 3)
        if (self._clearances(dense_pre, [cand], vox, m) < need).any():
            reasons.append("the arm would come within the voxel clearance (pre-grasp)")
            return None
        approach = self._ik_rows([target(grasp.pregrasp + u * (grasp.tcp - grasp.pregrasp))
                                  for u in np.linspace(0.0, 1.0, 6)[1:]], pre_path[-1])
        if approach is None:
            reasons.append("approach line out of reach")
            return None
        lift = self._ik_rows([target(grasp.tcp + u * (grasp.lift - grasp.tcp))
                              for u in np.linspace(0.0, 1.0, 5)[1:]], approach[-1])
        if lift is None:
            reasons.append("lift line out of reach")
            return None
        base_now = _pose_of(obs.map_from_base)
        for row in (*approach, *lift):
            row[list(cfg.base_cols)] = base_vals
            row[cfg.gripper_cols] = cfg.gripper_open
        # The rest of the clearance: the drive, and (outside the object's own cells, for
        # the hand) approach and lift. The posture change at the start may not come closer
        # than the start itself is (a robot parked within the clearance may leave it,
        # never go deeper).
        to_carry = self._carry_rows(carry, base_now, vox)
        if to_carry is None:
            reasons.append("the arm would come within the voxel clearance (carry)")
            return None
        drive = _densify(path, vox.resolution / 2)
        for rows, poses, grasped, what in (([carry] * len(drive), drive, None, "drive"),
                                           ([*approach, *lift], [cand], m, "approach/lift")):
            if (self._clearances(rows, poses, vox, grasped) < need).any():
                reasons.append(f"the arm would come within the voxel clearance ({what})")
                return None
        return _Plan(m, grasp, cand, to_carry, pre_path, path, approach, lift)

    def _carry_rows(self, carry: np.ndarray, base_now: tuple[float, float, float],
                    vox: VoxelView) -> list[np.ndarray] | None:
        """Rows from the current configuration to ``carry``: directly, or first lifting
        the hand straight up ``escape_up_m`` (a hand parked low over a counter, whose
        joint-space blend to the carry posture would first dip toward it). No row or
        blend between rows comes closer to the voxels than the start itself is (a robot
        parked within the clearance may leave it, never go deeper)."""
        cfg = self.cfg
        assert self._hold is not None
        here = min(cfg.voxel_clearance_m, self._clearance(self._hold, base_now, vox, None))

        def clear(rows: list[np.ndarray]) -> bool:
            # 1 mm of slack: where the nearest cell is beside a capsule rather than below
            # it, a straight lift keeps the clearance constant up to the IK's own error.
            way = [a + u * (b - a) for a, b in itertools.pairwise([self._hold, *rows])
                   for u in np.linspace(0, 1, 8)[1:]]
            return bool((self._clearances(way, [base_now], vox, None) >= here - 1e-3).all())

        if clear([carry]):
            return [carry]
        tcp = cfg.arm.tcp_poses(self._hold)[0]
        ups = []
        for u in np.linspace(0.0, 1.0, 5)[1:]:
            up = tcp.copy()
            up[2, 3] += u * cfg.escape_up_m
            ups.append(up)
        rows = self._ik_rows(ups, self._hold)  # the fingers stay as they are
        if rows is None:
            return None
        rows.append(carry)
        return rows if clear(rows) else None

    def _ik_rows(self, poses: list[np.ndarray], q: np.ndarray) -> list[np.ndarray] | None:
        """IK at each TCP pose in turn (base frame), each seeded with the previous
        solution, the first with ``q``; None as soon as one is out of reach. Only the
        arm's joints change: the base and the gripper stay as in ``q``."""
        rows = []
        for pose in poses:
            r = solve_ik(self.cfg.arm, pose, q, extra_seeds=0, max_iter=300)
            if not r.ok:
                return None
            q = r.q.copy()
            rows.append(q)
        return rows

    def _segments(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The capsules' segment ends (B, G, 3), base frame, at each of ``rows`` (B, n).
        Only the capsules' links are posed (the walk to them; the rest stay NaN, unread)."""
        cfg = self.cfg
        if self._capsule_edges is None:
            self._capsule_edges = cfg.arm.tree.edges_to(sorted(set(cfg.capsules.links)))
        return cfg.capsules.segments(cfg.arm.tree.link_poses(rows, self._capsule_edges))

    def _clearance(self, q: np.ndarray, pose: tuple[float, float, float], vox: VoxelView,
                   grasped: RecallMatch | None) -> float:
        """Least capsule-to-occupied-cell clearance at configuration ``q`` with the base at
        ``pose`` (inf when nothing is within reach). With ``grasped``, the hand's capsules
        are tested without that object's cells, exactly as the kernel's grasp exclusion."""
        return float(self._clearances([q], [pose], vox, grasped)[0])

    def _clearances(self, rows: Sequence[np.ndarray],
                    poses: Sequence[tuple[float, float, float]], vox: VoxelView,
                    grasped: RecallMatch | None) -> np.ndarray:
        """``_clearance`` of each row with the base at the pose beside it (one pose: all
        rows there): one forward-kinematics call for them all."""
        cfg = self.cfg
        assert len(poses) in (1, len(rows))
        if len(cfg.capsules) == 0 or not len(rows):
            return np.full(len(rows), math.inf)
        from openral_cfg.task import voxel_clearance  # numba loads on the first plan only

        start, end = self._segments(np.stack(rows))
        grid_from_map = np.linalg.inv(vox.map_from_grid)
        reach = cfg.voxel_clearance_m + vox.resolution
        groups = [(np.ones(start.shape[1], dtype=bool), vox.occupancy)]
        if grasped is not None and cfg.hand_capsules.any():
            groups = [(~cfg.hand_capsules, vox.occupancy),
                      (cfg.hand_capsules, self._without_object(vox, grasped))]
        heights = self._cell_heights(vox) if cfg.cell_cubes else None
        grid_from_bases = [grid_from_map @ _pose_matrix(p) for p in poses]
        out = np.full(len(rows), math.inf)
        for r in range(len(rows)):
            grid_from_base = grid_from_bases[min(r, len(poses) - 1)]
            s = start[r] @ grid_from_base[:3, :3].T + grid_from_base[:3, 3]
            e = end[r] @ grid_from_base[:3, :3].T + grid_from_base[:3, 3]
            for sel, occ in groups:
                if not sel.any():
                    continue
                # model.collision's capsules_vs_cells / capsules_vs_grid, compiled (tested
                # equal to them): the grid rule is the kernel's, kept with its check on.
                if heights is not None:
                    got = voxel_clearance.cells_clearance(
                        s[sel], e[sel], cfg.capsules.radius[sel], occ, vox.origin,
                        vox.resolution, reach, heights)
                else:
                    got = voxel_clearance.grid_clearance(
                        s[sel], e[sel], cfg.capsules.radius[sel], occ, vox.origin,
                        vox.resolution, reach)
                out[r] = min(out[r], got)
        return out

    def _without_object(self, vox: VoxelView, grasped: RecallMatch) -> np.ndarray:
        """The grid without the object's cells, by the kernel's rule (HZ-012): the box
        (+1 voxel), raised by the lift allowance. Once per grid and box: a plan asks it
        for every row near the object."""
        key = (grasped.xyz, grasped.extent)
        if self._masked is not None and self._masked[0] is vox and self._masked[1] == key:
            return self._masked[2]
        a = self.cfg.grasp_lift_allowance_m
        masked = exclude_object_cells(vox.occupancy, vox.origin, vox.resolution,
                                      vox.map_from_grid,
                                      np.array(grasped.xyz) + np.array([0, 0, a / 2]),
                                      np.array(grasped.extent) + np.array([0, 0, a]))
        self._masked = (vox, key, masked)
        return masked

    def _heights_measured(self, measured: MeasuredBox | None, vox: VoxelView) -> bool:
        """Whether the grasp's heights come from the measured box (grasp_options): for an
        object lower than a cell, with the kernel's voxel check off. Its voxel box's top
        is then anywhere in one cell over an object smaller than it (the banana, 3.6 cm:
        3 cm over it). Taller objects keep the voxel heights: for all of them the
        measured heights were tried twice (docs/grab.md) and let the noisy apple of seed
        2 slip out of a pinch of its top, a sphere's top being a poor grip."""
        return (self.cfg.cell_cubes and measured is not None
                and float(measured.size[2]) < vox.resolution)

    def _cell_heights(self, vox: VoxelView) -> np.ndarray:
        """How high each cell's box reaches above its floor when the plan measures to the
        cells' boxes (``cell_cubes``), once per grid: from the points' tops
        (perception/cell_tops.py), or the whole cubes (``resolution``) without them."""
        if self._heights_of is not vox:
            self._heights = np.full(vox.occupancy.shape, float(vox.resolution)) \
                if vox.point_tops is None else vox.point_tops.cell_heights(
                    vox.occupancy, vox.origin, vox.resolution, vox.map_from_grid,
                    self.cfg.cell_top_margin_m)
            self._heights_of = vox
        assert self._heights is not None
        return self._heights

    def _within_reach(self, cand: tuple[float, float, float], grasp: GraspChoice) -> bool:
        """Cheap necessary conditions before any IK: every TCP target of the grasp lies
        within the arm's reach bound of its shoulder (ArmModel.reach_m), and, with the
        hand turned as the grasp needs it, puts the wrist point within its own bound
        (ArmModel.wrist_beyond_m: most standoffs out of reach fail here rather than after
        four IK seeds each). Where no IK was tried at all, the reach sentence's figure
        is the IK's remaining error at the target the wrist point missed least
        (``_wrist_short``): the bound's own excess understates it."""
        base_from_map = np.linalg.inv(_pose_matrix(cand))
        arm = self.cfg.arm
        rot = base_from_map[:3, :3] @ look_rotation(grasp.approach, grasp.closing)
        for p in (grasp.pregrasp, grasp.tcp, grasp.lift):
            local = base_from_map[:3, :3] @ p + base_from_map[:3, 3]
            if float(np.linalg.norm(local - arm.shoulder)) > arm.reach_m:
                return False
            target = np.eye(4)
            target[:3, :3], target[:3, 3] = rot, local
            beyond = arm.wrist_beyond_m(target)
            if beyond > 0.0:
                if self._wrist_short is None or beyond < self._wrist_short[0]:
                    self._wrist_short = (beyond, target)
                return False
        return True

    def _look_rows(self, obs: Observation, here: tuple[float, float, float]
                   ) -> tuple[list[np.ndarray], str] | None:
        """The rows to the look posture, and how it is shown: of the hand-down postures
        over the base's footprint (task/views.look_targets) that the IK reaches, that keep
        the kernel's self-collision pairs ``self_clearance_m`` apart on the way, and whose
        way the voxels allow (``_carry_rows``), the one whose capsules hide the least of
        the view cameras' images (task/views.hidden_fraction, summed). None without the
        cameras' mounts or the self-collision pairs (the caller takes the carry posture)."""
        cfg = self.cfg
        if not obs.views or cfg.self_pairs is None or obs.voxels is None:
            return None
        assert self._hold is not None
        key = self._hold.tobytes() + repr(here).encode()
        if self._look_cache is not None and self._look_cache[0] == key:
            return self._look_cache[1]
        pi, pj = cfg.self_pairs
        fp = cfg.footprint
        down = look_rotation(np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0]))
        best: tuple[float, list[np.ndarray], str] | None = None
        for tcp in look_targets(fp.max_xy[0], -fp.min_xy[0], fp.max_xy[1], cfg.look_heights_m):
            t = np.eye(4)
            t[:3, :3], t[:3, 3] = down, tcp
            r = solve_ik(cfg.arm, t, self._hold, extra_seeds=0, max_iter=100)
            if not r.ok:
                continue
            q = r.q.copy()
            q[cfg.gripper_cols] = cfg.gripper_open
            start, end = self._segments(q[None])
            hidden = sum(hidden_fraction(start[0], end[0], cfg.capsules.radius, c)
                         for c in obs.views)
            if best is not None and hidden >= best[0]:
                continue
            rows = self._carry_rows(q, here, obs.voxels)
            if rows is None:
                continue
            way = np.stack([a + u * (b - a) for a, b in itertools.pairwise([self._hold, *rows])
                            for u in np.linspace(0, 1, 9)])
            start, end = self._segments(way)
            if not pi.size or float(capsule_pair_clearance(
                    start, end, cfg.capsules.radius, pi, pj).min()) >= cfg.self_clearance_m:
                shown = f"the hand at ({tcp[0]:.2f}, {tcp[1]:.2f}, {tcp[2]:.2f}) m, " \
                    f"{hidden / len(obs.views) * 100:.0f} % of the views hidden"
                best = (hidden, rows, shown)
        out = None if best is None else (best[1], best[2])
        self._look_cache = (key, out)
        return out

    def _carry_posture(self) -> np.ndarray | None:
        """The arm high over the base's front edge, hand down, gripper open: what the base
        drives with (nothing hangs low over a counter or sweeps over objects)."""
        cfg = self.cfg
        assert self._hold is not None
        # A function of where the arm is now only: every standoff of one planning pass
        # asks it again (32 IK solves for the mug, with the voxel check on).
        key = self._hold.tobytes()
        if self._carry_cache is not None and self._carry_cache[0] == key:
            q = self._carry_cache[1]
            return None if q is None else q.copy()
        t = np.eye(4)
        t[:3, :3] = look_rotation(np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0]))
        t[:3, 3] = cfg.carry_tcp_base
        r = solve_ik(cfg.arm, t, self._hold)
        q = None
        if r.ok:
            q = r.q.copy()
            q[cfg.gripper_cols] = cfg.gripper_open
        self._carry_cache = (key, q)
        return None if q is None else q.copy()

    # -- helpers -------------------------------------------------------------------------
    def _observations_ok(self, m: RecallMatch) -> bool:
        return m.observations >= self.cfg.min_observations

    def _follow(self, obs: Observation) -> bool:
        """Track the current trajectory; True once it has ended and the robot settled."""
        assert self._traj is not None
        self._hold = self._traj.sample(obs.t)
        if obs.t < self._traj.end:
            return False
        assert obs.q is not None
        err = np.abs(obs.q - self._traj.rows[-1])
        err[self.cfg.gripper_cols] = 0.0  # fingers stop on the object, by design
        self._settled = bool(err.max() <= self.cfg.settle_tol)
        return self._settled or obs.t - self._traj.end > self.cfg.settle_timeout_s

    def _timed(self, t: float, rows: list[np.ndarray], min_s: float = 0.0) -> Trajectory:
        return timed(t, rows, self.cfg.limits, self.cfg.speed_fraction, min_total_s=min_s)

    def _base_from_origin(self, q: np.ndarray) -> np.ndarray:
        tree = self.cfg.arm.tree
        first = tree.movable_names[self.cfg.base_cols[0]]
        root_parent = next(j.parent_link for j in tree.joints if j.name == first)
        return tree.link_poses(q[None])[0, tree.link_index[root_parent]]

    def _base_joints(self, pose: tuple[float, float, float]) -> np.ndarray:
        """(forward, side, yaw) joint values that put base_link at ``pose`` (map)."""
        assert self._map_from_origin is not None
        t = np.linalg.inv(self._map_from_origin) @ _pose_matrix(pose)
        return np.array([t[0, 3], t[1, 3], math.atan2(t[1, 0], t[0, 0])])

    def _enter(self, phase: str, t: float, detail: str = "") -> None:
        if self.records and self.records[-1].end is None:
            self.records[-1].end = t
        self.phase = phase
        self._phase_t0 = t
        self.records.append(PhaseRecord(phase, t, None, 0.0, detail))

    def _abort(self, t: float, why: str, kind: AbortKind) -> None:
        self._declared = None
        self.outcome = why
        self.outcome_kind = kind
        self._enter("aborted", t, why)


def _between(rows: list[np.ndarray], per_segment: int) -> list[np.ndarray]:
    """``per_segment`` evenly spaced configurations along each joint-space segment of
    ``rows``, each segment's end included and its start not (the first row is left out)."""
    return [a + u * (b - a) for a, b in itertools.pairwise(rows)
            for u in np.linspace(0.0, 1.0, per_segment + 1)[1:]]


def _blend(a: np.ndarray, b: np.ndarray, u: float) -> np.ndarray:
    """The pose a fraction ``u`` of the way from ``a`` to ``b``: linear in position,
    about the single rotation axis from a's orientation to b's."""
    out = np.eye(4)
    out[:3, 3] = a[:3, 3] + u * (b[:3, 3] - a[:3, 3])
    w = rotation_error(b[:3, :3], a[:3, :3]) * u  # rotation from a to b, in the root frame
    angle = float(np.linalg.norm(w))
    if angle < 1e-12:
        out[:3, :3] = a[:3, :3]
        return out
    k = w / angle
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    rot = np.eye(3) + np.sin(angle) * kx + (1 - np.cos(angle)) * kx @ kx
    out[:3, :3] = rot @ a[:3, :3]
    return out


def _pose_matrix(pose: tuple[float, float, float]) -> np.ndarray:
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    t = np.eye(4)
    t[:2, :2] = [[c, -s], [s, c]]
    t[0, 3], t[1, 3] = x, y
    return t


def _pose_of(t: np.ndarray) -> tuple[float, float, float]:
    return float(t[0, 3]), float(t[1, 3]), math.atan2(t[1, 0], t[0, 0])


def _occupied_points_map(vox: VoxelView) -> np.ndarray:
    idx = np.argwhere(vox.occupancy > 0)
    c = vox.origin + (idx + 0.5) * vox.resolution
    return c @ vox.map_from_grid[:3, :3].T + vox.map_from_grid[:3, 3]


def _densify(path: list[tuple[float, float, float]], step: float) -> list[tuple[float, ...]]:
    out: list[tuple[float, ...]] = [path[0]]
    for a, b in itertools.pairwise(path):
        d = max(math.hypot(b[0] - a[0], b[1] - a[1]), abs(b[2] - a[2]) * 0.5)
        k = max(math.ceil(d / step), 1)
        for u in np.linspace(0, 1, k + 1)[1:]:
            out.append((a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1]),
                        a[2] + u * (b[2] - a[2])))
    return out
