"""safety_kernel: the only path from a task command to the actuators.

Every JointCommand on ``command_in_topic`` is checked and, if it passes, republished
unchanged on ``command_out_topic`` (the only topic mujoco_sim reads). Nothing is ever
forwarded otherwise, so the simulator holds its last accepted target.

Outcomes of one command, in the order they are decided:

1. **rejected** (fail closed, not latched): no joint state yet or a NaN in it (kind
   ``nan``), a NaN command or one naming an unknown joint (``nan`` / ``envelope``), and,
   when the world voxel check is on, no grid (``no_grid``, also an ``empty`` grid), a grid
   older than ``world_voxel_deadline_s`` by stamp against now (``stale``), a grid whose
   status is not ok or which exceeds ``world_voxel_max_cells`` (``over_capacity``), or a
   missing TF from base_frame to the grid's frame (``tf``).
2. **E-stop** (latched until ``reset()``): an envelope violation (``envelope``), a
   capsule pair closer than 0 m (``self``), a capsule within margin of an occupied voxel
   (``world``). Self and world checks run at the commanded configuration and at the
   measured one; the measured one is checked every tick, command or not.

Envelope, precisely: every commanded joint with position limits must satisfy
lo <= q_cmd <= hi, and |q_cmd - q_ref| / dt <= velocity_limit * max_joint_speed_factor,
where dt = 1 / rate_hz (one kernel period: a position target is what the servo chases
over the next period) and q_ref is the last accepted target of that joint, or its
measured position if it was never commanded since start/reset. Using the last accepted
target (not the measured position) keeps servo tracking lag from reading as speed, and
comparing against a fixed dt means a pause in the command stream cannot license a jump.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from openral_cfg.compiler.params import BASELINE_CHECKS, SafetyKernelParams
from openral_cfg.compiler.posture import baseline_violations
from openral_cfg.description.models import SafetySpec
from openral_cfg.kinematics import CapsuleSet, KinematicTree
from openral_cfg.runtime.collision import (
    capsule_pair_clearance,
    capsules_vs_grid,
    exclude_object_cells,
    self_collision_pairs,
)
from openral_cfg.runtime.component import Component, register
from openral_cfg.runtime.messages import (
    DetectedObject,
    GraspDeclaration,
    JointCommand,
    JointState,
    KernelStatus,
    VoxelGrid,
    WorldObjects,
)

# The loosest knob values a posture may carry at all (the SafetySpec bounds). The runtime
# does not read robot.yaml, so it re-checks the baseline checks and posture consistency
# against this floor; the robot's own, tighter floor was enforced at compile time.
RUNTIME_FLOOR = SafetySpec(
    max_joint_speed_factor=1.0, world_voxel_margin_m=0.0, world_voxel_deadline_s=5.0
)


MEASURED_SLACK_RAD = 0.01
MEASURED_SLACK_M = 0.002
STATE_MAX_AGE_S = 0.1  # a joint state older than this (5 periods at 50 Hz) is unknown


class KernelRefused(RuntimeError):
    """The plan's posture or hash fails the runtime re-check; the kernel will not start."""


def posture_problems(params: SafetyKernelParams) -> list[str]:
    """Why this kernel configuration is weaker than the baseline (empty iff it is not)."""
    problems = baseline_violations(params.posture, RUNTIME_FLOOR)
    # Belt and braces against a future change of the compiler helper's semantics.
    problems += [f"the {c} check is missing" for c in BASELINE_CHECKS
                 if c not in params.posture.checks and not any(c in p for p in problems)]
    if params.posture.world_voxel_enabled and params.voxels_topic is None:
        problems.append("world_voxel is enabled but the kernel has no voxels_topic")
    if params.posture.grasp_exclusion and (params.grasp_topic is None
                                           or params.objects_topic is None):
        problems.append("the grasp exclusion is on but the kernel has no grasp or objects topic")
    if params.command_in_topic == params.command_out_topic:
        problems.append("command_in_topic equals command_out_topic: the kernel is bypassed")
    return problems


@register("safety_kernel")
class SafetyKernel(Component[SafetyKernelParams]):
    params_model = SafetyKernelParams

    def __init__(self, node: Any, ctx: Any) -> None:
        super().__init__(node, ctx)
        p = self.params
        self.tree = KinematicTree(p.joints, p.base_frame)
        self.capsules = CapsuleSet(p.collision_geometry, self.tree)
        self._edges = self.tree.edges_to(self.capsules.links)
        self._pi, self._pj = self_collision_pairs(self.capsules.links, p.allowed_collision_pairs)
        n = len(self.tree.movable_names)
        movable = [j for j in p.joints if j.movable]
        self._lo = np.array([j.position_limits[0] if j.position_limits else -np.inf
                             for j in movable])
        self._hi = np.array([j.position_limits[1] if j.position_limits else np.inf
                             for j in movable])
        # Servo overshoot a measured position may show past a limit before it is a breach.
        self._slack = np.array([MEASURED_SLACK_M if j.joint_type == "prismatic"
                                else MEASURED_SLACK_RAD for j in movable])
        vmax = np.array([j.velocity_limit or 0.0 for j in movable])
        self._max_step = vmax * p.posture.max_joint_speed_factor / p.rate_hz
        self._checks = frozenset(p.posture.checks)
        self._world = p.posture.world_voxel_enabled and "world_voxel" in self._checks
        # Subscribe at construction so messages published before our first tick are kept.
        bus = ctx.bus
        self._state_sub = bus.subscribe(p.joint_states_topic, self.name)
        self._cmd_sub = bus.subscribe(p.command_in_topic, self.name)
        self._grid_sub = (bus.subscribe(p.voxels_topic, self.name)
                          if self._world and p.voxels_topic else None)
        # Grasp exclusion (HZ-003): a declaration plus world_state's tracks to verify it.
        self._grasp_on = self._world and p.posture.grasp_exclusion
        self._grasp_sub = (bus.subscribe(p.grasp_topic, self.name)
                           if self._grasp_on and p.grasp_topic else None)
        self._objects_sub = (bus.subscribe(p.objects_topic, self.name)
                             if self._grasp_on and p.objects_topic else None)
        hand = set(p.posture.grasp_links) if self._grasp_on else set()
        self._hand = np.array([link in hand for link in self.capsules.links], dtype=bool)
        self._declared: GraspDeclaration | None = None
        self._grasp_box: tuple[np.ndarray, np.ndarray] | None = None
        self._grasp_since: float | None = None
        self._tracks: dict[int, DetectedObject] = {}
        self.grasp_verified_ticks = 0
        self._state: JointState | None = None
        self._grid: VoxelGrid | None = None
        self._q_now = np.zeros(n)
        self._ref = np.zeros(n)
        self._commanded = np.zeros(n, dtype=bool)
        self._cols: dict[tuple[str, ...], np.ndarray | None] = {}
        self._batch = np.zeros((2, n))  # row 0 measured, row 1 commanded
        self._geometry_on = "self_collision" in self._checks or self._world
        self._measured_pending = False
        self.tick = 0
        self.estop: KernelStatus | None = None
        self.accepted = 0
        self.rejected: dict[str, int] = {}
        self.check_ms_total = 0.0
        self.check_ms_max = 0.0
        self.checks_run = 0

    # -- lifecycle -------------------------------------------------------------------
    def start(self) -> None:
        problems = posture_problems(self.params)
        expected = self.ctx.resources.get("plan_hash_verified")
        if not self.ctx.plan_hash or (expected is not None and expected != self.ctx.plan_hash):
            problems.append("the runtime did not hand over a verified plan hash")
        if problems:
            self._publish(KernelStatus(stamp=0.0, state="refused", kind="",
                                       detail="; ".join(problems)))
            raise KernelRefused("; ".join(problems))
        self._publish(KernelStatus(stamp=0.0, state="ok", kind="", detail="started"))

    def reset(self) -> None:
        """Clear the E-stop latch (an explicit operator action); targets restart from the
        measured state."""
        self.estop = None
        self._commanded[:] = False
        self._publish(KernelStatus(stamp=self._stamp(), state="ok", kind="", detail="reset"))

    # -- the tick --------------------------------------------------------------------
    def step(self, t: float) -> None:
        self.tick += 1
        for msg in self._state_sub.drain():
            self._state = msg
        if self._grid_sub is not None:
            for grid in self._grid_sub.drain():
                self._grid = grid
        if self._grasp_sub is not None and self._objects_sub is not None:
            for objs in self._objects_sub.drain():
                if isinstance(objs, WorldObjects):
                    self._tracks = {o.track_id: o for o in objs.objects}
            for decl in self._grasp_sub.drain():
                self._declare(decl, t)
        commands: list[JointCommand] = self._cmd_sub.drain()
        started = time.perf_counter()
        state_ok = self._update_state(t)
        if state_ok and self.estop is None and "envelope" in self._checks:
            self._measured_within_limits(t)
        # The measured configuration is checked once per tick: batched with the first
        # command's target when one reaches the geometry checks, alone otherwise.
        self._measured_pending = self.estop is None and state_ok and self._geometry_on
        # Only the newest command of a tick is a candidate: the simulator applies the newest
        # target anyway, and forwarding at most one per period is what makes the per-period
        # step bound a speed bound (a controller running faster than the kernel must not
        # stack several full steps into one period).
        if len(commands) > 1:
            self.rejected["superseded"] = self.rejected.get("superseded", 0) + len(commands) - 1
        for cmd in commands[-1:]:
            self._handle(cmd, t, state_ok)
        if self._measured_pending and self.estop is None:
            self._batch[0] = self._q_now
            self._check_geometry(self._batch[:1], t, ("measured",))
        self._measured_pending = False
        elapsed = (time.perf_counter() - started) * 1e3
        self.check_ms_total += elapsed
        self.check_ms_max = max(self.check_ms_max, elapsed)
        self.checks_run += 1

    def _update_state(self, t: float) -> bool:
        """Load the latest joint state into ``_q_now``; False if it is missing, names a
        joint the kernel does not know, holds a NaN, or is older than STATE_MAX_AGE_S (a
        simulator or driver that stopped publishing must not freeze the kernel's view)."""
        s = self._state
        if s is None or not 0.0 <= t - s.stamp <= STATE_MAX_AGE_S:  # future stamps too
            return False
        cols = self._columns(s.names)
        if cols is None or s.positions.shape != (len(s.names),):
            return False
        if not np.all(np.isfinite(s.positions)):
            return False
        self._q_now[:] = 0.0
        self._q_now[cols] = s.positions
        return True

    def _handle(self, cmd: JointCommand, t: float, state_ok: bool) -> None:
        if self.estop is not None:
            self._count("estopped")  # latched: nothing passes until reset()
            return
        if not state_ok:
            self._reject(t, "nan", "no usable joint state (none yet, older than "
                         f"{STATE_MAX_AGE_S} s, NaN, or unknown joints): the configuration "
                         "is unknown")
            return
        names = tuple(cmd.names)
        cols = self._columns(names) if names else None
        if cols is None:
            unknown = sorted(set(names) - set(self.tree.movable_names))
            self._reject(t, "envelope", f"command names no joint, or one the kernel does not "
                                        f"know: {unknown}")
            return
        pos = np.asarray(cmd.positions, dtype=float)
        if pos.shape != (len(names),) or not np.all(np.isfinite(pos)):
            self._reject(t, "nan", "command has a NaN/inf or a length that mismatches its names")
            return
        if self._world and not self._grid_usable(t):
            return
        if "envelope" in self._checks and not self._envelope_ok(cols, pos, names, t):
            self._count("envelope")
            return
        # One period's motion is bounded by the envelope, so the target is tested as a
        # configuration, not as a swept volume.
        if self._measured_pending:
            q, which = self._batch, ("measured", "commanded")
            q[0] = self._q_now
            self._measured_pending = False
        else:
            q, which = self._batch[1:], ("commanded",)
        # Joints this command leaves out keep chasing their last accepted targets, so that
        # is where they are checked, not where they happen to be measured now.
        q[-1] = np.where(self._commanded, self._ref, self._q_now)
        q[-1, cols] = pos
        if not self._check_geometry(q, t, which):
            self._count(self.estop.kind if self.estop is not None else "self")
            return
        self._ref[cols] = pos
        self._commanded[cols] = True
        self.accepted += 1
        # Forward a copy the kernel owns: a publisher mutating its array after publishing
        # must not change what the simulator applies.
        self.ctx.bus.publish(self.params.command_out_topic, JointCommand(
            stamp=cmd.stamp, names=names, positions=pos.copy(), source=self.name))

    # -- checks ------------------------------------------------------------------------
    def _envelope_ok(self, cols: np.ndarray, pos: np.ndarray, names: tuple[str, ...],
                     t: float) -> bool:
        lo, hi = self._lo[cols], self._hi[cols]
        bad = (pos < lo) | (pos > hi)
        if bad.any():
            i = int(np.argmax(bad))
            self._trip(t, "envelope", (names[i],),
                       f"{names[i]}={pos[i]:.4f} outside [{lo[i]:.4f}, {hi[i]:.4f}]",
                       min_distance=None)
            return False
        ref = np.where(self._commanded[cols], self._ref[cols], self._q_now[cols])
        excess = np.abs(pos - ref) - self._max_step[cols]
        i = int(np.argmax(excess))
        if excess[i] > 1e-9:
            speed = abs(pos[i] - ref[i]) * self.params.rate_hz
            limit = self._max_step[cols][i] * self.params.rate_hz
            self._trip(t, "envelope", (names[i],),
                       f"{names[i]} would move at {speed:.3f}/s > {limit:.3f}/s", None)
            return False
        return True

    def _measured_within_limits(self, t: float) -> None:
        """A measured joint beyond its limit (by more than servo overshoot) means the robot
        already left its envelope, whatever was commanded: E-stop."""
        over = (self._q_now < self._lo - self._slack) | (self._q_now > self._hi + self._slack)
        if over.any():
            i = int(np.argmax(over))
            name = self.tree.movable_names[i]
            self._trip(t, "envelope", (name,), f"measured {name}={self._q_now[i]:.4f} outside "
                       f"[{self._lo[i]:.4f}, {self._hi[i]:.4f}]", None)

    def _check_geometry(self, q: np.ndarray, t: float, which: tuple[str, ...]) -> bool:
        """Self and world checks at each row of ``q`` (labelled by ``which``), in row
        order; trips on the first hit."""
        if not self._geometry_on or len(self.capsules) == 0:
            return True
        poses = self.tree.link_poses(q, self._edges)
        start, end = self.capsules.segments(poses)
        clearance = None
        if "self_collision" in self._checks and self._pi.size:
            clearance = capsule_pair_clearance(start, end, self.capsules.radius,
                                               self._pi, self._pj)
        for row, label in enumerate(which):
            if clearance is not None:
                p = int(np.argmin(clearance[row]))
                if clearance[row, p] < 0.0:
                    links = (self.capsules.links[self._pi[p]],
                             self.capsules.links[self._pj[p]])
                    self._trip(t, "self", links, f"{links[0]} and {links[1]} overlap at the "
                               f"{label} configuration", float(clearance[row, p]))
                    return False
            if (self._world and self._grid is not None
                    and not self._world_ok(start[row], end[row], t, label)):
                return False
        return True

    def _world_ok(self, start: np.ndarray, end: np.ndarray, t: float, which: str) -> bool:
        """Capsules (G, 3 endpoints in base_frame) against the latest grid. A grid that is
        unusable is never trusted as "clear": commands are rejected by _grid_usable, and
        the measured-state monitor simply has nothing to test against (a stale grid is
        still used, since stopping on old evidence errs on the safe side)."""
        grid = self._grid
        assert grid is not None
        if not self._grid_sound(grid):
            return True
        t_grid = self._grid_from_base(grid, t)
        if t_grid is None:
            return True
        start = start @ t_grid[:3, :3].T + t_grid[:3, 3]
        end = end @ t_grid[:3, :3].T + t_grid[:3, 3]
        margin = self.params.posture.world_voxel_margin_m
        box = self._verified_grasp_box(t)
        if box is None:
            hit = capsules_vs_grid(start, end, self.capsules.radius, grid.occupancy,
                                   grid.origin, grid.resolution, margin)
        else:
            hit = self._grasp_split_check(start, end, grid, margin, box, t)
        if hit is None:
            return True
        link = self.capsules.links[hit.capsule]
        self._trip(t, "world", (link,), f"{link} within {margin} m of occupied cell "
                   f"{hit.cell} at the {which} configuration", hit.clearance_m, cell=hit.cell)
        return False

    def _declare(self, decl: GraspDeclaration, t: float) -> None:
        """Accept a declaration only if world_state holds that track, with that label,
        seen within grasp_track_max_age_s of now: the box is then world_state's, never the
        controller's. A withdrawal, or a declaration that fails, clears it."""
        self._declared, self._grasp_box, self._grasp_since = None, None, None
        if not decl.active:
            return
        box = self._track_box(decl, t)
        if box is not None:
            self._declared, self._grasp_box, self._grasp_since = decl, box, t

    def _track_box(self, decl: GraspDeclaration, t: float) -> tuple[np.ndarray, np.ndarray] | None:
        obj = self._tracks.get(decl.track_id)
        if obj is None or obj.label != decl.label:
            return None
        if not 0.0 <= t - obj.last_seen <= self.params.grasp_track_max_age_s:
            return None
        c, e = np.asarray(obj.xyz, dtype=float), np.asarray(obj.extent, dtype=float)
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(e)) and np.all(e >= 0)):
            return None
        return c, e

    def _verified_grasp_box(self, t: float) -> tuple[np.ndarray, np.ndarray] | None:
        """(centre, extent) in map of the declared grasp, or None (the full check for every
        link). The box verified at declaration, joined (bounding box of the two) with the
        track's current box while world_state still sees it fresh (what was allowed at
        declaration stays allowed), raised at the top by the posture's
        grasp_lift_allowance_m (the space the object is lifted into). At most
        grasp_max_duration_s after the declaration."""
        decl, box0 = self._declared, self._grasp_box
        if not self._grasp_on or decl is None or self._grasp_since is None or box0 is None:
            return None
        if t - self._grasp_since > self.params.grasp_max_duration_s:
            self._declared, self._grasp_box = None, None
            return None
        fresh = self._track_box(decl, t)
        lo, hi = box0[0] - box0[1] / 2, box0[0] + box0[1] / 2
        if fresh is not None:
            lo = np.minimum(lo, fresh[0] - fresh[1] / 2)
            hi = np.maximum(hi, fresh[0] + fresh[1] / 2)
        # ... and the space the object is lifted into (the hand hides it from the detector).
        hi = hi + np.array([0.0, 0.0, self.params.posture.grasp_lift_allowance_m])
        return (lo + hi) / 2, hi - lo

    def _grasp_split_check(self, start: np.ndarray, end: np.ndarray, grid: VoxelGrid,
                           margin: float, box: tuple[np.ndarray, np.ndarray],
                           t: float) -> Any:
        """Every non-hand capsule against the full grid; the hand's capsules against the
        grid without the declared object's cells (+1 voxel). The worse hit is returned,
        with capsule indices of the full set."""
        try:
            map_from_grid = (self.ctx.tf.lookup(self.params.map_frame, grid.frame_id,
                                                grid.stamp))
        except LookupError:
            map_from_grid = None
        if map_from_grid is None:  # cannot place the box: exclude nothing
            return capsules_vs_grid(start, end, self.capsules.radius, grid.occupancy,
                                    grid.origin, grid.resolution, margin)
        self.grasp_verified_ticks += 1
        hits = []
        body = np.flatnonzero(~self._hand)
        hand = np.flatnonzero(self._hand)
        if body.size:
            h = capsules_vs_grid(start[body], end[body], self.capsules.radius[body],
                                 grid.occupancy, grid.origin, grid.resolution, margin)
            if h is not None:
                hits.append(type(h)(int(body[h.capsule]), h.cell, h.clearance_m))
        if hand.size:
            masked = exclude_object_cells(grid.occupancy, grid.origin, grid.resolution,
                                          map_from_grid, box[0], box[1])
            h = capsules_vs_grid(start[hand], end[hand], self.capsules.radius[hand], masked,
                                 grid.origin, grid.resolution, margin)
            if h is not None:
                hits.append(type(h)(int(hand[h.capsule]), h.cell, h.clearance_m))
        return min(hits, key=lambda h: h.clearance_m) if hits else None

    def _grid_from_base(self, grid: VoxelGrid, t: float) -> np.ndarray | None:
        """T_grid_from_base(now), or None when TF cannot answer. A grid in base_frame is
        the base frame AT THE GRID'S STAMP: if the base has moved since, its cells must move
        with the world, not with the robot (0.1 m at 0.5 m/s and a 0.2 s old grid)."""
        p = self.params
        try:
            if grid.frame_id == p.base_frame:
                then_from_map = self.ctx.tf.lookup(p.base_frame, p.map_frame, grid.stamp)
                map_from_now = self.ctx.tf.lookup(p.map_frame, p.base_frame, t)
                return then_from_map @ map_from_now
            return self.ctx.tf.lookup(grid.frame_id, p.base_frame, t)
        except LookupError:
            return None

    def _grid_usable(self, t: float) -> bool:
        grid = self._grid
        posture = self.params.posture
        if grid is None or grid.status == "empty":
            self._reject(t, "no_grid", "no voxel grid received yet" if grid is None
                         else f"voxel grid is empty: {grid.detail}")
            return False
        if grid.status != "ok" or grid.occupancy.size > posture.world_voxel_max_cells:
            self._reject(t, "over_capacity", f"voxel grid unusable ({grid.status}, "
                         f"{grid.occupancy.size} cells): {grid.detail}")
            return False
        age = t - grid.stamp
        if not age <= posture.world_voxel_deadline_s:  # NaN stamps fail too
            self._reject(t, "stale", f"voxel grid is {age:.3f} s old "
                         f"(deadline {posture.world_voxel_deadline_s} s)")
            return False
        if not self._grid_sound(grid):
            self._reject(t, "nan", "voxel grid geometry is not finite or inconsistent")
            return False
        if self._grid_from_base(grid, t) is None:
            self._reject(t, "tf", f"no transform {self.params.base_frame} -> {grid.frame_id}")
            return False
        return True

    def _grid_sound(self, grid: VoxelGrid) -> bool:
        """Status ok, within the cell budget, finite and self-consistent geometry."""
        return (grid.status == "ok"
                and grid.occupancy.size <= self.params.posture.world_voxel_max_cells
                and grid.occupancy.ndim == 3 and grid.occupancy.shape == tuple(grid.size)
                and np.asarray(grid.origin).shape == (3,)
                and bool(np.all(np.isfinite(grid.origin)))
                and math.isfinite(grid.resolution) and grid.resolution > 0)

    # -- bookkeeping -------------------------------------------------------------------
    def _columns(self, names: tuple[str, ...]) -> np.ndarray | None:
        cols = self._cols.get(names, False)
        if cols is False:
            idx = [self.tree.column(n) for n in names]
            cols = None if any(i is None for i in idx) else np.array(idx, dtype=np.intp)
            self._cols[names] = cols
        return cols  # type: ignore[return-value]

    def _stamp(self) -> float:
        return float(self._state.stamp) if self._state is not None else 0.0

    def _count(self, kind: str) -> None:
        self.rejected[kind] = self.rejected.get(kind, 0) + 1

    def _reject(self, t: float, kind: Any, detail: str) -> None:
        self._count(kind)
        self._publish(KernelStatus(stamp=t, state="rejected", kind=kind, detail=detail,
                                   step=self.tick))

    def _trip(self, t: float, kind: Any, links: tuple[str, ...], detail: str,
              min_distance: float | None, cell: tuple[int, int, int] | None = None) -> None:
        self.estop = KernelStatus(stamp=t, state="estop", kind=kind, detail=detail,
                                  links=links, cell=cell, min_distance_m=min_distance,
                                  step=self.tick)
        self._publish(self.estop)

    def _publish(self, status: KernelStatus) -> None:
        self.ctx.bus.publish(self.params.status_topic, status)
