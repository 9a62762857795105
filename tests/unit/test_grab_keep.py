"""The plan under way after a failed recheck (issue 18): when the re-plan finds nothing,
the grasp goes on iff it still clears the compiler's keep_clearance on the map as it is:
contact with the kernel's voxel check off, the kernel's margin + 3 mm with it on."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from grab_fixtures import task_params

from openral_cfg.components.task_controller import grab_config
from openral_cfg.kinds.task_controller import TaskControllerParams
from openral_cfg.perception.recall import RecallMatch
from openral_cfg.task.grab import GrabTask, Observation, VoxelView, _Plan

RES = 0.05
HALF_DIAG = 0.5 * np.sqrt(3.0) * RES


@pytest.fixture(scope="module", params=[False, True], ids=["check-off", "check-on"])
def params(request: pytest.FixtureRequest) -> TaskControllerParams:
    return task_params(request.param)


def test_the_compiler_keeps_contact_with_the_check_off_and_the_kernel_margin_with_it_on():
    off, on = task_params(False).grab, task_params(True).grab
    assert off is not None and on is not None
    assert off.keep_clearance_m == 0.0
    assert on.keep_clearance_m == pytest.approx(on.kernel_margin_m + 0.003, abs=1e-9)
    assert on.kernel_margin_m == pytest.approx(0.02, abs=1e-9)


def test_the_task_measures_to_the_cube_only_with_the_check_off():
    """With the check on, the plan keeps the kernel's own rule (or the kernel stops it);
    off, it measures to the cell's cube, which is all the cell stands for."""
    on, off = task_params(True), task_params(False)
    assert on.grab is not None and off.grab is not None
    assert grab_config(on.grab, on).cell_cubes is False
    assert grab_config(off.grab, off).cell_cubes is True
    # One cell, 0.4 cm under the finger by the kernel's rule: 1.83 cm more to its cube.
    task, obs, plan = _scene(on, 0.004)
    task_off = GrabTask(grab_config(off.grab, off))
    assert task._least_clearance(plan, obs.voxels, obs.target) == pytest.approx(0.004, abs=2e-4)
    assert task_off._least_clearance(plan, obs.voxels, obs.target) == pytest.approx(
        0.004 + HALF_DIAG - RES / 2, abs=2e-4)


def _scene(params: TaskControllerParams, clearance_m: float):
    """A task holding the home pose with a one-row plan under way, and a grid with one
    occupied cell ``clearance_m`` below the right finger's capsule, as the task measures
    it: with the kernel's voxel check on, the kernel's rule (to the cell's centre less its
    half diagonal); off, to the cell's cube (its top face, right under the finger)."""
    assert params.grab is not None
    cfg = grab_config(params.grab, params)
    task = GrabTask(cfg)
    q = np.array([params.home_joint_positions.get(n, 0.0) for n in cfg.arm.tree.movable_names])
    poses = cfg.arm.tree.link_poses(q[None])
    start, end = cfg.capsules.segments(poses)
    g = cfg.capsules.links.index("panda_rightfinger")
    low = start[0, g] if start[0, g, 2] < end[0, g, 2] else end[0, g]
    reach = RES / 2 if cfg.cell_cubes else HALF_DIAG
    cell_centre = low - np.array([0.0, 0.0, cfg.capsules.radius[g] + reach + clearance_m])
    origin = cell_centre - 2.5 * RES  # the cell is (2, 2, 2) of a 5^3 grid
    occ = np.zeros((5, 5, 5), dtype=np.uint8)
    occ[2, 2, 2] = 1
    vox = VoxelView(occ, origin, RES, np.eye(4))
    far = RecallMatch("mug", (5.0, 5.0, 1.0), (0.08, 0.08, 0.1), 0.9, 0.0, "exact", 3)
    plan = _Plan(far, None, (0.0, 0.0, 0.0), [q], [q.copy()], [(0.0, 0.0, 0.0)],  # type: ignore[arg-type]
                 [q.copy()], [q.copy()])
    task._hold = q.copy()
    task._under_way = plan
    task.phase = "plan"
    obs = Observation(4.0, q, np.eye(4), far, "", vox)
    return task, obs, plan


@pytest.mark.parametrize("clear_cm", [0.4, 1.5])
def test_a_plan_clear_of_contact_goes_on_only_with_the_check_off(params, clear_cm):
    task, obs, plan = _scene(params, clear_cm / 100)
    assert task._least_clearance(plan, obs.voxels, obs.target) == pytest.approx(
        clear_cm / 100, abs=2e-4)
    kept = task._keep_under_way(obs, "no standoff pose")
    assert params.grab is not None
    if params.grab.keep_clearance_m == 0.0:  # check off: contact is what is guarded
        assert kept and task.phase == "navigate" and task._plan is plan
        assert task._recheck_floor == 0.0 and task._under_way is None
        assert f"{clear_cm:.1f} cm clear" in task.records[-1].detail
    else:  # check on: below the kernel's margin + 3 mm, the task never goes on
        assert not kept and task.phase == "plan" and task._plan is None


def test_a_plan_in_contact_with_the_map_never_goes_on(params):
    task, obs, plan = _scene(params, -0.002)
    assert task._least_clearance(plan, obs.voxels, obs.target) < 0
    assert not task._keep_under_way(obs, "no standoff pose")
    assert task._plan is None and task.phase == "plan"


def test_with_the_check_on_a_plan_that_clears_the_kernel_margin_again_goes_on():
    params = task_params(True)
    task, obs, plan = _scene(params, 0.0235)
    assert task._keep_under_way(obs, "no standoff pose") and task._plan is plan
    assert task._recheck_floor == pytest.approx(0.023, abs=1e-9)
    # Without a plan under way (the object moved: that re-plan starts from scratch),
    # nothing is kept.
    task2, obs2, _ = _scene(params, 0.0235)
    task2._under_way = None
    assert not task2._keep_under_way(obs2, "no standoff pose")
    cfg = dataclasses.replace(task2.cfg, keep_clearance_m=None)
    task3, obs3, _ = _scene(params, 0.0235)
    task3.cfg = cfg
    assert not task3._keep_under_way(obs3, "no standoff pose")


def test_a_grasp_only_the_reach_rules_out_says_by_how_much():
    """Part of issue 17's part 5: when every standoff fails on the arm's reach alone, the
    outcome is one sentence with the number (the best pre-grasp IK's remaining position
    error); a failure of any other kind keeps the list of causes."""
    import re

    params = task_params(False)
    assert params.grab is not None
    cfg = dataclasses.replace(grab_config(params.grab, params), standoff_distances=(0.6,),
                              max_arm_attempts=4)
    q = np.array([params.home_joint_positions.get(n, 0.0) for n in cfg.arm.tree.movable_names])
    empty = VoxelView(np.zeros((60, 60, 10), dtype=np.uint8), np.array([-1.5, -1.5, -0.1]),
                      RES, np.eye(4))

    def plan_for(z: float) -> object:
        task = GrabTask(cfg)
        task._hold = q.copy()
        task._map_from_origin = task._base_from_origin(q)  # the base at the map's origin
        m = RecallMatch("mug", (0.8, 0.0, z), (0.13, 0.13, 0.14), 0.9, 0.0, "exact", 3)
        return task._make_plan(Observation(1.0, q, np.eye(4), m, "", empty))

    high = plan_for(1.6)  # a mug 1.6 m up: within the cheap bound, beyond the IK
    assert isinstance(high, str)
    found = re.match(r"the mug is (\d+\.\d) cm beyond the arm's reach from every free base "
                     r"pose with a path \(", high)
    assert found, high
    assert 0.5 < float(found.group(1)) < 20.0
    # On the counter, in reach: a plan, no sentence.
    assert not isinstance(plan_for(0.95), str)


def test_the_hand_ignores_the_held_objects_cells_and_the_cached_grid_follows_its_box(params):
    """The plan's grasp exclusion (the kernel's rule, HZ-012) is computed once per grid
    and box (GrabTask._without_object): with the object's box over the cell under the
    finger, the hand no longer measures to it; a box moved away brings the cell back,
    and so does a new grid with the same box."""
    task, obs, plan = _scene(params, 0.004)
    vox = obs.voxels
    assert vox is not None
    cell = vox.origin + 2.5 * RES
    over = RecallMatch("mug", tuple(cell.tolist()), (0.02, 0.02, 0.02), 0.9, 0.0, "exact", 3)
    rows = [plan.pregrasp[0]]
    with_cell = task._clearances(rows, [plan.standoff], vox, obs.target)[0]
    assert with_cell == pytest.approx(0.004, abs=2e-4)
    assert task._clearances(rows, [plan.standoff], vox, over)[0] == np.inf
    assert task._clearances(rows, [plan.standoff], vox, obs.target)[0] == with_cell
    masked = task._without_object(vox, over)
    assert task._without_object(vox, over) is masked  # once per grid and box
    assert not masked.any() and vox.occupancy[2, 2, 2] == 1
    fresh = VoxelView(vox.occupancy.copy(), vox.origin, RES, np.eye(4))
    fresh.occupancy[2, 2, 0] = 1  # a new grid, one more cell, 10 cm under the box
    again = task._without_object(fresh, over)
    assert again is not masked and again.sum() == 1 and again[2, 2, 0] == 1
