"""The grab task's pure parts: IK on the kernel's model, the base planner, the grasp
choice, the speed-bounded trajectories."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from openral_cfg.compose import compile_robot
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.safety.params import SafetyKernelParams
from openral_cfg.task.grasp import (
    GraspChoice,
    GraspRefusal,
    GripperModel,
    MeasuredBox,
    grasp_options,
    overhead_is_free,
)
from openral_cfg.task.ik import ArmModel, IkResult, _dls, look_rotation, solve_ik
from openral_cfg.task.navigation import Footprint, for_planning, obstacle_map, plan_base_path
from openral_cfg.task.trajectory import Limits, timed

ROBOTS = Path(__file__).resolve().parents[2] / "robots"
HOME = {"panda_joint2": -0.785, "panda_joint4": -2.356, "panda_joint6": 1.571,
        "panda_joint7": 0.785}


@pytest.fixture(scope="module")
def arm() -> ArmModel:
    plan = compile_robot("panda_mobile", ROBOTS, LaunchOptions()).plan
    assert plan is not None
    k = plan.component("safety_kernel").typed(SafetyKernelParams)  # type: ignore[union-attr]
    return ArmModel(k.joints, "base_link", "panda_hand", (0.0, 0.0, 0.0854))


def _home(arm: ArmModel) -> np.ndarray:
    return np.array([HOME.get(n, 0.0) for n in arm.tree.movable_names])


@pytest.mark.parametrize("xyz", [(0.55, 0.3, 0.975), (0.6, -0.2, 1.05), (0.45, 0.0, 0.9)])
def test_ik_reaches_top_down_poses_within_limits(arm: ArmModel, xyz: tuple[float, ...]) -> None:
    target = np.eye(4)
    target[:3, :3] = look_rotation(np.array([0, 0, -1.0]), np.array([0, 1.0, 0]))
    target[:3, 3] = xyz
    r = solve_ik(arm, target, _home(arm))
    assert r.ok
    got = arm.tcp_poses(r.q)[0]  # checked with the kernel's own FK
    assert np.linalg.norm(got[:3, 3] - target[:3, 3]) < 2e-3
    assert np.allclose(got[:3, 2], [0, 0, -1], atol=0.02)
    arm_q = r.q[arm.arm_cols]
    assert np.all(arm_q >= arm.lo - 1e-12) and np.all(arm_q <= arm.hi + 1e-12)


def test_the_geometric_jacobian_equals_central_differences(arm: ArmModel) -> None:
    """The IK's Jacobian (one FK call) against the central-difference one (2n + 1 FK
    calls) at the home pose and random configurations within the limits."""
    assert arm._analytic  # the arm chain is walked parent -> child
    rng = np.random.default_rng(7)
    configs = [_home(arm)]
    for _ in range(20):
        q = _home(arm)
        q[arm.arm_cols] = rng.uniform(arm.lo, arm.hi)
        configs.append(q)
    for q in configs:
        pose, jac = arm.pose_and_jacobian(q)
        ref_pose, ref = arm._numeric_pose_and_jacobian(q)
        np.testing.assert_allclose(pose, ref_pose, atol=1e-12)
        np.testing.assert_allclose(pose, arm.tcp_poses(q)[0], atol=1e-12)
        assert jac.shape == (6, len(arm.arm_cols))
        np.testing.assert_allclose(jac, ref, atol=1e-7)



def test_the_compiled_forward_kinematics_is_the_kernels(arm: ArmModel) -> None:
    """What the compiled descent accepts is judged on its own FK: it must be the kinematic
    tree's (the kernel's) to float rounding, at the home pose and at random
    configurations within and beyond the limits."""
    from openral_cfg.task import ik_descent

    assert arm._descent is not None
    consts = arm._descent[:7]
    rng = np.random.default_rng(9)
    for i in range(40):
        q = _home(arm)
        if i:
            q[arm.arm_cols] = rng.uniform(arm.lo - 1.0, arm.hi + 1.0)
        np.testing.assert_allclose(ik_descent.tcp_pose(q, *consts, arm.tcp_offset),
                                   arm.tcp_poses(q)[0], atol=1e-12)


def _one_seed_at_a_time(arm: ArmModel, target: np.ndarray, q: np.ndarray,
                        extra_seeds: int) -> IkResult:
    """The reference: each seed run to its end in turn by the numpy descent, the first
    that converges kept, else the best."""
    rng = np.random.default_rng(0)
    seeds = [np.clip(q[arm.arm_cols], arm.lo, arm.hi)]
    seeds += [rng.uniform(arm.lo, arm.hi) for _ in range(extra_seeds)]
    best = None
    for s in seeds:
        r = _dls(arm, target, q, s, 150, 2e-3, 2e-2)
        if best is None or (r.ok, -r.pos_err_m - 0.1 * r.rot_err_rad) > (
                best.ok, -best.pos_err_m - 0.1 * best.rot_err_rad):
            best = r
        if r.ok:
            break
    assert best is not None
    return best


def test_the_compiled_descent_gives_the_answer_of_the_numpy_one(arm: ArmModel) -> None:
    """Issue 17 part 8: solve_ik descends compiled (ik_descent). The answer must be the
    one the numpy descent gives: the same seed kept (same iterations), the same joints
    to float rounding, for targets in reach, beyond it, and where only a random seed
    converges."""
    assert arm._descent is not None  # the Panda's chain takes the compiled path
    rng = np.random.default_rng(3)
    home = _home(arm)
    kinds = {"first seed": 0, "a random seed": 0, "none": 0}
    for i in range(60):
        q = home.copy()
        q[arm.arm_cols] = rng.uniform(arm.lo, arm.hi)
        target = arm.tcp_poses(q)[0]
        target[:3, 3] += rng.normal(0.0, (0.02, 0.3, 0.6)[i % 3], 3)
        for extra in (3, 6):
            want = _one_seed_at_a_time(arm, target, home, extra)
            got = solve_ik(arm, target, home, extra_seeds=extra)
            assert (got.ok, got.iterations) == (want.ok, want.iterations)
            np.testing.assert_allclose(got.q, want.q, atol=1e-9)
            assert got.pos_err_m == pytest.approx(want.pos_err_m, abs=1e-9)
        first = _dls(arm, target, home, np.clip(home[arm.arm_cols], arm.lo, arm.hi), 150,
                     2e-3, 2e-2)
        kinds["first seed" if first.ok else "a random seed" if want.ok else "none"] += 1
    assert min(kinds.values()) >= 3, kinds  # every case is exercised (24, 4, 32)


def test_the_wrist_bound_never_rules_out_a_reachable_pose_and_rules_out_more(
        arm: ArmModel) -> None:
    """The Panda's TCP lies on joint 7's axis, 19.24 cm past joint 7's place (the wrist
    point), which no configuration takes farther than 87.9 cm from the shoulder. Over
    5000 random configurations within the limits no reached pose is ruled out; a hand-down
    target 0.9 m ahead at shoulder height is ruled out although the plain reach bound
    (107 cm to the TCP) lets it through to IK."""
    assert arm.wrist_back_m == pytest.approx(0.1924, abs=1e-6)
    assert arm.wrist_reach_m == pytest.approx(0.8793, abs=1e-4)
    rng = np.random.default_rng(11)
    worst = -np.inf
    for _ in range(5000):
        q = _home(arm)
        q[arm.arm_cols] = rng.uniform(arm.lo, arm.hi)
        worst = max(worst, arm.wrist_beyond_m(arm.tcp_poses(q)[0]))
    assert worst <= 0.0
    target = np.eye(4)
    target[:3, :3] = look_rotation(np.array([0, 0, -1.0]), np.array([0, 1.0, 0]))
    target[:3, 3] = arm.shoulder + np.array([0.9, 0.0, 0.0])
    assert np.linalg.norm(target[:3, 3] - arm.shoulder) < arm.reach_m
    assert arm.wrist_beyond_m(target) == pytest.approx(
        np.hypot(0.9, arm.wrist_back_m) - arm.wrist_reach_m, abs=1e-9)
    assert arm.wrist_beyond_m(target) > 0.0
    assert not solve_ik(arm, target, _home(arm)).ok  # and IK agrees

def test_ik_says_so_when_out_of_reach(arm: ArmModel) -> None:
    target = np.eye(4)
    target[:3, 3] = (1.6, 0.0, 0.9)
    assert arm.reach_m < 1.6
    assert not solve_ik(arm, target, _home(arm)).ok


def _wall_grid() -> tuple[np.ndarray, np.ndarray]:
    """A 3 x 3 m grid (map = grid frame) with a wall at x in [1.5, 1.6] for y < 1.0."""
    occ = np.zeros((60, 60, 10), np.uint8)
    occ[30:32, :40, 2:6] = 1
    return occ, np.array([0.0, 0.0, 0.0])



def test_a_goal_heading_2_pi_from_the_short_turn_still_has_its_path() -> None:
    """The turn is the short way round; a goal whose heading is given 2 pi away from where
    that turn ends (a re-plan at the standoff, the heading in [pi, 2 pi)) had no path:
    the last move's headings differed by 2 pi. It goes on at the heading it turned to."""
    occ, origin = _wall_grid()
    omap = obstacle_map(occ, origin, 0.05, np.eye(4), 0.06, 1.5)
    fp = for_planning(Footprint(min_xy=(-0.3, -0.25), max_xy=(0.3, 0.25), margin=0.0354),
                      0.05)
    goal = (0.82, 0.5, 2 * math.pi - 0.1)
    path = plan_base_path(omap, fp, (0.8, 0.5, 0.0), goal)
    assert path is not None
    x, y, yaw = path[-1]
    assert (x, y) == goal[:2] and yaw == pytest.approx(-0.1, abs=1e-12)
    assert all(abs(b[2] - a[2]) <= 0.1 + 1e-12 for a, b in itertools.pairwise(path))

def test_base_path_goes_round_the_wall_and_never_touches_it() -> None:
    occ, origin = _wall_grid()
    omap = obstacle_map(occ, origin, 0.05, np.eye(4), 0.06, 1.5)
    fp = Footprint(min_xy=(-0.3, -0.25), max_xy=(0.3, 0.25), margin=0.0354)
    path = plan_base_path(omap, for_planning(fp, 0.05), (0.8, 0.5, 0.0), (2.3, 0.5, 0.0))
    assert path is not None and path[-1] == (2.3, 0.5, 0.0)
    # Densely, with the margin alone (no sweep): the footprint never covers a cell centre.
    for a, b in itertools.pairwise(path):
        for u in np.linspace(0, 1, 200):
            p = (a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1]), a[2])
            assert fp.free(omap, *p)
    assert max(p[1] for p in path) > 1.0  # it went round the wall's end


def test_base_path_refused_when_enclosed() -> None:
    occ, origin = _wall_grid()
    occ[30:32, :, 2:6] = 1  # the wall now spans the whole map
    omap = obstacle_map(occ, origin, 0.05, np.eye(4), 0.06, 1.5)
    fp = Footprint(min_xy=(-0.3, -0.25), max_xy=(0.3, 0.25), margin=0.0354)
    assert plan_base_path(omap, fp, (0.8, 0.5, 0.0), (2.3, 0.5, 0.0)) is None


def test_a_start_inside_the_margin_backs_out_first() -> None:
    occ, origin = _wall_grid()
    omap = obstacle_map(occ, origin, 0.05, np.eye(4), 0.06, 1.5)
    fp = for_planning(Footprint(min_xy=(-0.3, -0.25), max_xy=(0.3, 0.25), margin=0.0354), 0.05)
    start = (1.18, 0.5, 0.0)  # front edge 2 cm from the wall: inside the margin
    assert not fp.free(omap, *start)
    path = plan_base_path(omap, fp, start, (0.6, 0.5, 0.0))
    assert path is not None and path[0] == start
    assert fp.free(omap, *path[1]) and path[1][0] < start[0]  # straight back


def test_a_free_goal_whose_cell_centre_is_blocked_is_still_reached() -> None:
    """The goal pose is exact, the A* grid is not: a goal 1 cm short of the wall's margin
    sits in a cell whose centre is inside it. The path still ends at the goal, and every
    pose on it (densely, margin only) is free."""
    occ, origin = _wall_grid()  # the wall's nearest cell centres at x = 1.525
    omap = obstacle_map(occ, origin, 0.05, np.eye(4), 0.06, 1.5)
    fp = Footprint(min_xy=(-0.3, -0.25), max_xy=(0.3, 0.25), margin=0.0354)
    planning = for_planning(fp, 0.05)
    goal = (1.152, 0.5, 0.0)  # grown front at 1.5228; its cell's centre 1.175 is not free
    centre = omap.centre(*np.floor((np.array(goal[:2]) - omap.origin_xy) / 0.05).astype(int))
    assert planning.free(omap, *goal) and not planning.free(omap, centre[0], centre[1], 0.0)
    path = plan_base_path(omap, planning, (0.6, 0.5, 0.0), goal)
    assert path is not None and path[-1] == goal
    for a, b in itertools.pairwise(path):
        for u in np.linspace(0, 1, 200):
            assert fp.free(omap, a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1]), a[2])


GRIPPER = GripperModel(max_opening_m=0.1, finger_half_length_m=0.027, hand_depth_m=0.0254)


def test_grasp_options_top_down_first_then_side() -> None:
    opts = grasp_options(np.array([1.6, 0.3, 0.95]), np.array([0.15, 0.15, 0.15]), 0.05,
                         np.array([1.0, 0.3]), GRIPPER, overhead_free=True,
                         tilts_rad=(0.0, 0.3), min_grip_m=0.02)
    assert not isinstance(opts, GraspRefusal)
    assert [o.kind for o in opts][:2] == ["top_down", "top_down"]
    assert "side" in [o.kind for o in opts]
    upright = opts[0]
    # Estimated top 0.95 + 0.05 = 1.0; the hand's underside stays 2 cm above it.
    assert upright.tcp[2] + GRIPPER.hand_depth_m == pytest.approx(1.02, abs=1e-9)
    assert np.allclose(upright.approach, [0, 0, -1]) and np.allclose(upright.closing, [0, 1, 0])
    assert upright.pregrasp[2] > upright.tcp[2] and upright.lift[2] == pytest.approx(
        upright.tcp[2] + 0.10)


def test_top_down_also_offered_with_the_fingers_a_quarter_turn_round() -> None:
    """After the upright and tilted grasps closing across the approach, one upright
    top-down grasp closing along it (the pads toward and away from the base), marked
    ``turned`` (the planner tries it only after every other grasp from every standoff);
    not offered for an object too long that way for the open gripper."""
    centre = np.array([1.6, 0.3, 0.95])
    opts = grasp_options(centre, np.array([0.15, 0.15, 0.15]), 0.05, np.array([1.0, 0.3]),
                         GRIPPER, overhead_free=True, tilts_rad=(0.0, 0.3), min_grip_m=0.02)
    assert not isinstance(opts, GraspRefusal)
    kinds = [(o.kind, tuple(np.round(o.closing, 9)), "quarter" in o.reason) for o in opts]
    assert kinds[:3] == [("top_down", (0, 1, 0), False), ("top_down", (0, 1, 0), False),
                         ("top_down", (-1, 0, 0), True)]
    assert {k[0] for k in kinds[3:]} == {"side"}
    quarter = opts[2]
    assert [o.turned for o in opts] == [False, False, True] + [False] * (len(opts) - 3)
    np.testing.assert_allclose(quarter.approach, [0, 0, -1])
    np.testing.assert_allclose(quarter.tcp, opts[0].tcp)  # the same pads' centre
    # 22 cm along the approach (17 cm estimated): wider than the 10 cm opening + a voxel.
    long_way = grasp_options(centre, np.array([0.22, 0.12, 0.15]), 0.05, np.array([1.0, 0.3]),
                             GRIPPER, overhead_free=True, tilts_rad=(0.0,))
    assert not isinstance(long_way, GraspRefusal)
    assert not any("quarter" in o.reason for o in long_way)


def test_grasp_options_only_side_under_a_shelf() -> None:
    pts = np.array([[1.6, 0.3, 1.2]])  # a voxel 20 cm above the object's top
    centre, extent = np.array([1.6, 0.3, 0.95]), np.array([0.15, 0.15, 0.15])
    assert not overhead_is_free(pts, centre, extent, 0.35, 0.05)
    opts = grasp_options(centre, extent, 0.05, np.array([1.0, 0.3]), GRIPPER,
                         overhead_free=False)
    assert not isinstance(opts, GraspRefusal) and {o.kind for o in opts} == {"side"}
    assert np.allclose(opts[0].approach, [1, 0, 0])


def test_the_cell_that_holds_the_measured_top_is_not_above_the_object() -> None:
    """The bottle of bench placement 2: its voxel box tops out at 1.008 m, its cap (top
    measured at 1.0615) fills the cell 1.05-1.10 above. That cell is the bottle's own;
    the next one up (a shelf 1.10-1.15) is still something above it."""
    centre, extent = np.array([1.614, -0.237, 0.957]), np.array([0.156, 0.13, 0.151])
    cap = np.array([[1.625, -0.225, 1.075]])
    assert not overhead_is_free(cap, centre, extent, 0.35, 0.05)
    assert overhead_is_free(cap, centre, extent, 0.35, 0.05, measured_top=1.0615)
    shelf = np.array([[1.625, -0.225, 1.125]])
    assert not overhead_is_free(shelf, centre, extent, 0.35, 0.05, measured_top=1.0615)
    # A measured top under the voxel box's changes nothing.
    assert not overhead_is_free(cap, centre, extent, 0.35, 0.05, measured_top=0.99)


def test_side_grasps_pitch_down_about_the_closing_axis() -> None:
    """Each side height is offered horizontal first, then pitched down: the approach
    tips toward -z about the closing axis, the TCP stays where the pads close."""
    centre, extent = np.array([1.6, 0.3, 1.0]), np.array([0.15, 0.10, 0.2])
    opts = grasp_options(centre, extent, 0.05, np.array([1.0, 0.3]), GRIPPER,
                         overhead_free=False, side_pitches_rad=(0.0, 0.5))
    assert not isinstance(opts, GraspRefusal)
    assert len(opts) == 6 and [o.kind for o in opts] == ["side"] * 6
    flat, pitched = opts[0], opts[1]
    np.testing.assert_allclose(flat.approach, [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(pitched.approach, [np.cos(0.5), 0, -np.sin(0.5)], atol=1e-12)
    np.testing.assert_allclose(pitched.tcp, flat.tcp)
    assert abs(float(pitched.approach @ pitched.closing)) < 1e-12
    # The pre-grasp backs off along the approach: higher than the TCP when pitched.
    assert pitched.pregrasp[2] - pitched.tcp[2] == pytest.approx(0.10 * np.sin(0.5))
    assert "pitched down 29 deg" in pitched.reason


def test_a_side_grasp_keeps_the_palm_out_of_a_deep_object() -> None:
    """The mug, 8 cm deep along the approach: pads on its middle would put the palm,
    2.54 cm behind them, 1.46 cm into its near wall. The pads go back until the palm is
    1 cm short of the measured box's near face, 3 mm further when pitched 0.5 rad (the
    palm, 2.54 cm behind the pads along the approach, is then only 2.54·cos 0.5 cm
    behind them across the counter); a 3 cm stick (1.5 cm to its face, under the 1.54 cm the
    palm needs) keeps the pads on its middle."""
    centre, extent = np.array([1.6, 0.3, 0.95]), np.array([0.15, 0.15, 0.15])
    mug = _measured((1.6, 0.3), (0.08, 0.08, 0.095), 0.0)
    opts = grasp_options(centre, extent, 0.05, np.array([1.0, 0.3]), GRIPPER,
                         overhead_free=False, side_pitches_rad=(0.0, 0.5), measured=mug)
    assert not isinstance(opts, GraspRefusal)
    flat, pitched = opts[0], opts[1]
    assert flat.tcp[0] == pytest.approx(1.6 - 0.04 + 0.0254 - 0.01, abs=1e-12)
    assert pitched.tcp[0] == pytest.approx(1.6 - 0.04 + 0.0254 * np.cos(0.5) - 0.01, abs=1e-12)
    assert flat.tcp[1] == pytest.approx(0.3, abs=1e-12)  # across: the pads' rule, unchanged
    np.testing.assert_allclose(flat.pregrasp, flat.tcp - 0.10 * flat.approach)
    slim = _measured((1.6, 0.3), (0.03, 0.03, 0.095), 0.0)
    opts = grasp_options(centre, extent, 0.05, np.array([1.0, 0.3]), GRIPPER,
                         overhead_free=False, measured=slim)
    assert not isinstance(opts, GraspRefusal) and opts[0].tcp[0] == pytest.approx(1.6, abs=1e-12)


def test_an_object_lower_than_a_cell_is_held_at_its_measured_heights() -> None:
    """The banana, 3.6 cm tall on a counter at 0.90: its voxel box tops out a cell over
    it. With the measured heights the upright top-down pads sit as low as the fingertips'
    clearance over its measured bottom allows (0.90 + 2.7 + 1.2 cm), holding 2.4 cm of
    it; with the voxel heights the hand's underside stays 2 cm over the voxel box's top
    (0.925 + 0.05 − 0.025 = 0.95), 5.6 mm higher here, and 3 cm in the bench's runs
    (voxel tops 0.964–0.967)."""
    centre, extent = np.array([1.6, 0.3, 0.925]), np.array([0.24, 0.1, 0.1])
    banana = MeasuredBox(np.array([1.6, 0.3, 0.918]), np.array([0.19, 0.04, 0.036]), 0.0)
    low = grasp_options(centre, extent, 0.05, np.array([1.0, 0.3]), GRIPPER,
                        overhead_free=True, measured=banana, measured_heights=True)
    high = grasp_options(centre, extent, 0.05, np.array([1.0, 0.3]), GRIPPER,
                         overhead_free=True, measured=banana)
    assert not isinstance(low, GraspRefusal) and not isinstance(high, GraspRefusal)
    assert low[0].kind == high[0].kind == "top_down"
    assert low[0].tcp[2] == pytest.approx(0.90 + 0.027 + 0.012, abs=1e-12)
    assert high[0].tcp[2] == pytest.approx(0.95 - (0.0254 - 0.02), abs=1e-12)


def test_the_plan_asks_for_measured_heights_only_below_a_cell_with_the_check_off() -> None:
    from grab_fixtures import task_params

    from openral_cfg.components.task_controller import grab_config
    from openral_cfg.task.grab import GrabTask, VoxelView

    vox = VoxelView(np.zeros((1, 1, 1), np.uint8), np.zeros(3), 0.05, np.eye(4))
    flat = MeasuredBox(np.array([1.6, 0.3, 0.918]), np.array([0.19, 0.04, 0.0499]), 0.0)
    tall = MeasuredBox(np.array([1.6, 0.3, 0.918]), np.array([0.08, 0.08, 0.05]), 0.0)
    for check_on in (False, True):
        p = task_params(check_on)
        assert p.grab is not None
        task = GrabTask(grab_config(p.grab, p))
        assert task._heights_measured(flat, vox) is (not check_on)
        assert task._heights_measured(tall, vox) is False
        assert task._heights_measured(None, vox) is False


def test_grasp_refused_when_clearly_wider_than_the_gripper() -> None:
    opts = grasp_options(np.array([1.6, 0.3, 0.95]), np.array([0.3, 0.3, 0.1]), 0.05,
                         np.array([1.0, 0.3]), GRIPPER, overhead_free=True)
    assert isinstance(opts, GraspRefusal) and "wider" in opts.reason


def _measured(xy: tuple[float, float], size: tuple[float, float, float], yaw_deg: float
              ) -> MeasuredBox:
    return MeasuredBox(np.array([*xy, 0.9 + size[2] / 2]), np.array(size), np.radians(yaw_deg))


def test_a_measured_box_wider_than_the_opening_is_refused_with_its_number() -> None:
    bowl = _measured((1.6, 0.3), (0.150, 0.139, 0.05), 16.0)
    opts = grasp_options(np.array([1.6, 0.3, 0.95]), np.array([0.17, 0.19, 0.12]), 0.05,
                         np.array([1.0, 0.3]), GRIPPER, overhead_free=True, measured=bowl)
    assert isinstance(opts, GraspRefusal)
    assert opts.reason == "is 13.9 cm across at its narrowest; the gripper opens 10.0 cm"
    # 9.9 cm fits the 10 cm opening when measured (the voxel box needs a voxel of doubt).
    fits = _measured((1.6, 0.3), (0.099, 0.099, 0.05), 0.0)
    assert not isinstance(grasp_options(np.array([1.6, 0.3, 0.95]), np.array([0.2, 0.2, 0.1]),
                                        0.05, np.array([1.0, 0.3]), GRIPPER,
                                        overhead_free=True, measured=fits), GraspRefusal)


def test_an_elongated_measured_box_is_closed_across_its_axis() -> None:
    banana = _measured((1.6, 0.3), (0.19, 0.06, 0.036), 30.0)
    opts = grasp_options(np.array([1.6, 0.3, 0.93]), np.array([0.16, 0.18, 0.11]), 0.05,
                         np.array([1.0, 0.3]), GRIPPER, overhead_free=True, measured=banana)
    assert not isinstance(opts, GraspRefusal)
    first = opts[0]
    np.testing.assert_allclose(first.closing, [-np.sin(np.radians(30)), np.cos(np.radians(30)),
                                               0.0], atol=1e-12)
    # 1.5 cm short of the 2 cm: round, closed across the approach as from voxels.
    nearly = _measured((1.6, 0.3), (0.08, 0.065, 0.08), 30.0)
    opts = grasp_options(np.array([1.6, 0.3, 0.95]), np.array([0.14, 0.13, 0.11]), 0.05,
                         np.array([1.0, 0.3]), GRIPPER, overhead_free=True, measured=nearly)
    assert not isinstance(opts, GraspRefusal)
    np.testing.assert_allclose(opts[0].closing, [0.0, 1.0, 0.0], atol=1e-12)


def _unturned_top_downs(lifted: np.ndarray, extent: tuple[float, float, float],
                        measured: MeasuredBox) -> list[GraspChoice]:
    """The top-down grasps with the fingers not turned a quarter, from a base at x 1.0."""
    opts = grasp_options(lifted, np.array(extent), 0.05, np.array([1.0, float(lifted[1])]),
                         GRIPPER, overhead_free=True, measured=measured)
    assert not isinstance(opts, GraspRefusal)
    top = [o for o in opts if o.kind == "top_down" and not o.turned]
    assert top
    return top


def test_the_pads_move_to_the_measured_centre_only_beyond_their_slack() -> None:
    """A lift 2 cm off across the pads (the mug the arm's home pose hid) is moved to
    within the pads' slack of the measured centre; a lift within the slack is not moved
    at all. Along the pads' faces a top-down grasp moves to within FACE_SLACK_M (5 mm)
    of it: the bottle's neck is thinner than the pads are wide."""
    lifted = np.array([1.6, 0.30, 0.95])
    mug = _measured((1.6, 0.28), (0.088, 0.080, 0.09), 0.0)  # round: 8.8 cm whatever way
    opts = grasp_options(lifted, np.array([0.16, 0.15, 0.15]), 0.05, np.array([1.0, 0.30]),
                         GRIPPER, overhead_free=True, measured=mug)
    assert not isinstance(opts, GraspRefusal)
    slack = (GRIPPER.max_opening_m - 0.088) / 2 - 0.003  # 3 mm
    np.testing.assert_allclose(opts[0].tcp[:2], [1.6, 0.28 + slack], atol=1e-12)
    for along, moved_to in ((0.0045, 1.6), (0.01, 1.605), (-0.022, 1.583)):
        near = _measured((1.6 + along, 0.298), (0.088, 0.080, 0.09), 0.0)  # 2 mm across
        # Across the pads (y) it stays: 2 mm is within their slack.
        for o in _unturned_top_downs(lifted, (0.16, 0.15, 0.15), near):
            np.testing.assert_allclose(o.tcp[:2], [moved_to, 0.30], atol=1e-12)


def test_along_an_elongated_objects_axis_the_pads_stay_on_the_lifted_centre() -> None:
    """An elongated box (closed across its axis) runs along the pads' faces: they stay
    where the lift puts them along it, however far the measured centre is (banana
    placement 12's, measured in part, was 7 cm off)."""
    lifted = np.array([1.6, 0.30, 0.93])
    for off, length in ((0.07, 0.0705), (-0.03, 0.19)):  # 2.05 cm longer than wide at least
        banana = _measured((1.6 + off, 0.30), (length, 0.05, 0.036), 0.0)  # its axis along x
        for o in _unturned_top_downs(lifted, (0.16, 0.12, 0.11), banana):
            np.testing.assert_allclose(o.closing, [0.0, 1.0, 0.0], atol=1e-12)
            np.testing.assert_allclose(o.tcp[:2], lifted[:2], atol=1e-12)


def test_the_hand_clears_the_measured_top_where_it_is_above_the_voxel_top() -> None:
    """The bottle: its voxel box's top (0.95 + 0.10 / 2 = 1.00) reads 2.1 cm below the
    measured one (the cap at 1.021); the hand's underside stays 2 cm over the voxel top
    and 1 cm over the measured one: 1.031. A measured top below the voxel top, or above
    it by less than 1 cm (the apple), leaves the hand where the voxel box puts it."""
    centre, extent = np.array([1.6, 0.3, 0.95]), np.array([0.15, 0.15, 0.15])
    bottle = _measured((1.6, 0.3), (0.066, 0.062, 0.121), 0.0)  # top 0.9 + 0.121
    opts = grasp_options(centre, extent, 0.05, np.array([1.0, 0.3]), GRIPPER,
                         overhead_free=True, measured=bottle)
    assert not isinstance(opts, GraspRefusal)
    assert opts[0].tcp[2] + GRIPPER.hand_depth_m == pytest.approx(1.021 + 0.01, abs=1e-9)
    for h in (0.075, 0.105):  # tops 0.975 and 1.005: 2.5 cm under, 0.5 cm over
        apple = _measured((1.6, 0.3), (0.08, 0.08, h), 0.0)
        opts = grasp_options(centre, extent, 0.05, np.array([1.0, 0.3]), GRIPPER,
                             overhead_free=True, measured=apple)
        assert not isinstance(opts, GraspRefusal)
        assert opts[0].tcp[2] + GRIPPER.hand_depth_m == pytest.approx(1.0 + 0.02, abs=1e-9)


def test_with_measured_heights_the_hand_is_placed_on_the_measured_top_not_the_voxels() -> None:
    """With ``measured_heights`` (the plan asks for it for an object lower than a cell,
    check off; the rule itself is the same for any box) the heights are the measured
    box's: the hand's underside 1 cm over its top, wherever the voxel top is.
    The apple (top 0.975, its voxel top 1.00) is held 3.5 cm lower than from voxels; the
    bottle (cap at 1.021) as high as before, where the measured top already ruled."""
    centre, extent = np.array([1.6, 0.3, 0.95]), np.array([0.15, 0.15, 0.15])
    lowest = 0.9 + GRIPPER.finger_half_length_m + 0.012  # the fingertips over the support
    for h, underside in ((0.075, 0.985), (0.121, 1.031)):
        box = _measured((1.6, 0.3), (0.08, 0.08, h), 0.0)
        voxel = grasp_options(centre, extent, 0.05, np.array([1.0, 0.3]), GRIPPER,
                              overhead_free=True, measured=box)
        opts = grasp_options(centre, extent, 0.05, np.array([1.0, 0.3]), GRIPPER,
                             overhead_free=True, measured=box, measured_heights=True)
        assert not isinstance(opts, GraspRefusal) and not isinstance(voxel, GraspRefusal)
        assert opts[0].kind == "top_down" and opts[0].tcp[2] == pytest.approx(
            max(underside - GRIPPER.hand_depth_m, lowest), abs=1e-9)
        if h == 0.075:
            assert voxel[0].tcp[2] - opts[0].tcp[2] == pytest.approx(0.035, abs=1e-9)
        else:
            assert voxel[0].tcp[2] == pytest.approx(opts[0].tcp[2], abs=1e-9)


def test_trajectory_never_exceeds_its_speed_fraction() -> None:
    limits = Limits(lo=np.array([-1.0, -np.inf]), hi=np.array([1.0, np.inf]),
                    vmax=np.array([2.0, 0.5]))
    traj = timed(3.0, [np.zeros(2), np.array([0.8, 0.1]), np.array([5.0, -0.3])], limits, 0.4)
    ts = np.arange(3.0, traj.end + 0.02, 0.02)
    q = np.stack([traj.sample(t) for t in ts])
    speed = np.abs(np.diff(q, axis=0)) / 0.02
    assert np.all(speed <= limits.vmax * 0.4 + 1e-9)
    assert q[:, 0].max() <= 1.0  # the waypoint past the limit was clamped


def test_the_script_is_sampled_at_its_first_row_before_it_starts() -> None:
    """A node stepped before the clock's first tick (t < 0) holds the first row: no
    extrapolation from the last row, no 0/0 with one waypoint (the NaN commands a DDS
    task controller once sent)."""
    from openral_cfg.components.task_controller import sample

    times, rows = np.array([0.0, 1.0]), np.array([[0.0, 1.0], [2.0, 3.0]])
    np.testing.assert_array_equal(sample(times, rows, -0.02), rows[0])
    np.testing.assert_array_equal(sample(times, rows, 0.5), [1.0, 2.0])
    np.testing.assert_array_equal(sample(times, rows, 5.0), rows[1])
    one_t, one_row = np.array([0.0]), np.array([[0.3, -0.1]])
    for t in (-0.02, 0.0, 4.0):
        got = sample(one_t, one_row, t)
        assert np.isfinite(got).all()
        np.testing.assert_array_equal(got, one_row[0])


def _rotation_of(v: np.ndarray) -> np.ndarray:
    angle = float(np.linalg.norm(v))
    k = v / angle
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * kx @ kx


def test_the_compiled_rotation_error_is_the_numpy_one_half_turns_included() -> None:
    """ik_descent's axis-angle error against ik.rotation_error: equal to 1e-12 for
    random rotations; for exact half turns (where the axis is read off the matrix, not
    its skew part) a vector of length pi that turns r onto rt, as the numpy one is."""
    from openral_cfg.task import ik_descent
    from openral_cfg.task.ik import rotation_error

    rng = np.random.default_rng(5)
    for _ in range(50):
        r = _rotation_of(rng.normal(size=3))
        rt = _rotation_of(rng.normal(size=3))
        np.testing.assert_allclose(ik_descent._rotation_error(rt, r),
                                   rotation_error(rt, r), atol=1e-12)
    for axis in (np.array([1.0, 0, 0]), np.array([0, 0.6, 0.8]), rng.normal(size=3)):
        a = axis / np.linalg.norm(axis)
        rt = 2.0 * np.outer(a, a) - np.eye(3)  # symmetric: no skew part to read an axis off
        for v in (ik_descent._rotation_error(rt, np.eye(3)), rotation_error(rt, np.eye(3))):
            assert np.linalg.norm(v) == pytest.approx(math.pi, abs=1e-6)
            np.testing.assert_allclose(_rotation_of(v), rt, atol=1e-6)
    assert not ik_descent._rotation_error(np.eye(3), np.eye(3)).any()
