"""The motion toward the object is watched as the map grows (issue 17, the check-on
E-stops): from the pre-grasp to the grasp pose, on each new voxel map, the rest of the
motion must keep the kernel's margin + 3 mm (with the kernel's voxel check on). A cell that
appears in the way sends the hand back the way it came, still declared, to where the
pre-grasp motion began, and the task plans again there; if the way back is blocked too,
it holds and aborts. Before this, the kernel E-stopped on the first command into the cell
(a mug placement at (1.564, 0.426), `--start clear`, check on)."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest
from grab_fixtures import task_params

from openral_cfg.components.task_controller import grab_config
from openral_cfg.kinds.task_controller import TaskControllerParams
from openral_cfg.perception.recall import RecallMatch
from openral_cfg.task.grab import GrabTask, Observation, VoxelView, _Plan

RES = 0.05
HALF_DIAG = 0.5 * np.sqrt(3.0) * RES
FAR = RecallMatch("mug", (5.0, 5.0, 1.0), (0.08, 0.08, 0.1), 0.9, 0.0, "exact", 3)


@pytest.fixture(scope="module")
def on() -> TaskControllerParams:
    return task_params(True)


def _finger_low(task: GrabTask, q: np.ndarray) -> tuple[np.ndarray, float]:
    cfg = task.cfg
    start, end = cfg.capsules.segments(cfg.arm.tree.link_poses(q[None]))
    g = cfg.capsules.links.index("panda_rightfinger")
    low = start[0, g] if start[0, g, 2] < end[0, g, 2] else end[0, g]
    return low, float(cfg.capsules.radius[g])


def _grid_with_cell_below(low: np.ndarray, radius: float, clearance_m: float) -> VoxelView:
    centre = low - np.array([0.0, 0.0, radius + HALF_DIAG + clearance_m])
    occ = np.zeros((5, 5, 5), dtype=np.uint8)
    occ[2, 2, 2] = 1
    return VoxelView(occ, centre - 2.5 * RES, RES, np.eye(4))


def _approaching(params: TaskControllerParams, clearance_m: float, back_blocked: bool = False):
    """A task half way through an approach from the home pose (q0) to q1 (the arm's first
    joint turned 0.4 rad), and a new map with one cell ``clearance_m`` (the kernel's
    measure) under the right finger at q1 (or, ``back_blocked``, at q0: on the way back)."""
    assert params.grab is not None
    task = GrabTask(grab_config(params.grab, params))
    names = task.cfg.arm.tree.movable_names
    q0 = np.array([params.home_joint_positions.get(n, 0.0) for n in names])
    q1 = q0.copy()
    q1[names.index("panda_joint1")] += 0.4
    low, radius = _finger_low(task, q0 if back_blocked else q1)
    vox = _grid_with_cell_below(low, radius, clearance_m)
    plan = _Plan(FAR, None, (0.0, 0.0, 0.0), [q0], [q0.copy()], [(0.0, 0.0, 0.0)],  # type: ignore[arg-type]
                 [q1.copy()], [q1.copy()])
    task._plan, task._declared, task._pre_start = plan, FAR.track_id, q0.copy()
    task._enter("approach", 4.0)
    task._traj = task._timed(4.0, [q0, q1], min_s=2.0)
    task._hold = q0.copy()
    return task, Observation(5.0, task._traj.sample(5.0), np.eye(4), FAR, "", vox), q0, q1


def test_the_guard_is_on_only_with_the_kernels_voxel_check(on) -> None:
    off = task_params(False)
    assert off.grab is not None and on.grab is not None
    assert grab_config(off.grab, off).guard_clearance_m is None
    assert grab_config(on.grab, on).guard_clearance_m == pytest.approx(
        on.grab.kernel_margin_m + 0.003, abs=1e-9)


def test_a_cell_in_the_way_sends_the_hand_back_declared_then_plans_again(on) -> None:
    task, obs, q0, q1 = _approaching(on, 0.010)
    floor = task.cfg.guard_clearance_m
    assert floor is not None
    assert task._clearance(q1, (0.0, 0.0, 0.0), obs.voxels, FAR) == pytest.approx(0.010,
                                                                                  abs=2e-4)
    task._approach(obs)
    assert task.phase == "retreat"
    assert task.records[-1].detail \
        == "the voxel map grew within 1.0 cm of the approach under way (it keeps 2.3 cm)"
    assert task._declared == FAR.track_id  # next to the object, still declared
    # It stops where it is, then goes back to where the pre-grasp motion began; no
    # command on the way comes closer to the new cell than the floor.
    assert np.allclose(task._hold, obs.q)
    traj = task._traj
    assert traj is not None and np.allclose(traj.rows[-1], q0)
    for t in np.linspace(obs.t, traj.end, 25):
        assert task._clearance(traj.sample(t), (0.0, 0.0, 0.0), obs.voxels, FAR) >= floor
    # Back at the standoff: undeclared, and planning again.
    done = Observation(traj.end + 0.1, q0.copy(), np.eye(4), FAR, "", obs.voxels)
    task._retreat(done)
    assert task.phase == "plan" and task._declared is None and task.replans == 1


def test_a_map_that_still_clears_the_floor_lets_the_approach_go_on(on) -> None:
    task, obs, _, q1 = _approaching(on, 0.0235)
    task._approach(obs)
    assert task.phase == "approach" and task._declared == FAR.track_id
    assert np.allclose(task._traj.rows[-1], q1)


def test_with_the_way_back_blocked_too_it_holds_and_aborts(on) -> None:
    task, obs, _, _ = _approaching(on, 0.010)
    # A cell under the finger where the hand is now: ahead and the way back both start
    # here, so neither clears the floor.
    low, radius = _finger_low(task, obs.q)
    here = _grid_with_cell_below(low, radius, 0.010)
    task._approach(Observation(obs.t, obs.q, np.eye(4), FAR, "", here))
    assert task.phase == "aborted" and task.outcome_kind == "no_arm_plan"
    # the least clearance ahead: just past the cell (the command of now was accepted)
    found = re.fullmatch(r"the voxel map grew within (\d\.\d) cm of the approach under "
                         r"way \(it keeps 2\.3 cm\), and so is the way back; holding",
                         task.outcome or "")
    assert found and 1.0 <= float(found.group(1)) < 2.3
    assert np.allclose(task._hold, obs.q)  # it stops where it is


def test_with_the_check_off_nothing_is_watched() -> None:
    off = task_params(False)
    task, obs, _, q1 = _approaching(off, -0.01)  # even a cell in contact ahead
    task._approach(obs)
    assert task.phase == "approach" and np.allclose(task._traj.rows[-1], q1)


def test_the_box_left_to_the_hand_is_the_kernels_the_declared_one_joined_with_now(on):
    """The kernel keeps the box it verified at the declaration in its exclusion, joined
    with the track's box now (safety/decide.py ``_exclusion_box``): a cell inside the
    declared box is the object's to the hand, even when the box now has shrunk off it."""
    task, obs, _, q1 = _approaching(on, 0.010)
    low, radius = _finger_low(task, q1)
    cell = low - np.array([0.0, 0.0, radius + HALF_DIAG + 0.010])
    task._declared_box = (cell - 0.03, cell + 0.03)
    task._approach(obs)
    assert task.phase == "approach"  # the kernel would leave that cell to the finger
    # the joined box: the declared one and the far box now
    joined = task._exclusion_as_the_kernel_has_it(FAR)
    lo = np.minimum(cell - 0.03, np.array(FAR.xyz) - np.array(FAR.extent) / 2)
    hi = np.maximum(cell + 0.03, np.array(FAR.xyz) + np.array(FAR.extent) / 2)
    assert np.allclose(joined.xyz, (lo + hi) / 2) and np.allclose(joined.extent, hi - lo)


def test_it_checks_once_per_map_and_box_not_once_per_tick(on, monkeypatch) -> None:
    """The shell wraps the same grid in a new VoxelView every tick: the watch checks again
    only when the grid's cells or the object's box change."""
    task, obs, _, _ = _approaching(on, 0.0235)
    calls = []
    least_of = task._least_of
    monkeypatch.setattr(task, "_least_of", lambda *a: calls.append(1) or least_of(*a))
    task._approach(obs)
    same = VoxelView(obs.voxels.occupancy, obs.voxels.origin, RES, np.eye(4))
    task._approach(Observation(obs.t + 0.02, obs.q, np.eye(4), FAR, "", same))
    assert len(calls) == 1 and task.phase == "approach"
    moved = dataclasses.replace(FAR, extent=(0.09, 0.08, 0.1))
    task._approach(Observation(obs.t + 0.04, obs.q, np.eye(4), moved, "", same))
    fresh = VoxelView(obs.voxels.occupancy.copy(), obs.voxels.origin, RES, np.eye(4))
    task._approach(Observation(obs.t + 0.06, obs.q, np.eye(4), moved, "", fresh))
    assert len(calls) == 3 and task.phase == "approach"
