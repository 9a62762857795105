"""The safety kernel's decision as a pure function.

``decide(model, memory, inputs) -> Verdict``: from the robot model and posture
(``KernelModel``, built once from the kernel's params), what the kernel remembers between
ticks (``Memory``: last accepted targets, the E-stop latch) and one tick's inputs
(``Inputs``: now, the latest joint state, this tick's commands, the latest voxel grid and
the grid's transform from TF) to the verdict: the command to forward (or none), the
findings with their typed ``Reason``, the counters to bump and the next ``Memory``.
Nothing is mutated, nothing is published, no clock or TF is read: the component
(``runtime/components/safety_kernel.py``) is a thin shell that gathers inputs from its
ports, calls ``decide`` and publishes the result. Tests drive ``decide`` directly.

The rules (unchanged from the shell-era kernel; see the component's module doc and
HZ-002): fail-closed rejections (no latch) for missing, stale, non-finite or unknown
inputs and, with world_voxel on, a missing, empty, stale, over-capacity or unplaceable
grid; latched E-stops for envelope (position or speed), self-collision and world voxel
hits, at the commanded and at the measured configuration (the latter every tick).

The grasp exclusion (HZ-012) is part of the decision, not of the shell: a model whose
posture has it (only ever on top of world_voxel) reads the controller's grasp
declarations and world_state's tracks from ``Inputs``, verifies a declaration against
the track it names (``GraspReason``), keeps the granted box in ``Memory`` and, while it
lasts, tests the hand's capsules against the grid without that box's cells (+1 voxel);
every other capsule, and the hand outside the box, stays checked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import StrEnum
from typing import Literal

import numpy as np

from openral_cfg.contracts.messages import (
    GraspDeclaration,
    JointCommand,
    JointState,
    VoxelGrid,
    WorldObjects,
)
from openral_cfg.model.collision import (
    VoxelHit,
    capsule_pair_clearance,
    capsules_vs_grid,
    exclude_object_cells,
    self_collision_pairs,
)
from openral_cfg.model.kinematics import CapsuleSet, KinematicTree
from openral_cfg.safety.params import SafetyKernelParams

MEASURED_SLACK_RAD = 0.01
MEASURED_SLACK_M = 0.002
STATE_MAX_AGE_S = 0.1  # a joint state older than this (5 periods at 50 Hz) is unknown


class Reason(StrEnum):
    """Why a command was not forwarded, or why the kernel stopped."""

    MISSING = "missing"  # no joint state received yet
    STALE = "stale"  # joint state too old (or from the future), or the grid past deadline
    NON_FINITE = "non_finite"  # NaN/inf (or a length mismatch) in a state, command or grid
    UNKNOWN_JOINT = "unknown_joint"  # a state or command names a joint the kernel lacks
    INCOMPLETE = "incomplete_state"  # a state leaves out one of the kernel's joints
    NO_GRID = "no_grid"  # world_voxel on and no grid yet, or an empty one
    OVER_CAPACITY = "over_capacity"  # grid status not ok or over the cell budget
    TF_MISSING = "tf_missing"  # no transform between the grid and the base
    ENVELOPE = "envelope"  # a position limit, commanded or measured
    SPEED = "speed"  # one period's step over the velocity limit
    SELF_COLLISION = "self_collision"
    WORLD_VOXEL = "world_voxel"
    ESTOPPED = "estopped"  # latched: nothing passes until reset
    SUPERSEDED = "superseded"  # a newer command came in the same period


class GraspReason(StrEnum):
    """What the kernel made of a grasp declaration (HZ-012), or why a grant ended."""

    ACCEPTED = "grasp_accepted"  # world_state holds the track, label and box: granted
    WITHDRAWN = "grasp_withdrawn"  # the controller withdrew it (active = false)
    NO_TRACK = "grasp_no_track"  # world_state has no such track
    LABEL_MISMATCH = "grasp_label_mismatch"  # the track carries another label
    TRACK_STALE = "grasp_track_stale"  # the track was not seen within grasp_track_max_age_s
    TRACK_INVALID = "grasp_track_invalid"  # the track's box is not finite or negative
    EXPIRED = "grasp_expired"  # grasp_max_duration_s after it was granted


@dataclass(frozen=True)
class GraspEvent:
    reason: GraspReason
    track_id: int
    detail: str

    @property
    def granted(self) -> bool:
        return self.reason is GraspReason.ACCEPTED


@dataclass(frozen=True, eq=False)
class GraspGrant:
    """A verified declaration: world_state's box of the track (map frame) at the time."""

    track_id: int
    label: str
    lo: np.ndarray
    hi: np.ndarray
    since: float


# The status `kind` and counter names the report and the earlier kernel used.
LEGACY_KIND: dict[Reason, str] = {
    Reason.MISSING: "nan", Reason.STALE: "nan", Reason.NON_FINITE: "nan",
    Reason.UNKNOWN_JOINT: "envelope", Reason.INCOMPLETE: "nan", Reason.NO_GRID: "no_grid",
    Reason.OVER_CAPACITY: "over_capacity", Reason.TF_MISSING: "tf",
    Reason.ENVELOPE: "envelope", Reason.SPEED: "envelope", Reason.SELF_COLLISION: "self",
    Reason.WORLD_VOXEL: "world", Reason.ESTOPPED: "estopped",
    Reason.SUPERSEDED: "superseded",
}


@dataclass(frozen=True)
class Finding:
    outcome: Literal["rejected", "estop"]
    reason: Reason
    detail: str
    links: tuple[str, ...] = ()
    cell: tuple[int, int, int] | None = None
    min_distance_m: float | None = None
    # A world-voxel trip: the margin it was inside and half the grid's voxel diagonal, so
    # a report can say the hit in the kernel's own terms (the hit is a cell whose centre
    # is within margin + half diagonal of the capsule). Reporting only: nothing reads
    # them to decide.
    margin_m: float | None = None
    voxel_half_diagonal_m: float | None = None

    @property
    def kind(self) -> str:
        """The stale-era status kind (nan/envelope/self/world/no_grid/...)."""
        grid_stale = self.reason is Reason.STALE and self.detail.startswith("voxel grid")
        return "stale" if grid_stale else LEGACY_KIND[self.reason]


@dataclass(frozen=True, eq=False)
class KernelModel:
    """Robot model and posture, precomputed once from the kernel's params."""

    params: SafetyKernelParams
    tree: KinematicTree
    capsules: CapsuleSet
    edges: object
    pair_i: np.ndarray
    pair_j: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    slack: np.ndarray
    max_step: np.ndarray
    checks: frozenset[str]
    world: bool
    grasp: bool  # the grasp exclusion: only ever with world (decide_posture, re-checked)
    hand: np.ndarray  # per capsule: a grasp link (all False without the exclusion)
    _cols: dict[tuple[str, ...], np.ndarray | None] = field(default_factory=dict)

    @classmethod
    def from_params(cls, p: SafetyKernelParams) -> KernelModel:
        tree = KinematicTree(p.joints, p.base_frame)
        capsules = CapsuleSet(p.collision_geometry, tree)
        pi, pj = self_collision_pairs(capsules.links, p.allowed_collision_pairs)
        movable = [j for j in p.joints if j.movable]
        vmax = np.array([j.velocity_limit or 0.0 for j in movable])
        checks = frozenset(p.posture.checks)
        world = p.posture.world_voxel_enabled and "world_voxel" in checks
        # No voxel check, no exclusion from it: nothing here can narrow a check that is off.
        grasp = world and p.posture.grasp_exclusion and bool(p.posture.grasp_links)
        hand_links = set(p.posture.grasp_links) if grasp else set()
        return cls(
            params=p, tree=tree, capsules=capsules, edges=tree.edges_to(capsules.links),
            pair_i=pi, pair_j=pj,
            lo=np.array([j.position_limits[0] if j.position_limits else -np.inf
                         for j in movable]),
            hi=np.array([j.position_limits[1] if j.position_limits else np.inf
                         for j in movable]),
            # Servo overshoot a measured position may show past a limit before a breach.
            slack=np.array([MEASURED_SLACK_M if j.joint_type == "prismatic"
                            else MEASURED_SLACK_RAD for j in movable]),
            max_step=vmax * p.posture.max_joint_speed_factor / p.rate_hz,
            checks=checks, world=world, grasp=grasp,
            hand=np.array([link in hand_links for link in capsules.links], dtype=bool),
        )

    @property
    def n(self) -> int:
        return len(self.tree.movable_names)

    @property
    def geometry_on(self) -> bool:
        return "self_collision" in self.checks or self.world

    def columns(self, names: tuple[str, ...]) -> np.ndarray | None:
        """Kernel columns of ``names`` (None if any is unknown); memoised per name tuple
        (a cache, not state: the answer depends on the model only)."""
        cols = self._cols.get(names, False)
        if cols is False:
            idx = [self.tree.column(n) for n in names]
            cols = None if any(i is None for i in idx) else np.array(idx, dtype=np.intp)
            self._cols[names] = cols
        return cols  # type: ignore[return-value]


@dataclass(frozen=True, eq=False)
class Memory:
    """What the kernel carries from one tick to the next."""

    ref: np.ndarray  # last accepted target per joint
    commanded: np.ndarray  # whether ref holds a target (else the measured position counts)
    estop: Finding | None = None  # the latch
    grasp: GraspGrant | None = None  # the verified grasp declaration, if any

    @classmethod
    def initial(cls, model: KernelModel) -> Memory:
        return cls(np.zeros(model.n), np.zeros(model.n, dtype=bool))

    def reset(self) -> Memory:
        """Clear the latch (and any grasp grant); targets restart from the measured
        state."""
        return Memory(self.ref.copy(), np.zeros_like(self.commanded), None)


@dataclass(frozen=True, eq=False)
class Inputs:
    now: float
    state: JointState | None  # the latest received, whatever its age
    commands: tuple[JointCommand, ...] = ()  # received since the last tick, oldest first
    grid: VoxelGrid | None = None  # the latest received (world_voxel only)
    # T_grid_from_base at ``now`` from TF, or None when TF cannot give it.
    grid_from_base: np.ndarray | None = None
    # Grasp exclusion only (ignored by a model without it): this tick's declarations,
    # oldest first, world_state's latest tracks, and T_map_from_grid at the grid's stamp
    # (None when TF cannot give it: then nothing is excluded).
    declarations: tuple[GraspDeclaration, ...] = ()
    tracks: WorldObjects | None = None
    map_from_grid: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class Verdict:
    forward: JointCommand | None  # positions are the kernel's own copy
    findings: tuple[Finding, ...]  # each is published as a status, in order
    counts: tuple[str, ...]  # counter names to bump (legacy kinds, "superseded")
    memory: Memory
    grasp_events: tuple[GraspEvent, ...] = ()  # declarations judged, grants ended
    exclusion_checks: int = 0  # voxel checks this tick that left the granted box out

    @property
    def estop(self) -> Finding | None:
        return self.memory.estop


def decide(model: KernelModel, memory: Memory, inputs: Inputs) -> Verdict:
    """The kernel's decision for one tick (pure: neither argument is modified)."""
    return _Decision(model, memory, inputs).run()


class _Decision:
    """One call of ``decide``: works on copies and collects the verdict."""

    def __init__(self, model: KernelModel, memory: Memory, inputs: Inputs) -> None:
        self.m = model
        self.x = inputs
        self.t = float(inputs.now)
        self.ref = memory.ref.copy()
        self.commanded = memory.commanded.copy()
        self.estop = memory.estop
        self.grant = memory.grasp
        self.grasp_events: list[GraspEvent] = []
        self.exclusion_checks = 0
        self.box: tuple[np.ndarray, np.ndarray] | None = None
        self.q_now = np.zeros(model.n)
        self.batch = np.zeros((2, model.n))  # row 0 measured, row 1 commanded
        self.findings: list[Finding] = []
        self.counts: list[str] = []
        self.forward: JointCommand | None = None
        self.measured_pending = False

    def run(self) -> Verdict:
        m = self.m
        if m.grasp:
            self._judge_declarations()
            self.box = self._exclusion_box()
        state_problem = self._load_state()
        state_ok = state_problem is None
        if state_ok and self.estop is None and "envelope" in m.checks:
            self._measured_within_limits()
        # The measured configuration is checked once per tick: batched with the command's
        # target when one reaches the geometry checks, alone otherwise.
        self.measured_pending = self.estop is None and state_ok and m.geometry_on
        # Only the newest command of a tick is a candidate: the simulator applies the
        # newest target anyway, and forwarding at most one per period is what makes the
        # per-period step bound a speed bound.
        commands = self.x.commands
        self.counts += ["superseded"] * max(len(commands) - 1, 0)
        for cmd in commands[-1:]:
            self._handle(cmd, state_problem)
        if self.measured_pending and self.estop is None:
            self.batch[0] = self.q_now
            self._check_geometry(self.batch[:1], ("measured",))
        return Verdict(forward=self.forward, findings=tuple(self.findings),
                       counts=tuple(self.counts),
                       memory=Memory(self.ref, self.commanded, self.estop, self.grant),
                       grasp_events=tuple(self.grasp_events),
                       exclusion_checks=self.exclusion_checks)

    # -- grasp exclusion (HZ-012) ------------------------------------------------------
    def _judge_declarations(self) -> None:
        """Each declaration replaces the grant: a withdrawal or one that fails
        verification leaves none. The box is world_state's, never the controller's."""
        for decl in self.x.declarations:
            self.grant = None
            if not decl.active:
                self.grasp_events.append(GraspEvent(GraspReason.WITHDRAWN, decl.track_id,
                                                    "the controller withdrew its grasp"))
                continue
            box, reason, detail = self._track_box(decl.track_id, decl.label)
            if box is not None:
                self.grant = GraspGrant(decl.track_id, decl.label, box[0], box[1], self.t)
            self.grasp_events.append(GraspEvent(reason, decl.track_id, detail))

    def _track_box(self, track_id: int, label: str
                   ) -> tuple[tuple[np.ndarray, np.ndarray] | None, GraspReason, str]:
        """(lo, hi) in map of world_state's track, if it holds that track with that label,
        seen within grasp_track_max_age_s and with a finite box; else why not."""
        p = self.m.params
        tracks = self.x.tracks.objects if self.x.tracks is not None else ()
        obj = next((o for o in tracks if o.track_id == track_id), None)
        if obj is None:
            return None, GraspReason.NO_TRACK, f"world_state has no track {track_id}"
        if obj.label != label:
            return None, GraspReason.LABEL_MISMATCH, \
                f"track {track_id} is a {obj.label!r}, not a {label!r}"
        age = self.t - obj.last_seen
        if not 0.0 <= age <= p.grasp_track_max_age_s:
            return None, GraspReason.TRACK_STALE, \
                f"track {track_id} last seen {age:.3f} s ago (max {p.grasp_track_max_age_s} s)"
        c, e = np.asarray(obj.xyz, dtype=float), np.asarray(obj.extent, dtype=float)
        if not (c.shape == e.shape == (3,) and np.all(np.isfinite(c))
                and np.all(np.isfinite(e)) and np.all(e >= 0)):
            return None, GraspReason.TRACK_INVALID, f"track {track_id} has no finite box"
        return (c - e / 2, c + e / 2), GraspReason.ACCEPTED, \
            f"grasp of track {track_id} ({label}) granted"

    def _exclusion_box(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(centre, extent) in map left out of the hand's voxel check this tick, or None.
        The box verified at declaration, joined (bounding box of the two) with the track's
        current box while world_state still sees it fresh (what was allowed stays
        allowed), raised at the top by grasp_lift_allowance_m (the space the object is
        lifted into: a held object hides from the detector). At most
        grasp_max_duration_s after it was granted."""
        g = self.grant
        if g is None:
            return None
        p = self.m.params
        if not self.t - g.since <= p.grasp_max_duration_s:
            self.grant = None
            self.grasp_events.append(GraspEvent(
                GraspReason.EXPIRED, g.track_id,
                f"grasp of track {g.track_id} expired after {p.grasp_max_duration_s} s"))
            return None
        lo, hi = g.lo.copy(), g.hi.copy()
        fresh, _, _ = self._track_box(g.track_id, g.label)
        if fresh is not None:
            lo, hi = np.minimum(lo, fresh[0]), np.maximum(hi, fresh[1])
        hi[2] += p.posture.grasp_lift_allowance_m
        return (lo + hi) / 2, hi - lo

    # -- inputs ------------------------------------------------------------------------
    def _load_state(self) -> tuple[Reason, str] | None:
        """Load the latest joint state into ``q_now``; the reason it is unusable (none
        yet, older than STATE_MAX_AGE_S or from the future, unknown joints, a joint left
        out, NaN) or None.
        A simulator or driver that stopped publishing must not freeze the kernel's view."""
        s = self.x.state
        if s is None:
            return Reason.MISSING, "no joint state received yet"
        if not 0.0 <= self.t - s.stamp <= STATE_MAX_AGE_S:
            return Reason.STALE, f"joint state stamp {s.stamp:.3f} is not within " \
                f"{STATE_MAX_AGE_S} s before now ({self.t:.3f})"
        cols = self.m.columns(tuple(s.names))
        if cols is None:
            return Reason.UNKNOWN_JOINT, "joint state names a joint the kernel does not know"
        # Every joint, the base's too: one left out has no measured position, and reading
        # it as 0.0 would check the arm where it is not, and bound a base command's step
        # from a made-up origin.
        named = np.zeros(self.m.n, dtype=bool)
        named[cols] = True
        if not named.all():
            which = ", ".join(self.m.tree.movable_names[i] for i in np.flatnonzero(~named))
            return Reason.INCOMPLETE, f"joint state leaves out {which}"
        # Velocities are not used, but a NaN among them is a broken driver all the same.
        if (s.positions.shape != (len(s.names),) or not np.all(np.isfinite(s.positions))
                or np.shape(s.velocities) != (len(s.names),)
                or not np.all(np.isfinite(s.velocities))):
            return Reason.NON_FINITE, "joint state has a NaN/inf or a length mismatch"
        self.q_now[cols] = s.positions  # every column: the state names every joint
        return None

    def _handle(self, cmd: JointCommand, state_problem: tuple[Reason, str] | None) -> None:
        m = self.m
        if self.estop is not None:
            self.counts.append("estopped")  # latched: nothing passes until reset
            return
        if state_problem is not None:
            reason, why = state_problem
            self._reject(reason, f"no usable joint state (none yet, older than "
                         f"{STATE_MAX_AGE_S} s, NaN, unknown or missing joints): the "
                         f"configuration is unknown ({why})")
            return
        names = tuple(cmd.names)
        cols = m.columns(names) if names else None
        if cols is None:
            unknown = sorted(set(names) - set(m.tree.movable_names))
            self._reject(Reason.UNKNOWN_JOINT, f"command names no joint, or one the kernel "
                         f"does not know: {unknown}")
            return
        pos = np.asarray(cmd.positions, dtype=float)
        if (pos.shape != (len(names),) or not np.all(np.isfinite(pos))
                or not math.isfinite(cmd.stamp)):
            self._reject(Reason.NON_FINITE,
                         "command has a NaN/inf or a length that mismatches its names")
            return
        if m.world and not self._grid_usable():
            return
        if "envelope" in m.checks and not self._envelope_ok(cols, pos, names):
            self.counts.append("envelope")
            return
        # One period's motion is bounded by the envelope, so the target is tested as a
        # configuration, not as a swept volume.
        if self.measured_pending:
            q, which = self.batch, ("measured", "commanded")
            q[0] = self.q_now
            self.measured_pending = False
        else:
            q, which = self.batch[1:], ("commanded",)
        # Joints this command leaves out keep chasing their last accepted targets, so that
        # is where they are checked, not where they happen to be measured now.
        q[-1] = np.where(self.commanded, self.ref, self.q_now)
        q[-1, cols] = pos
        if not self._check_geometry(q, which):
            assert self.estop is not None
            self.counts.append(self.estop.kind)
            return
        self.ref[cols] = pos
        self.commanded[cols] = True
        # The kernel's own copy: a publisher mutating its array after publishing must not
        # change what the simulator applies.
        self.forward = JointCommand(stamp=cmd.stamp, names=names, positions=pos.copy(),
                                    source="")  # the shell names itself

    # -- checks ------------------------------------------------------------------------
    def _envelope_ok(self, cols: np.ndarray, pos: np.ndarray, names: tuple[str, ...]) -> bool:
        m = self.m
        lo, hi = m.lo[cols], m.hi[cols]
        bad = (pos < lo) | (pos > hi)
        if bad.any():
            i = int(np.argmax(bad))
            self._trip(Reason.ENVELOPE, (names[i],),
                       f"{names[i]}={pos[i]:.4f} outside [{lo[i]:.4f}, {hi[i]:.4f}]")
            return False
        ref = np.where(self.commanded[cols], self.ref[cols], self.q_now[cols])
        excess = np.abs(pos - ref) - m.max_step[cols]
        i = int(np.argmax(excess))
        if excess[i] > 1e-9:
            rate = m.params.rate_hz
            speed = abs(pos[i] - ref[i]) * rate
            limit = m.max_step[cols][i] * rate
            self._trip(Reason.SPEED, (names[i],),
                       f"{names[i]} would move at {speed:.3f}/s > {limit:.3f}/s")
            return False
        return True

    def _measured_within_limits(self) -> None:
        """A measured joint beyond its limit (by more than servo overshoot) means the robot
        already left its envelope, whatever was commanded: E-stop."""
        m, q = self.m, self.q_now
        over = (q < m.lo - m.slack) | (q > m.hi + m.slack)
        if over.any():
            i = int(np.argmax(over))
            name = m.tree.movable_names[i]
            self._trip(Reason.ENVELOPE, (name,), f"measured {name}={q[i]:.4f} outside "
                       f"[{m.lo[i]:.4f}, {m.hi[i]:.4f}]")

    def _check_geometry(self, q: np.ndarray, which: tuple[str, ...]) -> bool:
        """Self and world checks at each row of ``q`` (labelled by ``which``), in row
        order; trips on the first hit."""
        m = self.m
        if not m.geometry_on or len(m.capsules) == 0:
            return True
        poses = m.tree.link_poses(q, m.edges)
        start, end = m.capsules.segments(poses)
        clearance = None
        if "self_collision" in m.checks and m.pair_i.size:
            clearance = capsule_pair_clearance(start, end, m.capsules.radius,
                                               m.pair_i, m.pair_j)
        for row, label in enumerate(which):
            if clearance is not None:
                p = int(np.argmin(clearance[row]))
                if clearance[row, p] < 0.0:
                    links = (m.capsules.links[m.pair_i[p]], m.capsules.links[m.pair_j[p]])
                    self._trip(Reason.SELF_COLLISION, links, f"{links[0]} and {links[1]} "
                               f"overlap at the {label} configuration",
                               float(clearance[row, p]))
                    return False
            if (m.world and self.x.grid is not None
                    and not self._world_ok(start[row], end[row], label)):
                return False
        return True

    def _world_ok(self, start: np.ndarray, end: np.ndarray, which: str) -> bool:
        """Capsules (G, 3 endpoints in base_frame) against the latest grid. A grid that is
        unusable is never trusted as "clear": commands are rejected by _grid_usable, and
        the measured-state monitor simply has nothing to test against (a stale grid is
        still used, since stopping on old evidence errs on the safe side)."""
        grid = self.x.grid
        assert grid is not None
        if not self._grid_sound(grid):
            return True
        t_grid = self.x.grid_from_base
        if t_grid is None or not _finite_transform(t_grid):
            return True  # nothing to place the grid with (NaN would read as clear)
        start = start @ t_grid[:3, :3].T + t_grid[:3, 3]
        end = end @ t_grid[:3, :3].T + t_grid[:3, 3]
        margin = self.m.params.posture.world_voxel_margin_m
        if self.box is not None and self.x.map_from_grid is not None:
            hit = self._split_check(start, end, grid, margin, self.box, self.x.map_from_grid)
        else:  # no grant, or the box cannot be placed in the grid: exclude nothing
            hit = capsules_vs_grid(start, end, self.m.capsules.radius, grid.occupancy,
                                   grid.origin, grid.resolution, margin)
        if hit is None:
            return True
        link = self.m.capsules.links[hit.capsule]
        self._trip(Reason.WORLD_VOXEL, (link,), f"{link} within {margin} m of occupied cell "
                   f"{hit.cell} at the {which} configuration", hit.clearance_m, cell=hit.cell,
                   margin=margin, half_diagonal=0.5 * math.sqrt(3.0) * grid.resolution)
        return False

    def _split_check(self, start: np.ndarray, end: np.ndarray, grid: VoxelGrid,
                     margin: float, box: tuple[np.ndarray, np.ndarray],
                     map_from_grid: np.ndarray) -> VoxelHit | None:
        """Every non-hand capsule against the full grid; the hand's capsules against the
        grid without the granted box's cells (+1 voxel). The worse hit, with capsule
        indices of the full set."""
        self.exclusion_checks += 1
        radius, hand = self.m.capsules.radius, self.m.hand
        hits = []
        body_idx, hand_idx = np.flatnonzero(~hand), np.flatnonzero(hand)
        if body_idx.size:
            h = capsules_vs_grid(start[body_idx], end[body_idx], radius[body_idx],
                                 grid.occupancy, grid.origin, grid.resolution, margin)
            if h is not None:
                hits.append(VoxelHit(int(body_idx[h.capsule]), h.cell, h.clearance_m))
        if hand_idx.size:
            masked = exclude_object_cells(grid.occupancy, np.asarray(grid.origin, float),
                                          grid.resolution, map_from_grid, box[0], box[1])
            h = capsules_vs_grid(start[hand_idx], end[hand_idx], radius[hand_idx], masked,
                                 grid.origin, grid.resolution, margin)
            if h is not None:
                hits.append(VoxelHit(int(hand_idx[h.capsule]), h.cell, h.clearance_m))
        return min(hits, key=lambda h: h.clearance_m) if hits else None

    def _grid_usable(self) -> bool:
        grid = self.x.grid
        posture = self.m.params.posture
        if grid is None or grid.status == "empty":
            self._reject(Reason.NO_GRID, "no voxel grid received yet" if grid is None
                         else f"voxel grid is empty: {grid.detail}")
            return False
        if grid.status != "ok" or grid.occupancy.size > posture.world_voxel_max_cells:
            self._reject(Reason.OVER_CAPACITY, f"voxel grid unusable ({grid.status}, "
                         f"{grid.occupancy.size} cells): {grid.detail}")
            return False
        age = self.t - grid.stamp
        # NaN and infinite stamps fail too; so does one from the future beyond a period
        # (the clock's granularity across processes): it would never go stale.
        if not -1.0 / self.m.params.rate_hz <= age <= posture.world_voxel_deadline_s:
            self._reject(Reason.STALE, f"voxel grid is {age:.3f} s old "
                         f"(deadline {posture.world_voxel_deadline_s} s)")
            return False
        if not self._grid_sound(grid):
            self._reject(Reason.NON_FINITE,
                         "voxel grid geometry is not finite or inconsistent")
            return False
        if self.x.grid_from_base is None:
            self._reject(Reason.TF_MISSING,
                         f"no transform {self.m.params.base_frame} -> {grid.frame_id}")
            return False
        if not _finite_transform(self.x.grid_from_base):
            self._reject(Reason.NON_FINITE, f"transform {self.m.params.base_frame} -> "
                         f"{grid.frame_id} is not finite")
            return False
        return True

    def _grid_sound(self, grid: VoxelGrid) -> bool:
        """Status ok, within the cell budget, finite and self-consistent geometry."""
        return (grid.status == "ok"
                and grid.occupancy.size <= self.m.params.posture.world_voxel_max_cells
                and grid.occupancy.ndim == 3 and grid.occupancy.shape == tuple(grid.size)
                and np.asarray(grid.origin).shape == (3,)
                and bool(np.all(np.isfinite(grid.origin)))
                and math.isfinite(grid.resolution) and grid.resolution > 0)

    # -- outcomes ----------------------------------------------------------------------
    def _reject(self, reason: Reason, detail: str) -> None:
        finding = Finding("rejected", reason, detail)
        self.counts.append(finding.kind)
        self.findings.append(finding)

    def _trip(self, reason: Reason, links: tuple[str, ...], detail: str,
              min_distance: float | None = None,
              cell: tuple[int, int, int] | None = None, margin: float | None = None,
              half_diagonal: float | None = None) -> None:
        self.estop = Finding("estop", reason, detail, links=links, cell=cell,
                             min_distance_m=min_distance, margin_m=margin,
                             voxel_half_diagonal_m=half_diagonal)
        self.findings.append(self.estop)


def _finite_transform(t: np.ndarray) -> bool:
    return np.shape(t) == (4, 4) and bool(np.all(np.isfinite(t)))


def with_source(cmd: JointCommand, source: str) -> JointCommand:
    return replace(cmd, source=source)
