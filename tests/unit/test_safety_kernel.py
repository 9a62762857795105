"""The safety kernel's decisions: forward, fail-closed rejections, latched E-stops."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest
from tf_script import BusTf

from openral_cfg.compiler.plan import ComponentNode, RuntimePlan
from openral_cfg.components.safety_kernel import SafetyKernel
from openral_cfg.compose import compile_robot
from openral_cfg.contracts.messages import (
    JointCommand,
    JointState,
    KernelStatus,
    TransformStamped,
    VoxelGrid,
)
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.geometry import make_transform
from openral_cfg.model.collision import capsule_pair_clearance, self_collision_pairs
from openral_cfg.model.kinematics import CapsuleSet, KinematicTree
from openral_cfg.runtime.bus import Bus
from openral_cfg.runtime.component import RuntimeContext
from openral_cfg.safety.decide import Inputs, KernelModel, Memory, Reason, decide
from openral_cfg.safety.params import SafetyKernelParams
from openral_cfg.safety.verification import KernelRefused, PlanVerification
from openral_cfg.trust import verify_for_run

ROBOTS = Path(__file__).resolve().parents[2] / "robots"
HOME = {"panda_joint2": -0.785, "panda_joint4": -2.356, "panda_joint6": 1.571,
        "panda_joint7": 0.785, "panda_finger_joint1": 0.04, "panda_finger_joint2": 0.04}
RES = 0.05
ORIGIN = np.array([-0.4, -1.0, -0.1])
SHAPE = (40, 40, 48)


@functools.cache
def _plan(enable_octomap: bool) -> RuntimePlan:
    compiled = compile_robot("panda_mobile", ROBOTS, LaunchOptions(enable_octomap=enable_octomap))
    assert compiled.plan is not None, compiled.diagnostics
    return compiled.plan


@pytest.fixture(scope="module")
def world_node() -> ComponentNode:
    node = _plan(True).component("safety_kernel")
    assert node is not None
    return node


@pytest.fixture(scope="module")
def baseline_node() -> ComponentNode:
    node = _plan(False).component("safety_kernel")
    assert node is not None
    return node


def _token(plan: RuntimePlan) -> PlanVerification:
    token = verify_for_run(plan, ROBOTS)
    assert isinstance(token, PlanVerification), token
    return token


class Rig:
    """A kernel on its own bus, fed by hand."""

    def __init__(self, node: ComponentNode, base_tf: bool = True) -> None:
        self.bus = Bus()
        self.tf = BusTf(self.bus)  # the kernel reads TF from /tf and /tf_static only
        if base_tf:  # a base that stays at the map origin (grids in base_link need TF)
            self.tf.set_transform(TransformStamped(0.0, "map", "base_link", np.eye(4)),
                                  static=True)
        plan = next(p for p in (_plan(True), _plan(False))
                    if p.component("safety_kernel") == node)
        ctx = RuntimeContext(bus=self.bus, seed=0, robots_dir=ROBOTS, scenes_dir=ROBOTS,
                             plan_hash=plan.plan_hash, verification=_token(plan))
        self.kernel = SafetyKernel(node, ctx)
        self.p: SafetyKernelParams = self.kernel.params
        self.names = self.kernel.tree.movable_names
        self.out = self.bus.subscribe(self.p.command_out_topic, "test")
        self.status = self.bus.subscribe(self.p.status_topic, "test")
        self.kernel.start()
        self.status.drain()

    def q(self, **overrides: float) -> np.ndarray:
        values = {**HOME, **overrides}
        return np.array([values.get(n, 0.0) for n in self.names])

    def state(self, t: float, q: np.ndarray) -> None:
        self.bus.publish(self.p.joint_states_topic,
                         JointState(t, self.names, q, np.zeros_like(q)))

    def grid(self, t: float, occ: np.ndarray | None = None, **kw: object) -> None:
        occ = np.zeros(SHAPE, np.uint8) if occ is None else occ
        fields = {"stamp": t, "frame_id": "base_link", "origin": ORIGIN, "resolution": RES,
                  "size": occ.shape, "occupancy": occ, **kw}
        self.bus.publish("/openral/world_voxels", VoxelGrid(**fields))  # type: ignore[arg-type]

    def command(self, t: float, q: np.ndarray) -> JointCommand:
        cmd = JointCommand(t, self.names, q, "test")
        self.bus.publish(self.p.command_in_topic, cmd)
        return cmd

    def tick(self, t: float) -> tuple[list[JointCommand], list[KernelStatus]]:
        self.kernel.step(t)
        return self.out.drain(), self.status.drain()


def test_clear_command_is_forwarded_as_the_kernels_own_copy(world_node: ComponentNode) -> None:
    rig = Rig(world_node)
    rig.state(0.0, rig.q())
    rig.grid(0.0)
    cmd = rig.command(0.0, rig.q())
    out, status = rig.tick(0.0)
    assert status == [] and len(out) == 1
    sent = out[0]
    assert sent.names == cmd.names and sent.stamp == cmd.stamp and sent.source == "safety_kernel"
    np.testing.assert_array_equal(sent.positions, cmd.positions)
    cmd.positions[0] += 1.0  # the publisher mutates its array afterwards ...
    assert sent.positions[0] != cmd.positions[0]  # ... and what was forwarded does not move


def test_one_command_per_period_bounds_speed_however_fast_commands_come(
        world_node: ComponentNode) -> None:
    """Twenty commands in one kernel period, each a full legal step further: only the
    newest is a candidate, so the target cannot run twenty steps ahead."""
    rig = Rig(world_node)
    q = rig.q()
    rig.state(0.0, q)
    rig.grid(0.0)
    step = rig.kernel._max_step[0] * 0.9
    for k in range(1, 21):
        target = q.copy()
        target[0] += k * step
        rig.command(0.0, target)
    out, status = rig.tick(0.0)
    assert out == []  # the newest is twenty steps away: over the speed limit
    assert status and status[-1].kind == "envelope"
    assert rig.kernel.rejected["superseded"] == 19


def test_left_out_joints_are_checked_at_their_held_targets(
        baseline_node: ComponentNode) -> None:
    """The arm was walked, one joint per command, towards a fold: joint4's held target is
    -3.0 while the measured arm still lags at home. A command naming only joint6 must be
    checked with joint4 at -3.0 (where the servo is taking it), not at its measured value.
    Driven through the kernel core's public API (the memory is an input there)."""
    model = KernelModel.from_params(baseline_node.typed(SafetyKernelParams))
    names = model.tree.movable_names
    home = np.array([HOME.get(n, 0.0) for n in names])
    j4, j6 = model.tree.column("panda_joint4"), model.tree.column("panda_joint6")
    ref = home.copy()
    ref[j4], ref[j6] = -3.0, 0.61
    memory = Memory(ref=ref, commanded=np.ones(len(names), dtype=bool))
    only_j6 = JointCommand(stamp=0.0, names=("panda_joint6",), positions=np.array([0.6]),
                           source="t")
    state = JointState(0.0, names, home, np.zeros_like(home))
    verdict = decide(model, memory, Inputs(0.0, state, (only_j6,)))
    assert verdict.forward is None and verdict.estop is not None
    assert verdict.estop.reason is Reason.SELF_COLLISION and verdict.estop.kind == "self"
    # The same command with joint4 held at home passes: the held target decided it.
    calm_ref = home.copy()
    calm_ref[j6] = 0.61
    calm = Memory(ref=calm_ref, commanded=np.ones(len(names), dtype=bool))
    assert decide(model, calm, Inputs(0.0, state, (only_j6,))).forward is not None


def test_empty_or_future_inputs_are_rejected(world_node: ComponentNode) -> None:
    rig = Rig(world_node)
    rig.state(0.5, rig.q())  # stamped in the future of the kernel's clock
    rig.grid(0.0)
    rig.command(0.0, rig.q())
    out, status = rig.tick(0.0)
    assert out == [] and status[-1].kind == "nan"
    rig.state(0.0, rig.q())
    empty = JointCommand(stamp=0.0, names=(), positions=np.zeros(0), source="t")
    rig.kernel.ctx.bus.publish(rig.kernel.params.command_in_topic, empty)
    out, status = rig.tick(0.0)
    assert out == [] and status[-1].kind == "envelope" and rig.kernel.estop is None


@pytest.mark.parametrize(
    ("setup", "kind"),
    [
        ("no_state", "nan"),
        ("nan_state", "nan"),
        ("stale_state", "nan"),
        ("nan_command", "nan"),
        ("no_grid", "no_grid"),
        ("empty_grid", "no_grid"),
        ("stale_grid", "stale"),
        ("over_capacity", "over_capacity"),
        ("too_many_cells", "over_capacity"),
        ("missing_tf", "tf"),
    ],
)
def test_fail_closed_rejects_without_latching(world_node, setup: str, kind: str) -> None:
    rig = Rig(world_node)
    t = 2.0
    q = rig.q()
    if setup == "stale_state":
        rig.state(t - 0.5, q.copy())  # the simulator stopped publishing
    elif setup != "no_state":
        rig.state(t, q.copy() if setup != "nan_state" else np.full_like(q, np.nan))
    if setup == "stale_grid":
        rig.grid(t - 1.5)
    elif setup == "over_capacity":
        rig.grid(t, status="over_capacity", detail="300000 cells")
    elif setup == "empty_grid":
        rig.grid(t, status="empty")
    elif setup == "too_many_cells":
        big = np.zeros((65, 64, 64), np.uint8)
        rig.grid(t, big)
    elif setup == "missing_tf":
        rig.grid(t, frame_id="elsewhere")  # a frame TF has never heard of
    elif setup != "no_grid":
        rig.grid(t)
    cmd_q = q.copy()
    if setup == "nan_command":
        cmd_q[3] = np.nan
    rig.command(t, cmd_q)
    out, status = rig.tick(t)
    assert out == []
    assert [(s.state, s.kind) for s in status] == [("rejected", kind)]
    assert rig.kernel.estop is None  # not latched: a fixed input gets through again
    rig.state(t, q)
    rig.grid(t)
    rig.command(t, q)
    out, _ = rig.tick(t)
    assert len(out) == 1


def test_grid_in_another_frame_uses_tf(world_node: ComponentNode) -> None:
    rig = Rig(world_node, base_tf=False)
    # map -> base_link: the base is 3 m along x in map; the grid is in map.
    rig.tf.set_transform(TransformStamped(0.0, "map", "base_link",
                                          make_transform(None, (3.0, 0.0, 0.0))), static=True)
    occ = np.zeros(SHAPE, np.uint8)
    rig.state(0.0, rig.q())
    rig.grid(0.0, occ, frame_id="map")
    rig.command(0.0, rig.q())
    out, _ = rig.tick(0.0)
    assert len(out) == 1
    # The same cells that are clear in map frame (base 3 m away) would hit in base_link.
    start, _ = rig.kernel.capsules.segments(rig.kernel.tree.link_poses(rig.q()))
    cell = np.floor((start[0, 0] + (3.0, 0, 0) - ORIGIN) / RES).astype(int)
    occ2 = np.zeros((80, 40, 48), np.uint8)
    occ2[tuple(cell)] = 1
    rig.grid(0.02, occ2, frame_id="map")
    rig.state(0.02, rig.q())
    rig.tick(0.02)
    assert rig.kernel.estop is not None and rig.kernel.estop.kind == "world"


def test_base_frame_grid_follows_the_world_when_the_base_moves(
        world_node: ComponentNode) -> None:
    """A base_link grid describes the base as it was at the grid's stamp (0.6 s, base at
    x = 0). By t = 1.0 the base has driven 0.5 m forward, onto an obstacle the grid shows
    0.5 m ahead of link7: the kernel must see it where it now is, at the capsule."""
    rig = Rig(world_node, base_tf=False)
    for t, x in ((0.0, 0.0), (0.6, 0.0), (1.0, 0.5)):
        rig.tf.set_transform(TransformStamped(t, "map", "base_link",
                                              make_transform(None, (x, 0.0, 0.0))))
    start, _ = rig.kernel.capsules.segments(rig.kernel.tree.link_poses(rig.q()))
    occ = np.zeros(SHAPE, np.uint8)
    cell = np.floor((start[0, 6] + (0.5, 0.0, 0.0) - ORIGIN) / RES).astype(int)
    occ[tuple(cell)] = 1  # 0.5 m ahead of link7 in the base frame at the grid's stamp
    rig.grid(0.6, occ)  # 0.4 s old at t = 1.0: within the 1 s deadline
    rig.state(1.0, rig.q())
    rig.command(1.0, rig.q())
    out, _ = rig.tick(1.0)
    assert out == [] and rig.kernel.estop is not None and rig.kernel.estop.kind == "world"


def test_envelope_position_limit_latches_until_reset(world_node: ComponentNode) -> None:
    """The position limit alone: joint4 measured 10 mm inside its upper limit (-0.0698),
    commanded 5 mm past it, a 15 mm step, within one period's speed bound (21.75 mm).
    The same step to the limit itself passes, so nothing but the limit can trip here."""
    rig = Rig(world_node)
    near = rig.q(panda_joint4=-0.0798)
    assert rig.kernel._max_step[rig.names.index("panda_joint4")] > 0.015
    inside = Rig(world_node)
    inside.state(0.0, near)
    inside.grid(0.0)
    inside.command(0.0, rig.q(panda_joint4=-0.0698))
    out, status = inside.tick(0.0)
    assert len(out) == 1 and status == []
    rig.state(0.0, near)
    rig.grid(0.0)
    rig.command(0.0, rig.q(panda_joint4=-0.0648))
    out, status = rig.tick(0.0)
    assert out == []
    assert status[0].state == "estop" and status[0].kind == "envelope"
    assert status[0].reason == Reason.ENVELOPE.value  # a position limit, not speed
    assert status[0].detail == "panda_joint4=-0.0648 outside [-3.0718, -0.0698]"
    assert status[0].links == ("panda_joint4",) and status[0].step == 1
    # Latched: a perfectly good command is refused, silently (the E-stop stays latest).
    rig.state(0.02, rig.q())
    rig.grid(0.02)
    rig.command(0.02, rig.q())
    out, status = rig.tick(0.02)
    assert out == [] and status == []
    assert rig.bus.latest(rig.p.status_topic).state == "estop"
    rig.kernel.reset()
    rig.command(0.04, rig.q())
    out, _ = rig.tick(0.04)
    assert len(out) == 1


def test_envelope_velocity(world_node: ComponentNode) -> None:
    rig = Rig(world_node)
    rig.state(0.0, rig.q())
    rig.grid(0.0)
    dt = 1.0 / rig.p.rate_hz
    vmax = 2.175 * rig.p.posture.max_joint_speed_factor
    # Just under the bound per period passes; each accepted target becomes the reference.
    ok = rig.q(panda_joint1=0.99 * vmax * dt)
    rig.command(0.0, ok)
    out, _ = rig.tick(0.0)
    assert len(out) == 1
    ok2 = rig.q(panda_joint1=1.98 * vmax * dt)
    rig.command(dt, ok2)
    out, _ = rig.tick(dt)
    assert len(out) == 1
    rig.command(2 * dt, rig.q(panda_joint1=3.5 * vmax * dt))  # 1.52 x the bound
    out, status = rig.tick(2 * dt)
    assert out == [] and status[0].kind == "envelope" and "would move" in status[0].detail


def test_unknown_joint_is_rejected(world_node: ComponentNode) -> None:
    rig = Rig(world_node)
    rig.state(0.0, rig.q())
    rig.grid(0.0)
    rig.bus.publish(rig.p.command_in_topic,
                    JointCommand(0.0, ("not_a_joint",), np.zeros(1), "test"))
    out, status = rig.tick(0.0)
    assert out == [] and status[0].state == "rejected" and status[0].kind == "envelope"


def _fold_boundary(rig: Rig) -> float:
    """panda_joint6 value (with joint4 = -3.0) where the arm starts touching itself."""
    tree, caps = rig.kernel.tree, rig.kernel.capsules
    pi, pj = self_collision_pairs(caps.links, rig.p.allowed_collision_pairs)

    def clearance(j6: float) -> float:
        s, e = caps.segments(tree.link_poses(rig.q(panda_joint4=-3.0, panda_joint6=j6)))
        return float(capsule_pair_clearance(s, e, caps.radius, pi, pj).min())

    lo, hi = 0.5, 1.571  # colliding, clear
    assert clearance(lo) < 0 < clearance(hi)
    for _ in range(40):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if clearance(mid) < 0 else (lo, mid)
    return hi


def test_self_collision_commanded(world_node: ComponentNode) -> None:
    rig = Rig(world_node)
    j6 = _fold_boundary(rig)
    near = rig.q(panda_joint4=-3.0, panda_joint6=j6 + 0.005)
    rig.state(0.0, near)
    rig.grid(0.0)
    rig.command(0.0, rig.q(panda_joint4=-3.0, panda_joint6=j6 - 0.005))
    out, status = rig.tick(0.0)
    assert out == []
    assert status[0].kind == "self" and status[0].min_distance_m < 0
    assert "commanded" in status[0].detail and len(status[0].links) == 2


def test_self_collision_measured_without_any_command(baseline_node: ComponentNode) -> None:
    rig = Rig(baseline_node)
    rig.state(0.0, rig.q(panda_joint4=-3.0, panda_joint6=0.5))
    _, status = rig.tick(0.0)
    assert status[0].state == "estop" and status[0].kind == "self"
    assert "measured" in status[0].detail


def test_world_voxel_hit_reports_cell_and_link(world_node: ComponentNode) -> None:
    rig = Rig(world_node)
    q = rig.q()
    _start, end = rig.kernel.capsules.segments(rig.kernel.tree.link_poses(q))
    tip = end[0, rig.kernel.capsules.links.index("panda_link7")]  # link7's capsule end
    cell = tuple(int(c) for c in np.floor((tip - ORIGIN) / RES))
    occ = np.zeros(SHAPE, np.uint8)
    occ[cell] = 1
    rig.state(0.0, q)
    rig.grid(0.0, occ)
    _out, status = rig.tick(0.0)
    assert status[0].state == "estop" and status[0].kind == "world"
    assert status[0].cell == cell and status[0].links == ("panda_link7",)
    assert status[0].min_distance_m < rig.p.posture.world_voxel_margin_m


def test_baseline_kernel_needs_no_grid(baseline_node: ComponentNode) -> None:
    rig = Rig(baseline_node)
    assert rig.p.voxels_topic is None
    rig.state(0.0, rig.q())
    rig.command(0.0, rig.q())
    out, status = rig.tick(0.0)
    assert len(out) == 1 and status == []


def test_posture_below_baseline_refuses_to_start(baseline_node: ComponentNode) -> None:
    params = dict(baseline_node.params)
    params["posture"] = {**params["posture"], "checks": ["envelope"]}
    weak = baseline_node.model_copy(update={"params": params})
    bus = Bus()
    plan = _plan(False)
    ctx = RuntimeContext(bus=bus, seed=0, robots_dir=ROBOTS, scenes_dir=ROBOTS,
                         plan_hash=plan.plan_hash, verification=_token(plan))
    kernel = SafetyKernel(weak, ctx)
    with pytest.raises(KernelRefused, match="self_collision"):
        kernel.start()
    assert bus.latest("/openral/kernel/status").state == "refused"


def test_no_verification_token_refuses_to_start(baseline_node: ComponentNode) -> None:
    """Any hash string used to be enough (the rig passed "0" * 64); now only the token
    verification issues for this very plan starts the kernel."""
    plan = _plan(False)
    for token, plan_hash in ((None, plan.plan_hash), (None, "0" * 64),
                             (_token(_plan(True)), plan.plan_hash)):  # another plan's token
        ctx = RuntimeContext(bus=Bus(), seed=0, robots_dir=ROBOTS, scenes_dir=ROBOTS,
                             plan_hash=plan_hash, verification=token)
        with pytest.raises(KernelRefused, match="verification token") as refused:
            SafetyKernel(baseline_node, ctx).start()
        assert refused.value.code == "OR510"
    with pytest.raises(TypeError, match="issued by plan verification"):
        PlanVerification(plan.plan_hash)  # cannot be made by hand


def _rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll), written out here (not the product's helper)."""
    cr, sr, cp, sp, cy, sy = (np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch),
                              np.cos(yaw), np.sin(yaw))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def test_capsule_set_in_kernel_matches_robot(world_node: ComponentNode) -> None:
    """The kernel's capsules are robot.yaml's, read here as plain YAML: same links in
    order, radii, and end points in each link's frame (+z of the shape's frame, length_m)."""
    import yaml

    p = SafetyKernelParams.model_validate(world_node.params)
    caps = CapsuleSet(p.collision_geometry, KinematicTree(p.joints, p.base_frame))
    raw = yaml.safe_load((ROBOTS / "panda_mobile" / "robot.yaml").read_text())
    geoms = raw["collision_geometry"]
    assert len(caps) == len(geoms) == 12  # nine arm capsules, the hand's, one per finger
    assert caps.links == tuple(g["link_name"] for g in geoms)
    assert caps.links == ("panda_link1", "panda_link2", "panda_link3", "panda_link3",
                          "panda_link4", "panda_link5", "panda_link5", "panda_link6",
                          "panda_link7", "panda_hand", "panda_leftfinger",
                          "panda_rightfinger")
    for i, g in enumerate(geoms):
        shape, origin = g["shape"], g.get("origin_xyz_rpy", [0.0] * 6)
        assert shape["shape"] == "capsule"
        start = np.array(origin[:3], float)
        end = start + _rpy(*origin[3:])[:, 2] * shape["length_m"]
        assert caps.radius[i] == shape["radius_m"], i
        np.testing.assert_allclose(caps.local_a[i], start, atol=1e-12)
        np.testing.assert_allclose(caps.local_b[i], end, atol=1e-12)
    # ... and the kernel's model carries the same set.
    kernel_caps = KernelModel.from_params(p).capsules
    np.testing.assert_array_equal(kernel_caps.radius, caps.radius)
    np.testing.assert_array_equal(kernel_caps.local_a, caps.local_a)
    np.testing.assert_array_equal(kernel_caps.local_b, caps.local_b)


@pytest.mark.parametrize(("stroke", "stopped"), [(0.05, True), (0.0, False)])
def test_a_finger_capsule_is_where_the_measured_finger_is(world_node: ComponentNode,
                                                          stroke: float, stopped: bool) -> None:
    """One occupied cell 3 cm out and 4 cm below the open left finger's capsule segment,
    and no command at all: with the finger measured open (joint states only) the kernel
    stops on that finger; measured closed, 5 cm further in, the same cell is out of every
    capsule's reach."""
    rig = Rig(world_node)
    open_q = rig.q(panda_finger_joint1=0.05, panda_finger_joint2=0.05)
    poses = rig.kernel.tree.link_poses(open_q)
    hand = poses[0, rig.kernel.tree.link_index["panda_hand"]]
    _start, end = rig.kernel.capsules.segments(poses)
    tip = end[0, rig.kernel.capsules.links.index("panda_leftfinger")]
    cell_centre = tip + 0.03 * hand[:3, 1] + 0.04 * hand[:3, 2]  # out along y, down along z
    idx = (10, 10, 10)
    occ = np.zeros(SHAPE, np.uint8)
    occ[idx] = 1
    q = rig.q(panda_finger_joint1=stroke, panda_finger_joint2=stroke)
    rig.state(0.0, q)
    rig.grid(0.0, occ, origin=cell_centre - (np.array(idx) + 0.5) * RES)
    out, status = rig.tick(0.0)
    assert out == []
    if stopped:
        assert status[0].state == "estop" and status[0].kind == "world"
        assert status[0].links == ("panda_leftfinger",) and status[0].cell == idx
        assert "measured" in status[0].detail
    else:
        assert status == [] and rig.kernel.estop is None


def test_a_measured_joint_past_its_limit_estops_without_a_command(
        baseline_node: ComponentNode) -> None:
    rig = Rig(baseline_node)
    rig.state(0.0, rig.q(panda_joint4=-0.0698 + 0.005))  # within servo slack of the limit
    rig.tick(0.0)
    assert rig.kernel.estop is None
    rig.state(0.02, rig.q(panda_joint4=0.05))  # well past the upper limit -0.0698
    rig.tick(0.02)
    assert rig.kernel.estop is not None and rig.kernel.estop.kind == "envelope"
    assert rig.kernel.estop.links == ("panda_joint4",)
