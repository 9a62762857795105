"""Every number the safety kernel enforces, pinned at its edge (issue 22).

For each number there is an input just inside and one just outside it, and the test
asserts the exact typed ``Reason`` (or that the command is forwarded). The margins are
chosen so that loosening any number by 10 % (or by one voxel, or 1 mm, whichever is
smaller) turns a "just outside" case into a pass and fails the test; most are far tighter.
The numbers are written down here (from robots/panda_mobile/robot.yaml and the Franka
Panda datasheet) rather than read back from the kernel, so a loosened robot file or a
changed derivation in ``KernelModel.from_params`` fails too.

Driven through ``kernel_core.decide`` (pure); the start-up refusals through the shell.
"""

from __future__ import annotations

import functools
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from openral_cfg.compose import compile_robot
from openral_cfg.contracts.messages import (
    DetectedObject,
    GraspDeclaration,
    JointCommand,
    JointState,
    VoxelGrid,
    WorldObjects,
)
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.description.models import SafetySpec
from openral_cfg.safety.decide import (
    MEASURED_SLACK_M,
    MEASURED_SLACK_RAD,
    STATE_MAX_AGE_S,
    GraspReason,
    Inputs,
    KernelModel,
    Memory,
    Reason,
    decide,
)
from openral_cfg.safety.params import SafetyKernelParams
from openral_cfg.safety.posture import (
    GRASP_LIFT_ALLOWANCE_M,
    RUNTIME_FLOOR,
    baseline_violations,
    decide_posture,
    is_baseline,
    posture_problems,
)

ROBOTS = Path(__file__).resolve().parents[2] / "robots"
HOME = {"panda_joint2": -0.785, "panda_joint4": -2.356, "panda_joint6": 1.571,
        "panda_joint7": 0.785, "panda_finger_joint1": 0.04, "panda_finger_joint2": 0.04}

# panda_mobile's joints: (lower, upper, velocity limit), the Franka Panda datasheet's
# values (robot.yaml carries them); None = no position limit (the base's yaw).
JOINTS: dict[str, tuple[float | None, float | None, float]] = {
    "mobilebase0_joint_mobile_forward": (-10.0, 10.0, 1.0),
    "mobilebase0_joint_mobile_side": (-10.0, 10.0, 1.0),
    "mobilebase0_joint_mobile_yaw": (None, None, 1.5),
    "panda_joint1": (-2.8973, 2.8973, 2.175),
    "panda_joint2": (-1.7628, 1.7628, 2.175),
    "panda_joint3": (-2.8973, 2.8973, 2.175),
    "panda_joint4": (-3.0718, -0.0698, 2.175),
    "panda_joint5": (-2.8973, 2.8973, 2.61),
    "panda_joint6": (-0.0175, 3.7525, 2.61),
    "panda_joint7": (-2.8973, 2.8973, 2.61),
    "panda_finger_joint1": (0.0, 0.05, 0.2),
    "panda_finger_joint2": (0.0, 0.05, 0.2),
}
PRISMATIC = {"mobilebase0_joint_mobile_forward", "mobilebase0_joint_mobile_side",
             "panda_finger_joint1", "panda_finger_joint2"}
# robot.yaml's safety block (the floor; the compiled posture carries exactly these).
SPEED_FACTOR, MARGIN_M, DEADLINE_S = 0.5, 0.02, 1.0
RATE_HZ = 50.0
GRANT_MAX_S, TRACK_MAX_AGE_S = 30.0, 2.0  # SafetyKernelParams defaults
LIFT_M = 0.10  # the grasp exclusion's lift allowance (posture.GRASP_LIFT_ALLOWANCE_M)
LIMITS = [(n, side) for n, (lo, hi, _) in JOINTS.items() if lo is not None
          for side in ("lo", "hi")]
EPS = 1e-6  # rad or m past an edge: far below any 10 % / 1 mm loosening


@functools.cache
def _params(world: bool, grab: bool) -> SafetyKernelParams:
    opts = LaunchOptions(enable_octomap=world or grab, enable_object_detector=grab,
                         grab="mug" if grab else None)
    plan = compile_robot("panda_mobile", ROBOTS, opts).plan
    assert plan is not None
    node = plan.component("safety_kernel")
    assert node is not None
    return node.typed(SafetyKernelParams)


def model(world: bool = False, grab: bool = False) -> KernelModel:
    """A fresh model each time (only the compiled params are cached): every test runs
    KernelModel.from_params itself, so mutation testing sees each test exercise it."""
    return KernelModel.from_params(_params(world, grab))


def home(m: KernelModel, **over: float) -> np.ndarray:
    values = {**HOME, **over}
    return np.array([values.get(n, 0.0) for n in m.tree.movable_names])


def col(m: KernelModel, name: str) -> int:
    c = m.tree.column(name)
    assert c is not None
    return c


def js(m: KernelModel, t: float, q: np.ndarray, v: np.ndarray | None = None) -> JointState:
    return JointState(t, m.tree.movable_names, q, np.zeros_like(q) if v is None else v)


def jc(m: KernelModel, t: float, q: np.ndarray) -> JointCommand:
    return JointCommand(t, m.tree.movable_names, q, "test")


def one_cell(t: float, centre: np.ndarray, res: float = 0.05, **kw: object) -> VoxelGrid:
    """A grid of one occupied cell centred at ``centre`` (base frame)."""
    fields = {"stamp": t, "frame_id": "base_link", "origin": np.asarray(centre) - res / 2,
              "resolution": res, "size": (1, 1, 1), "occupancy": np.ones((1, 1, 1), np.uint8),
              **kw}
    return VoxelGrid(**fields)  # type: ignore[arg-type]


def empty_grid(t: float, **kw: object) -> VoxelGrid:
    fields = {"stamp": t, "frame_id": "base_link", "origin": np.array([-0.4, -1.0, -0.1]),
              "resolution": 0.05, "size": (4, 4, 4), "occupancy": np.zeros((4, 4, 4), np.uint8),
              **kw}
    return VoxelGrid(**fields)  # type: ignore[arg-type]


def only(v) -> tuple[str, Reason]:
    (f,) = v.findings
    return f.outcome, f.reason


# -- the numbers themselves -----------------------------------------------------------------

def test_the_compiled_kernel_carries_the_pinned_numbers() -> None:
    for world in (False, True):
        m = model(world)
        assert m.tree.movable_names == tuple(JOINTS)
        lo = [-math.inf if v[0] is None else v[0] for v in JOINTS.values()]
        hi = [math.inf if v[1] is None else v[1] for v in JOINTS.values()]
        np.testing.assert_array_equal(m.lo, lo)
        np.testing.assert_array_equal(m.hi, hi)
        np.testing.assert_allclose(
            m.max_step, [v[2] * SPEED_FACTOR / RATE_HZ for v in JOINTS.values()], rtol=1e-12)
        np.testing.assert_array_equal(
            m.slack, [MEASURED_SLACK_M if n in PRISMATIC else MEASURED_SLACK_RAD for n in JOINTS])
        p = m.params
        assert (p.rate_hz, p.posture.max_joint_speed_factor) == (RATE_HZ, SPEED_FACTOR)
        assert (p.posture.world_voxel_margin_m, p.posture.world_voxel_deadline_s) == (
            MARGIN_M, DEADLINE_S)
        assert (p.grasp_max_duration_s, p.grasp_track_max_age_s) == (GRANT_MAX_S, TRACK_MAX_AGE_S)
        assert m.world is world
    assert (MEASURED_SLACK_RAD, MEASURED_SLACK_M, STATE_MAX_AGE_S) == (0.01, 0.002, 0.1)
    assert GRASP_LIFT_ALLOWANCE_M == LIFT_M
    g = model(grab=True)
    assert g.grasp and g.params.posture.grasp_lift_allowance_m == LIFT_M


# -- position limits, commanded ------------------------------------------------------------

# At joint6's lower limit (-1 deg) the wrist folds the hand back onto the forearm: the hand's
# capsule overlaps link5's by 2.9 cm at home's joint7 (by more at any other joint7), and
# MuJoCo's own hand and link5 geoms touch there too (-2 mm at joint6 = 0). That edge is
# checked with the self check on (exactly that overlap, no envelope finding) and then
# with the envelope alone (the limit itself passes); just past it, the envelope trips first.
FOLDS_ONTO_ITSELF = {("panda_joint6", "lo")}


def _only_the_fold(v) -> bool:
    (f,) = v.findings
    return (f.outcome, f.reason, f.links) == ("estop", Reason.SELF_COLLISION,
                                              ("panda_link5", "panda_hand"))


@pytest.mark.parametrize(("name", "side"), LIMITS)
def test_a_command_at_each_position_limit_passes_and_just_past_it_estops(name: str,
                                                                         side: str) -> None:
    m = model()
    lo, hi, _ = JOINTS[name]
    limit = lo if side == "lo" else hi
    assert limit is not None
    inward = 1.0 if side == "lo" else -1.0
    i = col(m, name)
    measured = home(m)
    measured[i] = limit + inward * 0.001  # within one period's step of the limit
    at = measured.copy()
    at[i] = limit
    v = decide(m, Memory.initial(m), Inputs(0.0, js(m, 0.0, measured), (jc(m, 0.0, at),)))
    if (name, side) in FOLDS_ONTO_ITSELF:
        # The envelope lets the limit through; what stops it is the hand on the forearm.
        assert v.forward is None and _only_the_fold(v)
        v = decide(replace(m, checks=frozenset({"envelope"})), Memory.initial(m),
                   Inputs(0.0, js(m, 0.0, measured), (jc(m, 0.0, at),)))
    assert v.forward is not None and v.findings == ()
    past = measured.copy()
    past[i] = limit - inward * EPS
    v = decide(m, Memory.initial(m), Inputs(0.0, js(m, 0.0, measured), (jc(m, 0.0, past),)))
    assert v.forward is None
    assert only(v) == ("estop", Reason.ENVELOPE) and v.estop is not None
    assert v.estop.links == (name,) and v.estop.kind == "envelope"
    assert v.counts == ("envelope",)


def test_a_joint_without_limits_has_no_position_envelope() -> None:
    m = model()
    i = col(m, "mobilebase0_joint_mobile_yaw")
    q = home(m)
    q[i] = 1e6  # the base has turned many times
    target = q.copy()
    target[i] += 0.5 * m.max_step[i]
    v = decide(m, Memory.initial(m), Inputs(0.0, js(m, 0.0, q), (jc(m, 0.0, target),)))
    assert v.forward is not None and v.findings == ()


# -- the speed bound -----------------------------------------------------------------------

@pytest.mark.parametrize("name", list(JOINTS))
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_one_period_step_just_under_the_speed_bound_passes_just_over_estops(
        name: str, sign: float) -> None:
    m = model()
    i = col(m, name)
    bound = JOINTS[name][2] * SPEED_FACTOR / RATE_HZ  # rad (or m) per period
    q = home(m, panda_finger_joint1=0.025, panda_finger_joint2=0.025)
    ok, fast = q.copy(), q.copy()
    ok[i] += sign * 0.999 * bound
    fast[i] += sign * 1.001 * bound
    v = decide(m, Memory.initial(m), Inputs(0.0, js(m, 0.0, q), (jc(m, 0.0, ok),)))
    assert v.forward is not None and v.findings == ()
    v = decide(m, Memory.initial(m), Inputs(0.0, js(m, 0.0, q), (jc(m, 0.0, fast),)))
    assert v.forward is None and only(v) == ("estop", Reason.SPEED)
    assert v.estop is not None and v.estop.links == (name,) and v.estop.kind == "envelope"
    assert "would move at" in v.estop.detail


def test_the_step_is_measured_from_the_last_accepted_target_not_the_measured_position(
        ) -> None:
    """The servo lags: the measured joint is 0.015 rad behind the last accepted target.
    A step of 0.9 bound from the target passes; the same target measured from the lagging
    position would be 1.6 bound (and a step of 1.1 bound from the target is refused)."""
    m = model()
    i = col(m, "panda_joint1")
    bound = m.max_step[i]
    q = home(m)
    ref = q.copy()
    ref[i] = 0.015
    mem = Memory(ref=ref, commanded=np.ones(m.n, dtype=bool))
    ok, fast = ref.copy(), ref.copy()
    ok[i] += 0.9 * bound
    fast[i] += 1.1 * bound
    v = decide(m, mem, Inputs(0.0, js(m, 0.0, q), (jc(m, 0.0, ok),)))
    assert v.forward is not None
    np.testing.assert_array_equal(v.memory.ref, ok)
    v = decide(m, mem, Inputs(0.0, js(m, 0.0, q), (jc(m, 0.0, fast),)))
    assert only(v) == ("estop", Reason.SPEED)
    # A joint never commanded since start counts from where it is measured.
    fresh = Memory(ref=ref, commanded=np.zeros(m.n, dtype=bool))
    v = decide(m, fresh, Inputs(0.0, js(m, 0.0, q), (jc(m, 0.0, ok),)))
    assert only(v) == ("estop", Reason.SPEED)


def test_a_partial_command_is_bounded_per_named_joint() -> None:
    """A command naming one joint: its step is compared with that joint's own bound."""
    m = model()
    q = home(m)
    for name, frac, ok in (("panda_joint7", 0.999, True), ("panda_joint7", 1.001, False),
                           ("panda_finger_joint1", 0.999, True),
                           ("panda_finger_joint1", 1.001, False)):
        i = col(m, name)
        target = np.array([q[i] - frac * JOINTS[name][2] * SPEED_FACTOR / RATE_HZ])
        c = JointCommand(0.0, (name,), target, "test")
        v = decide(m, Memory.initial(m), Inputs(0.0, js(m, 0.0, q), (c,)))
        assert (v.forward is not None) is ok, (name, frac)
        if not ok:
            assert only(v) == ("estop", Reason.SPEED) and v.estop.links == (name,)


# -- the measured joint's slack ------------------------------------------------------------

@pytest.mark.parametrize(("name", "side"), LIMITS)
def test_a_measured_joint_within_its_slack_is_tolerated_past_it_estops(name: str,
                                                                       side: str) -> None:
    m = model()
    lo, hi, _ = JOINTS[name]
    limit = lo if side == "lo" else hi
    assert limit is not None
    outward = -1.0 if side == "lo" else 1.0
    slack = MEASURED_SLACK_M if name in PRISMATIC else MEASURED_SLACK_RAD
    i = col(m, name)
    q = home(m)
    q[i] = limit + outward * 0.95 * slack
    v = decide(m, Memory.initial(m), Inputs(0.0, js(m, 0.0, q)))
    if (name, side) in FOLDS_ONTO_ITSELF:
        assert _only_the_fold(v)  # tolerated by the envelope; the self check stops it
        v = decide(replace(m, checks=frozenset({"envelope"})), Memory.initial(m),
                   Inputs(0.0, js(m, 0.0, q)))
    assert v.findings == () and v.estop is None
    q[i] = limit + outward * 1.05 * slack
    v = decide(m, Memory.initial(m), Inputs(0.0, js(m, 0.0, q)))
    assert only(v) == ("estop", Reason.ENVELOPE) and v.estop is not None
    assert v.estop.links == (name,) and v.estop.detail.startswith(f"measured {name}=")


def test_the_measured_check_is_off_with_the_envelope_check_off() -> None:
    """Only what the posture lists runs (a model without envelope is never compiled; the
    rule is that checks are read from the posture, not assumed)."""
    m = model()
    noenv = replace(m, checks=frozenset({"self_collision"}))
    q = home(m, panda_joint4=0.5)
    assert decide(noenv, Memory.initial(m), Inputs(0.0, js(m, 0.0, q))).findings == ()
    assert only(decide(m, Memory.initial(m), Inputs(0.0, js(m, 0.0, q)))) == (
        "estop", Reason.ENVELOPE)


# -- the world voxel margin and the cell's half diagonal -----------------------------------

def _beyond(m: KernelModel, q: np.ndarray, link: str, end: bool, d: float) -> np.ndarray:
    """The point ``d`` beyond the capsule's end (or start) along its axis: exactly ``d``
    from its segment."""
    start, stop = m.capsules.segments(m.tree.link_poses(q))
    i = m.capsules.links.index(link)
    a, b = (start[0, i], stop[0, i]) if end else (stop[0, i], start[0, i])
    return b + d * (b - a) / np.linalg.norm(b - a)


@pytest.mark.parametrize("res", [0.02, 0.05, 0.1])
# The hand's end (its box's side, along the fingers' travel): beyond link7's end, the cell
# now sits nearer a finger than link7.
@pytest.mark.parametrize(("link", "end"), [("panda_hand", True), ("panda_link1", False)])
def test_world_voxel_trips_just_inside_margin_plus_half_diagonal(res: float, link: str,
                                                                 end: bool) -> None:
    """A cell counts as touching a capsule when its centre is closer than radius + margin
    + √3/2·res. 0.5 mm inside: E-stop with the cell and the link; 0.5 mm outside: clear.
    (1 mm of loosening of the margin or of the half diagonal fails this; three
    resolutions keep the half diagonal apart from the margin.)"""
    m = model(world=True)
    q = home(m)
    radius = float(m.capsules.radius[m.capsules.links.index(link)])
    reach = radius + MARGIN_M + math.sqrt(3) / 2 * res
    for delta, hit in ((-0.0005, True), (0.0005, False)):
        centre = _beyond(m, q, link, end, reach + delta)
        v = decide(m, Memory.initial(m), Inputs(0.0, js(m, 0.0, q), (jc(m, 0.0, q),),
                                                one_cell(0.0, centre, res), np.eye(4)))
        if not hit:
            assert v.forward is not None and v.findings == (), (delta, v.findings)
            continue
        assert v.forward is None and only(v) == ("estop", Reason.WORLD_VOXEL)
        f = v.estop
        assert f is not None and f.links == (link,) and f.cell == (0, 0, 0)
        assert f.kind == "world" and "measured" in f.detail
        assert f.min_distance_m == pytest.approx(MARGIN_M + delta, abs=1e-9)
        # The numbers the E-stop sentence prints (issue 21): the check's own margin and half
        # a voxel diagonal at this grid's resolution, exactly.
        assert f.margin_m == MARGIN_M
        assert f.voxel_half_diagonal_m == pytest.approx(math.sqrt(3) / 2 * res, abs=1e-12)


def test_world_voxel_measured_without_a_command_and_commanded_alone() -> None:
    """The measured configuration is checked every tick; a commanded one on its own."""
    m = model(world=True)
    q = home(m)
    reach = 0.08 + MARGIN_M + math.sqrt(3) / 2 * 0.05
    centre = _beyond(m, q, "panda_link7", True, reach - 0.0005)
    g = one_cell(0.0, centre)
    v = decide(m, Memory.initial(m), Inputs(0.0, js(m, 0.0, q), (), g, np.eye(4)))
    assert only(v) == ("estop", Reason.WORLD_VOXEL) and "measured" in v.estop.detail
    # Clear where it stands, into the cell where it is sent: a commanded hit.
    back = q.copy()
    back[col(m, "panda_joint4")] += 0.02  # 9 mm further from the cell; within one step
    v = decide(m, Memory.initial(m), Inputs(0.0, js(m, 0.0, back), (jc(m, 0.0, q),), g,
                                            np.eye(4)))
    assert only(v) == ("estop", Reason.WORLD_VOXEL) and "commanded" in v.estop.detail
    assert v.counts == ("world",)


def test_the_grid_is_placed_with_grid_from_base() -> None:
    """The same cell 1 m away in the grid frame: clear with T = shift, a hit with I."""
    m = model(world=True)
    q = home(m)
    reach = 0.08 + MARGIN_M + math.sqrt(3) / 2 * 0.05
    centre = _beyond(m, q, "panda_link7", True, reach - 0.0005)
    shift = np.eye(4)
    shift[0, 3] = 1.0  # T_grid_from_base: base points land 1 m further along x
    g = one_cell(0.0, centre)
    v = decide(m, Memory.initial(m), Inputs(0.0, js(m, 0.0, q), (jc(m, 0.0, q),), g, shift))
    assert v.forward is not None and v.findings == ()
    moved = one_cell(0.0, centre + np.array([1.0, 0.0, 0.0]))
    v = decide(m, Memory.initial(m), Inputs(0.0, js(m, 0.0, q), (jc(m, 0.0, q),), moved, shift))
    assert only(v) == ("estop", Reason.WORLD_VOXEL)


# -- staleness deadlines -------------------------------------------------------------------

@pytest.mark.parametrize(("age", "ok"), [(0.0, True), (0.099, True), (0.101, False),
                                         (-1e-6, False)])
def test_joint_state_age_edges(age: float, ok: bool) -> None:
    m = model()
    t = 5.0
    v = decide(m, Memory.initial(m), Inputs(t, js(m, t - age, home(m)), (jc(m, t, home(m)),)))
    if ok:
        assert v.forward is not None and v.findings == ()
    else:
        assert only(v) == ("rejected", Reason.STALE) and v.estop is None
        assert v.counts == ("nan",)


@pytest.mark.parametrize(("age", "ok"), [(0.0, True), (0.999, True), (1.001, False),
                                         (-0.021, False)])
def test_voxel_grid_age_edges(age: float, ok: bool) -> None:
    """world_voxel_deadline_s (1.0 s) back, one kernel period (0.02 s) forward: a grid
    stamped further ahead than the clock's granularity is not trusted as fresh (it would
    never go stale)."""
    m = model(world=True)
    t = 5.0
    v = decide(m, Memory.initial(m), Inputs(t, js(m, t, home(m)), (jc(m, t, home(m)),),
                                            empty_grid(t - age), np.eye(4)))
    if ok:
        assert v.forward is not None and v.findings == ()
    else:
        assert only(v) == ("rejected", Reason.STALE) and v.estop is None
        assert v.findings[0].kind == "stale" and v.counts == ("stale",)


def test_a_grid_one_period_ahead_is_fresh() -> None:
    m = model(world=True)
    t = 5.0
    v = decide(m, Memory.initial(m), Inputs(t, js(m, t, home(m)), (jc(m, t, home(m)),),
                                            empty_grid(t + 0.019), np.eye(4)))
    assert v.forward is not None


def test_a_stale_grid_is_still_used_by_the_measured_monitor() -> None:
    """Stopping on old evidence errs on the safe side: a 3 s old grid that shows a cell
    at the hand rejects the command (stale) and still E-stops the measured arm."""
    m = model(world=True)
    q = home(m)
    reach = 0.08 + MARGIN_M + math.sqrt(3) / 2 * 0.05
    g = one_cell(2.0, _beyond(m, q, "panda_link7", True, reach - 0.0005))
    v = decide(m, Memory.initial(m), Inputs(5.0, js(m, 5.0, q), (jc(m, 5.0, q),), g,
                                            np.eye(4)))
    assert [(f.outcome, f.reason) for f in v.findings] == [
        ("rejected", Reason.STALE), ("estop", Reason.WORLD_VOXEL)]


# -- grid capacity and soundness -----------------------------------------------------------

def test_grid_cell_budget_edge() -> None:
    m = model(world=True)
    budget = m.params.posture.world_voxel_max_cells
    assert budget == 262144  # robot.yaml
    q = home(m)
    for n, ok in ((budget, True), (budget + 64, False)):
        shape = (64, 64, n // 4096)
        g = VoxelGrid(stamp=0.0, frame_id="base_link", origin=np.array([-5.0, -5.0, 5.0]),
                      resolution=0.05, size=shape, occupancy=np.zeros(shape, np.uint8))
        v = decide(m, Memory.initial(m), Inputs(0.0, js(m, 0.0, q), (jc(m, 0.0, q),), g,
                                                np.eye(4)))
        if n // 4096 * 4096 <= budget:
            assert v.forward is not None
        else:
            assert only(v) == ("rejected", Reason.OVER_CAPACITY)
        del ok


@pytest.mark.parametrize(("field", "value", "reason"), [
    ("stamp", math.nan, Reason.STALE),
    ("stamp", math.inf, Reason.STALE),
    ("stamp", -math.inf, Reason.STALE),
    ("origin", np.array([math.nan, 0.0, 0.0]), Reason.NON_FINITE),
    ("origin", np.array([0.0, math.inf, 0.0]), Reason.NON_FINITE),
    ("origin", np.array([0.0, 0.0]), Reason.NON_FINITE),
    ("resolution", math.nan, Reason.NON_FINITE),
    ("resolution", math.inf, Reason.NON_FINITE),
    ("resolution", 0.0, Reason.NON_FINITE),
    ("resolution", -0.05, Reason.NON_FINITE),
    ("size", (4, 4, 5), Reason.NON_FINITE),
    ("occupancy", np.zeros((4, 16), np.uint8), Reason.NON_FINITE),
    ("status", "over_capacity", Reason.OVER_CAPACITY),
    ("status", "empty", Reason.NO_GRID),
], ids=lambda x: repr(x)[:24])
def test_every_grid_field_that_is_not_finite_or_consistent_is_refused(
        field: str, value: object, reason: Reason) -> None:
    m = model(world=True)
    q = home(m)
    g = empty_grid(1.0, **{field: value})
    if field == "occupancy":
        g = replace(g, size=(4, 16))  # type: ignore[arg-type]
    v = decide(m, Memory.initial(m), Inputs(1.0, js(m, 1.0, q), (jc(m, 1.0, q),), g, np.eye(4)))
    assert v.forward is None and v.estop is None
    assert only(v) == ("rejected", reason)


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_a_non_finite_grid_transform_is_refused_and_never_reads_as_clear(bad: float) -> None:
    """T_grid_from_base from TF with a NaN: the command is refused (non_finite), and the
    grid is not trusted as clear either (no E-stop made up from NaN distances)."""
    m = model(world=True)
    q = home(m)
    t_bad = np.eye(4)
    t_bad[1, 3] = bad
    v = decide(m, Memory.initial(m), Inputs(1.0, js(m, 1.0, q), (jc(m, 1.0, q),),
                                            empty_grid(1.0), t_bad))
    assert v.forward is None and only(v) == ("rejected", Reason.NON_FINITE)


def test_without_tf_the_command_is_refused() -> None:
    m = model(world=True)
    q = home(m)
    v = decide(m, Memory.initial(m), Inputs(1.0, js(m, 1.0, q), (jc(m, 1.0, q),),
                                            empty_grid(1.0), None))
    assert only(v) == ("rejected", Reason.TF_MISSING) and v.findings[0].kind == "tf"


# -- NaN / inf in every state and command field --------------------------------------------

def _bad(q: np.ndarray, i: int, x: float) -> np.ndarray:
    q = q.copy()
    q[i] = x
    return q


@pytest.mark.parametrize("x", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("what", ["state_stamp", "state_position", "state_velocity",
                                  "state_length", "command_stamp", "command_position",
                                  "command_length"])
def test_non_finite_state_and_command_fields_are_refused(what: str, x: float) -> None:
    m = model()
    t, q = 1.0, home(m)
    i = col(m, "panda_joint3")
    state, command = js(m, t, q), jc(m, t, q)
    if what == "state_stamp":
        state = replace(state, stamp=x)
    elif what == "state_position":
        state = replace(state, positions=_bad(q, i, x))
    elif what == "state_velocity":
        state = replace(state, velocities=_bad(np.zeros_like(q), i, x))
    elif what == "state_length":
        state = replace(state, positions=q[:-1])
    elif what == "command_stamp":
        command = replace(command, stamp=x)
    elif what == "command_position":
        command = replace(command, positions=_bad(q, i, x))
    else:
        command = replace(command, positions=np.append(q, 0.0))
    v = decide(m, Memory.initial(m), Inputs(t, state, (command,)))
    assert v.forward is None and v.estop is None
    expected = Reason.STALE if what == "state_stamp" else Reason.NON_FINITE
    assert only(v) == ("rejected", expected)
    assert v.counts == ("nan",)


def test_a_non_finite_state_also_skips_the_measured_checks() -> None:
    """No E-stop is made up from a NaN: the configuration is unknown, so it is refused."""
    m = model(world=True)
    q = _bad(home(m), col(m, "panda_joint4"), math.nan)
    v = decide(m, Memory.initial(m), Inputs(1.0, js(m, 1.0, q), (), empty_grid(1.0),
                                            np.eye(4)))
    assert v.findings == () and v.estop is None


# -- the grasp exclusion: box pad, lift allowance, grant duration, track age ---------------

RES = 0.05
ORIGIN = np.array([-0.4, -1.0, -0.1])
SHAPE = (40, 40, 48)
EXTENT = np.array([0.05, 0.05, 0.05])
DECL = GraspDeclaration(stamp=0.0, track_id=7, label="mug", active=True, source="test")


def _hand_cell(m: KernelModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """An occupancy with one cell past link7's capsule (within the hand's reach only), and
    that cell's centre."""
    tip = _beyond(m, q, "panda_link7", True, 0.07)
    idx = np.floor((tip - ORIGIN) / RES).astype(int)
    occ = np.zeros(SHAPE, np.uint8)
    occ[tuple(idx)] = 1
    return occ, ORIGIN + (idx + 0.5) * RES


def _mug(centre: np.ndarray, seen: float = 0.0, extent: np.ndarray = EXTENT) -> DetectedObject:
    return DetectedObject(track_id=7, label="mug", xyz=tuple(float(c) for c in centre),
                          extent=tuple(float(e) for e in extent), confidence=0.9,
                          frame_id="map", observations=10, last_seen=seen)


def _grab_inputs(m: KernelModel, t: float, occ: np.ndarray, obj: DetectedObject | None,
                 *decls: GraspDeclaration, map_from_grid: np.ndarray | None = None) -> Inputs:
    q = home(m)
    grid = VoxelGrid(stamp=t, frame_id="base_link", origin=ORIGIN, resolution=RES, size=SHAPE,
                     occupancy=occ)
    return Inputs(now=t, state=js(m, t, q), commands=(jc(m, t, q),), grid=grid,
                  grid_from_base=np.eye(4), declarations=decls,
                  tracks=WorldObjects(t, (obj,) if obj else ()),
                  map_from_grid=np.eye(4) if map_from_grid is None else map_from_grid)


def _granted(v) -> bool:
    return v.forward is not None and v.estop is None


def _stopped_on_the_hand(v) -> bool:
    return (v.forward is None and v.estop is not None
            and (v.estop.reason, v.estop.links) == (Reason.WORLD_VOXEL, ("panda_link7",)))


@pytest.mark.parametrize(("axis", "sign"), [(0, 1), (0, -1), (1, 1), (1, -1), (2, -1)])
def test_grasp_box_pad_is_one_voxel(axis: int, sign: int) -> None:
    """The declared object's box sits beside the hand's cell: the cell's centre is one
    voxel (+/- 1 mm) past the box's face. Inside the pad the cell is left out and the
    hand passes; outside it stays and the hand is stopped. (z upwards has the lift
    allowance on top; see the next test.)"""
    m = model(grab=True)
    occ, cell = _hand_cell(m, home(m))
    for delta, passes in ((-0.001, True), (0.001, False)):
        centre = cell.copy()
        centre[axis] -= sign * (EXTENT[axis] / 2 + RES + delta)  # the cell is on +sign side
        v = decide(m, Memory.initial(m), _grab_inputs(m, 0.0, occ, _mug(centre), DECL))
        assert [e.reason for e in v.grasp_events] == [GraspReason.ACCEPTED]
        assert (_granted(v) if passes else _stopped_on_the_hand(v)), (axis, sign, delta)
        assert v.exclusion_checks >= 1


def test_grasp_lift_allowance_raises_only_the_top_by_ten_centimetres() -> None:
    """The cell is above the object's box by the allowance (0.10 m) plus the pad (one
    voxel), +/- 1 mm: left out just inside, kept just outside."""
    m = model(grab=True)
    occ, cell = _hand_cell(m, home(m))
    for delta, passes in ((-0.001, True), (0.001, False)):
        centre = cell.copy()
        centre[2] -= EXTENT[2] / 2 + LIFT_M + RES + delta
        v = decide(m, Memory.initial(m), _grab_inputs(m, 0.0, occ, _mug(centre), DECL))
        assert (_granted(v) if passes else _stopped_on_the_hand(v)), delta


def test_the_grant_keeps_the_declared_box_joined_with_the_tracks_fresh_box() -> None:
    """Granted with the object beside the cell; a tick later world_state still sees it,
    now moved away: what was allowed stays allowed (the boxes are joined). With the grant's
    box alone gone (track moved, grant box elsewhere), the hand is stopped."""
    m = model(grab=True)
    occ, cell = _hand_cell(m, home(m))
    v = decide(m, Memory.initial(m), _grab_inputs(m, 0.0, occ, _mug(cell), DECL))
    assert _granted(v)
    far = cell + np.array([0.5, 0.0, 0.0])
    v2 = decide(m, v.memory, _grab_inputs(m, 0.1, occ, _mug(far, seen=0.1)))
    assert _granted(v2)
    # Granted far away, then the fresh track covers the cell: the join admits it too.
    w = decide(m, Memory.initial(m), _grab_inputs(m, 0.0, occ, _mug(far), DECL))
    assert _stopped_on_the_hand(w)
    w2 = decide(m, w.memory.reset(), _grab_inputs(m, 0.0, occ, _mug(far), DECL))
    w3 = decide(m, replace(w2.memory, estop=None), _grab_inputs(m, 0.1, occ,
                                                                _mug(cell, seen=0.1)))
    assert _granted(w3)


@pytest.mark.parametrize(("after", "alive"), [(GRANT_MAX_S - 0.01, True),
                                              (GRANT_MAX_S + 0.01, False)])
def test_grant_duration_edge(after: float, alive: bool) -> None:
    m = model(grab=True)
    occ, cell = _hand_cell(m, home(m))
    v = decide(m, Memory.initial(m), _grab_inputs(m, 0.0, occ, _mug(cell), DECL))
    assert _granted(v) and v.memory.grasp is not None and v.memory.grasp.since == 0.0
    later = decide(m, v.memory, _grab_inputs(m, after, occ, None))
    if alive:
        assert _granted(later) and later.grasp_events == ()
        assert later.memory.grasp is v.memory.grasp
    else:
        assert [e.reason for e in later.grasp_events] == [GraspReason.EXPIRED]
        assert later.memory.grasp is None and _stopped_on_the_hand(later)
        assert f"expired after {GRANT_MAX_S} s" in later.grasp_events[0].detail


@pytest.mark.parametrize(("age", "reason"), [
    (TRACK_MAX_AGE_S - 0.01, GraspReason.ACCEPTED), (TRACK_MAX_AGE_S + 0.01,
                                                     GraspReason.TRACK_STALE),
    (0.0, GraspReason.ACCEPTED), (-0.01, GraspReason.TRACK_STALE),
    (math.nan, GraspReason.TRACK_STALE)])
def test_track_age_edge_at_declaration(age: float, reason: GraspReason) -> None:
    m = model(grab=True)
    occ, cell = _hand_cell(m, home(m))
    t = 10.0
    v = decide(m, Memory.initial(m), _grab_inputs(m, t, occ, _mug(cell, seen=t - age), DECL))
    assert [e.reason for e in v.grasp_events] == [reason]
    assert (_granted(v) if reason is GraspReason.ACCEPTED else _stopped_on_the_hand(v))
    assert (v.memory.grasp is not None) is (reason is GraspReason.ACCEPTED)


@pytest.mark.parametrize(("xyz", "extent"), [
    ((math.nan, 0.0, 0.0), (0.05, 0.05, 0.05)), ((0.0, math.inf, 0.0), (0.05, 0.05, 0.05)),
    ((0.0, 0.0, 0.0), (0.05, math.nan, 0.05)), ((0.0, 0.0, 0.0), (0.05, 0.05, math.inf)),
    ((0.0, 0.0, 0.0), (0.05, -0.01, 0.05))])
def test_a_track_box_that_is_not_finite_or_negative_is_refused(xyz, extent) -> None:
    m = model(grab=True)
    occ, _ = _hand_cell(m, home(m))
    obj = DetectedObject(7, "mug", xyz, extent, 0.9, "map", 3, 0.0)
    v = decide(m, Memory.initial(m), _grab_inputs(m, 0.0, occ, obj, DECL))
    assert [e.reason for e in v.grasp_events] == [GraspReason.TRACK_INVALID]
    assert v.memory.grasp is None and _stopped_on_the_hand(v)


def test_a_non_finite_map_from_grid_excludes_nothing() -> None:
    m = model(grab=True)
    occ, cell = _hand_cell(m, home(m))
    bad = np.eye(4)
    bad[0, 3] = math.nan
    v = decide(m, Memory.initial(m), _grab_inputs(m, 0.0, occ, _mug(cell), DECL,
                                                  map_from_grid=bad))
    assert _stopped_on_the_hand(v)


def test_declarations_of_a_tick_are_judged_in_order_and_the_last_one_holds() -> None:
    m = model(grab=True)
    occ, cell = _hand_cell(m, home(m))
    withdraw = GraspDeclaration(0.0, 7, "mug", active=False, source="test")
    v = decide(m, Memory.initial(m), _grab_inputs(m, 0.0, occ, _mug(cell), DECL, withdraw))
    assert [e.reason for e in v.grasp_events] == [GraspReason.ACCEPTED, GraspReason.WITHDRAWN]
    assert v.memory.grasp is None and _stopped_on_the_hand(v)
    v = decide(m, Memory.initial(m), _grab_inputs(m, 0.0, occ, _mug(cell), withdraw, DECL))
    assert [e.reason for e in v.grasp_events] == [GraspReason.WITHDRAWN, GraspReason.ACCEPTED]
    assert _granted(v)
    g = v.memory.grasp
    assert g is not None and (g.track_id, g.label, g.since) == (7, "mug", 0.0)
    np.testing.assert_allclose(g.lo, cell - EXTENT / 2)
    np.testing.assert_allclose(g.hi, cell + EXTENT / 2)


def test_the_exclusion_leaves_the_body_capsules_on_the_full_grid() -> None:
    """A granted box that covers link1's cell too: the arm's base still stops on it."""
    m = model(grab=True)
    q = home(m)
    p = _beyond(m, q, "panda_link1", False, 0.075 + 0.01)  # its cell's centre is in reach
    idx = np.floor((p - ORIGIN) / RES).astype(int)
    occ = np.zeros(SHAPE, np.uint8)
    occ[tuple(idx)] = 1
    centre = ORIGIN + (idx + 0.5) * RES
    v = decide(m, Memory.initial(m), _grab_inputs(m, 0.0, occ, _mug(centre, extent=np.full(
        3, 0.3)), DECL))
    assert [e.reason for e in v.grasp_events] == [GraspReason.ACCEPTED]
    assert v.estop is not None and v.estop.links == ("panda_link1",)


# -- the posture rules on the lift allowance and start-up refusals ---------------------------

SAFETY = SafetySpec(max_joint_speed_factor=0.5, world_voxel_margin_m=0.02,
                    world_voxel_deadline_s=1.0)
HAND = ("panda_hand", "panda_leftfinger", "panda_link7", "panda_link8", "panda_rightfinger")


def test_posture_refuses_a_raised_lift_allowance() -> None:
    grab = decide_posture(True, True, True, SAFETY, grasp_requested=True, grasp_links=HAND)
    assert grab.grasp_lift_allowance_m == LIFT_M
    assert baseline_violations(grab, SAFETY) == []
    for value, ok in ((LIFT_M, True), (0.0, True), (LIFT_M + 0.001, False), (math.nan, False)):
        p = grab.model_construct(**{**grab.model_dump(), "grasp_lift_allowance_m": value})
        problems = baseline_violations(p, SAFETY)
        assert (problems == []) is ok, (value, problems)
        if not ok:
            assert [x for x in problems if "grasp_lift_allowance_m" in x] == problems
    base = decide_posture(True, True, True, SAFETY)
    assert base.grasp_lift_allowance_m == 0.0 and baseline_violations(base, SAFETY) == []
    raised = base.model_copy(update={"grasp_lift_allowance_m": 0.001})
    assert any("grasp_lift_allowance_m=0.001 is more than" in x
               for x in baseline_violations(raised, SAFETY))
    baseline = decide_posture(False, True, True, SAFETY)
    assert is_baseline(baseline)
    assert not is_baseline(baseline.model_copy(update={"grasp_lift_allowance_m": 0.001}))


def test_posture_grasp_links_must_agree_with_the_exclusion() -> None:
    grab = decide_posture(True, True, True, SAFETY, grasp_requested=True, grasp_links=HAND)
    assert grab.grasp_exclusion and grab.grasp_links == HAND
    for update, needle in (({"grasp_links": ()}, "disagrees with grasp_links"),
                           ({"grasp_exclusion": False, "grasp_lift_allowance_m": 0.0},
                            "disagrees with grasp_links")):
        problems = baseline_violations(grab.model_copy(update=update), SAFETY)
        assert any(needle in x for x in problems), (update, problems)
    baseline = decide_posture(False, True, True, SAFETY)
    for update in ({"grasp_links": HAND}, {"grasp_exclusion": True}):
        forged = baseline.model_copy(update=update)
        assert not is_baseline(forged)
        assert any("grasp exclusion without the world_voxel" in x
                   for x in baseline_violations(forged, SAFETY))
    # No hand links: no exclusion, even when asked for.
    assert not decide_posture(True, True, True, SAFETY, grasp_requested=True).grasp_exclusion


@pytest.mark.parametrize(("knob", "ok", "bad"), [
    ("max_joint_speed_factor", 0.5, 0.5005), ("world_voxel_deadline_s", 1.0, 1.001),
    ("world_voxel_margin_m", 0.02, 0.019), ("world_voxel_max_cells", 1, 0)])
def test_posture_knob_edges_against_the_floor(knob: str, ok: float, bad: float) -> None:
    p = decide_posture(True, True, True, SAFETY)
    assert baseline_violations(p.model_copy(update={knob: ok}), SAFETY) == []
    problems = baseline_violations(p.model_construct(**{**p.model_dump(), knob: bad}), SAFETY)
    assert len(problems) == 1 and problems[0].startswith(f"{knob}={bad} ")


def test_runtime_floor_is_the_safety_spec_bound() -> None:
    assert (RUNTIME_FLOOR.max_joint_speed_factor, RUNTIME_FLOOR.world_voxel_margin_m,
            RUNTIME_FLOOR.world_voxel_deadline_s) == (1.0, 0.0, 5.0)


def _kernel_params(**update: object) -> SafetyKernelParams:
    p = model(grab=True).params
    return p.model_copy(update=update)


def test_start_up_refuses_a_bypass_and_missing_grasp_topics() -> None:
    assert posture_problems(_kernel_params()) == []
    p = _kernel_params()
    bypass = posture_problems(_kernel_params(command_out_topic=p.command_in_topic))
    assert bypass == ["command_in_topic equals command_out_topic: the kernel is bypassed"]
    for topic in ("grasp_topic", "objects_topic"):
        assert posture_problems(_kernel_params(**{topic: None})) == [
            "the grasp exclusion is on but the kernel has no grasp or objects topic"]
    assert posture_problems(_kernel_params(voxels_topic=None)) == [
        "world_voxel is enabled but the kernel has no voxels_topic"]


def test_posture_problems_say_exactly_what_is_wrong() -> None:
    grab = decide_posture(True, True, True, SAFETY, grasp_requested=True, grasp_links=HAND)
    base = decide_posture(False, True, True, SAFETY)
    cases = [
        (grab.model_copy(update={"world_voxel_enabled": False}),
         ["world_voxel_enabled disagrees with the world_voxel check",
          "a grasp exclusion without the world_voxel check (it may only narrow a voxel "
          "check that runs)"]),
        (grab.model_copy(update={"grasp_links": ()}),
         ["grasp_exclusion disagrees with grasp_links"]),
        (base.model_copy(update={"grasp_lift_allowance_m": 0.05}),
         ["grasp_lift_allowance_m=0.05 is more than the posture decides"]),
    ]
    for posture, want in cases:
        assert baseline_violations(posture, SAFETY) == want


def test_the_grasp_exclusion_is_off_unless_asked_for() -> None:
    assert not decide_posture(True, True, True, SAFETY, grasp_links=HAND).grasp_exclusion


def test_testable_link_pairs_counts_links_and_untested_pairs() -> None:
    from openral_cfg.description.models import CollisionGeometry
    from openral_cfg.safety.posture import testable_link_pairs

    geoms = [CollisionGeometry(link_name=n, shape={"shape": "sphere", "radius_m": 0.05})
             for n in ("c", "a", "b", "a", "d")]
    assert testable_link_pairs(geoms, ()) == (4, 6)
    assert testable_link_pairs(geoms, (("b", "a"), ("c", "d"))) == (4, 4)
    everything = [("a", "b"), ("a", "c"), ("a", "d"), ("b", "c"), ("b", "d"), ("c", "d")]
    assert testable_link_pairs(geoms, everything) == (4, 0)
    assert testable_link_pairs(geoms[:1], ()) == (1, 0)


def test_a_dropped_baseline_check_is_named_once() -> None:
    """A kernel without a baseline check (a plan edited by hand): the start-up check names
    it exactly once, with the baseline's reason, whichever check it is."""
    p = _kernel_params()
    for dropped in ("envelope", "self_collision"):
        checks = tuple(c for c in p.posture.checks if c != dropped)
        posture = p.posture.model_copy(update={"checks": checks})
        assert posture_problems(p.model_copy(update={"posture": posture})) == [
            f"the {dropped} check is missing (it is part of the baseline and cannot be "
            "dropped)"]
