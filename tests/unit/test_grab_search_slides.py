"""The search's sideways slides (issue 17, part 1): after the first view, the base slides
to each of ``search_slides_m`` beside where the search began, with a free footprint on
the base planner's map, and goes back there first, without a view, when a slide's goal is
outside the voxel grid (the grid follows the base)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from grab_fixtures import task_params

from openral_cfg.components.task_controller import grab_config
from openral_cfg.task.grab import GrabTask, Observation, SearchView, VoxelView, _pose_matrix

RES = 0.05
START = (0.8, 0.0, 0.0)  # the kitchen's clear start
CELLS = (48, 48, 40)  # 2.4 m across, as the voxel bridge's grid around the base


def _grid(centre_xy: tuple[float, float], walls: list[tuple[float, float]] = (),
          cells_up: tuple[int, int] = (6, 20)) -> VoxelView:
    """An empty 2.4 m grid centred on ``centre_xy``, with a column of occupied cells at
    each of ``walls`` (x, y; map), 0.3–1.0 m up unless ``cells_up`` says otherwise."""
    occ = np.zeros(CELLS, dtype=np.uint8)
    origin = np.array([centre_xy[0] - 1.2, centre_xy[1] - 1.2, 0.0])
    for x, y in walls:
        i, j = int((x - origin[0]) / RES), int((y - origin[1]) / RES)
        occ[i, j, cells_up[0]:cells_up[1]] = 1
    return VoxelView(occ, origin, RES, np.eye(4))


def _task() -> tuple[GrabTask, np.ndarray]:
    params = task_params(False)
    assert params.grab is not None
    task = GrabTask(grab_config(params.grab, params))
    q = np.array([params.home_joint_positions.get(n, 0.0)
                  for n in task.cfg.arm.tree.movable_names])
    task._map_from_origin = _pose_matrix(START) @ np.linalg.inv(task._base_from_origin(q))
    task._hold = q.copy()
    task.phase = "search"
    task.views = [SearchView(0.0, START, "look")]
    return task, q


def _at(task: GrabTask, q: np.ndarray, pose: tuple[float, float, float], t: float,
        vox: VoxelView) -> Observation:
    """The robot standing at ``pose`` (its last command reached)."""
    q = q.copy()
    q[list(task.cfg.base_cols)] = task._base_joints(pose)
    task._hold = q.copy()
    return Observation(t, q, _pose_matrix(pose), None, "nothing yet", vox)


def test_the_slides_go_left_then_right_and_back_through_where_the_search_began():
    task, q = _task()
    assert task.cfg.search_slides_m == (0.7, -0.7, -1.4)
    # The first slide: 0.7 m to the left, at the start's x (its footprint is free there).
    task._search_failed(_at(task, q, START, 6.0, _grid(START[:2])))
    assert task.phase == "search" and len(task.views) == 2
    v = task.views[-1]
    assert v.base == pytest.approx((0.8, 0.7, 0.0), abs=1e-9)
    assert v.detail == "the base 0.70 m to the left" and v.arm == "look"
    end = task._traj.rows[-1]
    assert end[list(task.cfg.base_cols)] == pytest.approx(task._base_joints((0.8, 0.7, 0.0)))
    # The arm is held as it is on the way.
    arm = [c for c in range(len(q)) if c not in task.cfg.base_cols]
    assert all(np.array_equal(r[arm], q[arm]) for r in task._traj.rows)
    # From there the grid (around the base) does not reach 0.7 m to the right of the
    # start: back where the search began first, not a view.
    here = (0.8, 0.7, 0.0)
    task._search_failed(_at(task, q, here, 12.0, _grid(here[:2])))
    assert task._transit and len(task.views) == 2
    assert task._traj.rows[-1][list(task.cfg.base_cols)] == pytest.approx(
        task._base_joints(START))
    # Arrived: on to the slide at once, no wait.
    obs = _at(task, q, START, task._traj.end + 0.1, _grid(START[:2]))
    obs.q[:] = task._traj.rows[-1]
    task._search(obs)
    assert not task._transit and len(task.views) == 3
    assert task.views[-1].base == pytest.approx((0.8, -0.7, 0.0), abs=1e-9)
    assert task.views[-1].detail == "the base 0.70 m to the right"


def test_a_slide_backs_off_as_little_as_a_free_footprint_needs_and_skips_a_blocked_one():
    task, q = _task()
    fp = task.cfg.footprint
    # A low post (0.1-0.25 m up: below the arm) 0.7 m to the left, 4 cm inside the
    # planning footprint's front edge there: the slide stands back in 5 cm steps until
    # the footprint is clear of it.
    post_x = START[0] + fp.max_xy[0] + fp.margin + RES * math.sqrt(0.5) - 0.04
    vox = _grid(START[:2], [(post_x, 0.7)], cells_up=(2, 5))
    task._search_failed(_at(task, q, START, 6.0, vox))
    got = task.views[-1].base
    assert got[1] == pytest.approx(0.7, abs=1e-9) and got[0] < START[0]
    back = START[0] - got[0]
    assert back == pytest.approx(round(back / 0.05) * 0.05, abs=1e-9)  # a 5 cm step
    # One step less would not have been free.
    from openral_cfg.task.navigation import for_planning, obstacle_map
    omap = obstacle_map(vox.occupancy, vox.origin, RES, vox.map_from_grid,
                        *task.cfg.obstacle_band)
    plan_fp = for_planning(fp, RES)
    assert plan_fp.free(omap, *got)
    assert not plan_fp.free(omap, got[0] + 0.05, got[1], 0.0)
    # Every slide blocked at every back-off (a wall of posts along both sides): no
    # view, and the search ends with the one it has.
    task, q = _task()
    walls = [(x, y) for x in np.arange(0.2, 1.6, RES) for y in (0.7, -0.7)]
    task._search_failed(_at(task, q, START, 6.0, _grid(START[:2], walls)))
    assert task.phase == "aborted" and task.outcome_kind == "not_found"
    assert task.outcome.startswith("not found after 1 view: the label 'mug' was never "
                                   "detected")
    assert len(task.views) == 1 and task._slides_tried == 3
