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

Grasp exclusion (HZ-012, only in a posture that has it, never without world_voxel): the
shell also reads the controller's declarations and world_state's tracks and looks up
T_map_from_grid; ``kernel_core.decide`` verifies, grants and applies it, and each of its
grasp events is published as an ``ok`` status with the event's reason.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from openral_cfg.contracts.messages import (
    GraspDeclaration,
    JointState,
    KernelStatus,
    VoxelGrid,
    WorldObjects,
)
from openral_cfg.model.kinematics import CapsuleSet, KinematicTree
from openral_cfg.runtime.component import Component
from openral_cfg.safety import decide as core
from openral_cfg.safety.decide import Inputs, KernelModel, Memory, decide, with_source
from openral_cfg.safety.params import SafetyKernelParams
from openral_cfg.safety.posture import posture_problems
from openral_cfg.safety.verification import KernelRefused, PlanVerification

MEASURED_SLACK_RAD, MEASURED_SLACK_M, STATE_MAX_AGE_S = (
    core.MEASURED_SLACK_RAD, core.MEASURED_SLACK_M, core.STATE_MAX_AGE_S)


class SafetyKernel(Component[SafetyKernelParams]):
    """The shell around ``kernel_core.decide``: gathers one tick's inputs from its ports
    (latest joint state and grid, this tick's commands, the grid's transform from its TF
    listener), calls the pure core, publishes the verdict and keeps the counters."""

    params_model = SafetyKernelParams

    def __init__(self, node: Any, ctx: Any) -> None:
        super().__init__(node, ctx)
        p = self.params
        self.model = KernelModel.from_params(p)
        self.memory = Memory.initial(self.model)
        # Subscribe at construction so messages published before our first tick are kept.
        ports = self.ports
        self._state_sub = ports.subscribe(p.joint_states_topic)
        self._cmd_sub = ports.subscribe(p.command_in_topic)
        self._grid_sub = (ports.subscribe(p.voxels_topic)
                          if self.model.world and p.voxels_topic else None)
        # Grasp exclusion (HZ-012): the declaration and world_state's tracks to verify it
        # against, read only by a model that has the exclusion (never without world_voxel).
        self._grasp_sub = (ports.subscribe(p.grasp_topic)
                           if self.model.grasp and p.grasp_topic else None)
        self._objects_sub = (ports.subscribe(p.objects_topic)
                             if self.model.grasp and p.objects_topic else None)
        self._tracks: WorldObjects | None = None
        self.grasp_verified_ticks = 0  # voxel checks that left a granted box out
        self.grasp_events: list[tuple[float, core.GraspEvent]] = []  # (t, event), for reports
        self._tf = ports.tf_listener()
        self._out = ports.publisher(p.command_out_topic)
        self._status = ports.publisher(p.status_topic)
        self._state: JointState | None = None
        self._grid: VoxelGrid | None = None
        self.tick = 0
        self.estop: KernelStatus | None = None
        self.accepted = 0
        self.rejected: dict[str, int] = {}
        self.check_ms_total = 0.0
        self.check_ms_max = 0.0
        self.checks_run = 0

    # The model's parts, for callers that inspect the kernel (tests, benchmarks).
    @property
    def tree(self) -> KinematicTree:
        return self.model.tree

    @property
    def capsules(self) -> CapsuleSet:
        return self.model.capsules

    @property
    def _max_step(self) -> np.ndarray:
        return self.model.max_step

    # -- lifecycle -------------------------------------------------------------------
    def start(self) -> None:
        problems = posture_problems(self.params)
        code = "OR502" if problems else "OR510"
        token = self.ctx.verification
        if not isinstance(token, PlanVerification) or not token.covers(self.ctx.plan_hash):
            problems.append("the runtime did not hand over a plan verification token for "
                            "this plan")
        if problems:
            self._publish(KernelStatus(stamp=0.0, state="refused", kind="",
                                       detail="; ".join(problems)))
            raise KernelRefused("; ".join(problems), code)
        self._publish(KernelStatus(stamp=0.0, state="ok", kind="", detail="started"))

    def reset(self) -> None:
        """Clear the E-stop latch (an explicit operator action); targets restart from the
        measured state."""
        self.memory = self.memory.reset()
        self.estop = None
        stamp = float(self._state.stamp) if self._state is not None else 0.0
        self._publish(KernelStatus(stamp=stamp, state="ok", kind="", detail="reset"))

    # -- the tick --------------------------------------------------------------------
    def step(self, t: float) -> None:
        self.tick += 1
        for msg in self._state_sub.drain():
            self._state = msg
        if self._grid_sub is not None:
            for grid in self._grid_sub.drain():
                self._grid = grid
        declarations: tuple[GraspDeclaration, ...] = ()
        if self._grasp_sub is not None and self._objects_sub is not None:
            # Tracks first: a declaration is verified against the newest world state.
            for objs in self._objects_sub.drain():
                self._tracks = objs
            declarations = tuple(self._grasp_sub.drain())
        commands = tuple(self._cmd_sub.drain())
        started = time.perf_counter()
        grid_from_base = (self._grid_from_base(self._grid, t)
                          if self.model.world and self._grid is not None else None)
        map_from_grid = (self._map_from_grid(self._grid)
                         if self.model.grasp and self._grid is not None else None)
        verdict = decide(self.model, self.memory,
                         Inputs(t, self._state, commands, self._grid, grid_from_base,
                                declarations=declarations, tracks=self._tracks,
                                map_from_grid=map_from_grid))
        self.memory = verdict.memory
        for name in verdict.counts:
            self.rejected[name] = self.rejected.get(name, 0) + 1
        # Grasp events first: the core judges declarations before the tick's command.
        for e in verdict.grasp_events:
            self.grasp_events.append((t, e))
            # The kernel stays ok; the status records when the exclusion was granted or
            # ended and why (so a bag shows it beside the commands).
            self._publish(KernelStatus(stamp=t, state="ok", kind="", detail=e.detail,
                                       step=self.tick, reason=e.reason.value))
        for f in verdict.findings:
            status = KernelStatus(stamp=t, state=f.outcome, kind=f.kind,  # type: ignore[arg-type]
                                  detail=f.detail, links=f.links, cell=f.cell,
                                  min_distance_m=f.min_distance_m, step=self.tick,
                                  reason=f.reason.value, extra=_voxel_terms(f))
            if f.outcome == "estop":
                self.estop = status
            self._publish(status)
        self.grasp_verified_ticks += verdict.exclusion_checks
        if verdict.forward is not None:
            self.accepted += 1
            self._out.publish(with_source(verdict.forward, self.name))
        elapsed = (time.perf_counter() - started) * 1e3
        self.check_ms_total += elapsed
        self.check_ms_max = max(self.check_ms_max, elapsed)
        self.checks_run += 1

    def _grid_from_base(self, grid: VoxelGrid, t: float) -> np.ndarray | None:
        """T_grid_from_base(now), or None when TF cannot answer. A grid in base_frame is
        the base frame AT THE GRID'S STAMP: if the base has moved since, its cells must move
        with the world, not with the robot (0.1 m at 0.5 m/s and a 0.2 s old grid)."""
        p = self.params
        try:
            if grid.frame_id == p.base_frame:
                then_from_map = self._tf.lookup(p.base_frame, p.map_frame, grid.stamp)
                map_from_now = self._tf.lookup(p.map_frame, p.base_frame, t)
                return then_from_map @ map_from_now
            return self._tf.lookup(grid.frame_id, p.base_frame, t)
        except LookupError:
            return None

    def _map_from_grid(self, grid: VoxelGrid) -> np.ndarray | None:
        """T_map_from_grid at the grid's stamp (where the granted box, in map, lies in the
        grid), or None: then the core excludes nothing."""
        try:
            return self._tf.lookup(self.params.map_frame, grid.frame_id, grid.stamp)
        except LookupError:
            return None

    def _publish(self, status: KernelStatus) -> None:
        self._status.publish(status)


def _voxel_terms(f: core.Finding) -> dict[str, float]:
    """A world-voxel finding's margin and half voxel diagonal, for the report's words."""
    terms = {"margin_m": f.margin_m, "voxel_half_diagonal_m": f.voxel_half_diagonal_m}
    return {k: float(v) for k, v in terms.items() if v is not None}
