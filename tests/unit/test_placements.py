"""The placement sampler of `openral bench grab --placements` (bench/placements.py).

The kept poses are checked against the scene with MuJoCo's own geometry, not the
sampler's rectangles: the moved scene is written out and compiled, and the placed
object's geoms must lie over the support's face and keep MARGIN_M (mj_geomDistance) from
every geom standing above the face and from every other object. Rejections are built
to fail for one stated reason each."""

from __future__ import annotations

import dataclasses
import functools
import math
import re
from pathlib import Path

import mujoco
import numpy as np
import pytest

from openral_cfg.bench import placements as pl
from openral_cfg.compose import compile_robot
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.description.scene import load_scene

ROOT = Path(__file__).resolve().parents[2]
SCENES = ROOT / "scenes"


@functools.cache
def checker(start: str | None = None) -> pl.Checker:
    options = LaunchOptions(enable_octomap=True, enable_object_detector=True, grab="mug",
                            start=start)
    compiled = compile_robot("panda_mobile", ROOT / "robots", options, scenes_dir=SCENES)
    assert compiled.plan is not None
    return pl.Checker(pl.load_layout(SCENES / "kitchen.yaml"),
                      pl.ReachModel.from_plan(compiled.plan, ROOT / "robots", SCENES))


@functools.cache
def mug_sample() -> pl.Sampled:
    return pl.sample(checker(), "mug", 4, 7)


def test_the_kitchen_supports_are_its_named_tops_at_their_top_faces() -> None:
    layout = checker().layout
    assert {s.name: s.top_z for s in layout.supports} == pytest.approx({
        "counter_back_top": 0.90, "counter_back_top2": 0.90, "counter_side_top": 0.90,
        "island_top": 0.90})
    island = layout.support("island_top")
    assert island.face.centre == pytest.approx((-0.2, -0.8))
    assert island.face.half == pytest.approx((0.55, 0.55))


def test_the_sampler_is_deterministic_for_a_seed() -> None:
    again = pl.sample(checker(), "mug", 4, 7)
    assert again.kept == mug_sample().kept and again.rejected == mug_sample().rejected
    assert len(again.kept) == 4
    other = pl.sample(checker(), "mug", 4, 8)
    assert other.kept != again.kept


def _placed_model(tmp: Path, body: str, p: pl.Placement) -> mujoco.MjModel:
    scenes = pl.write_scene(SCENES, tmp / "scenes", "kitchen", body, p)
    return mujoco.MjModel.from_xml_path(str(scenes / load_scene(scenes / "kitchen.yaml").mjcf))


@pytest.mark.parametrize("k", range(4))
def test_every_kept_pose_lies_on_a_top_inside_its_face_and_clear_by_the_margin(
        tmp_path: Path, k: int) -> None:
    p = mug_sample().kept[k]
    layout = checker().layout
    sup = layout.support(p.support)
    m = _placed_model(tmp_path, "obj_mug", p)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "obj_mug")
    assert d.xpos[body] == pytest.approx([p.x, p.y, p.z], abs=1e-6)
    assert math.atan2(d.xmat[body][3], d.xmat[body][0]) == pytest.approx(p.yaw, abs=1e-6)
    mine = [g for g in range(m.ngeom) if m.geom_bodyid[g] == body]
    # Over the face: every geom's lowest point 0.5 mm above the top, its box inside the face.
    for g in mine:
        lo = d.geom_xpos[g] - _aabb_half(m, d, g)
        hi = d.geom_xpos[g] + _aabb_half(m, d, g)
        assert lo[2] >= sup.top_z + pl.REST_GAP_M - 1e-6
        face = sup.face
        assert face.centre[0] - face.half[0] <= lo[0] and hi[0] <= face.centre[0] + face.half[0]
        assert face.centre[1] - face.half[1] <= lo[1] and hi[1] <= face.centre[1] + face.half[1]
    # Clear: MuJoCo's distance to every static geom standing above the face and to every
    # other object's geoms is at least the margin.
    others = [g for g in range(m.ngeom) if m.geom_bodyid[g] != body
              and m.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE
              and d.geom_xpos[g][2] + _aabb_half(m, d, g)[2] > sup.top_z + 1e-6]
    assert others
    fromto = np.zeros(6)
    for g in mine:
        for h in others:
            dist = mujoco.mj_geomDistance(m, d, g, h, 1.0, fromto)
            assert dist >= pl.MARGIN_M - 1e-6, (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, h),
                                                dist)


def _aabb_half(m: mujoco.MjModel, d: mujoco.MjData, g: int) -> np.ndarray:
    """A geom's world axis-aligned half extents from MuJoCo's own local box."""
    rot = d.geom_xmat[g].reshape(3, 3)
    centre, half = m.geom_aabb[g][:3], m.geom_aabb[g][3:]
    assert np.allclose(centre, 0.0)
    return np.abs(rot) @ half


def test_a_kept_pose_has_a_free_base_pose_with_a_path_that_reaches_it() -> None:
    c = checker()
    for p in mug_sample().kept:
        assert c.reach.footprint.free(c.floor, *p.base)
        assert pl.plan_base_path(c.floor, c.reach.footprint, c.reach.start, p.base) is not None


def test_the_floor_map_holds_the_counter_and_not_the_open_floor() -> None:
    c = checker()
    fm = c.floor

    def occupied(x: float, y: float) -> bool:
        i, j = np.floor((np.array([x, y]) - fm.origin_xy) / fm.resolution).astype(int)
        return bool(fm.occupied[i, j])

    assert occupied(1.42, 0.0) and occupied(-0.2, -0.8) and occupied(-0.65, 1.65)
    # 1.375 is the centre of the cell [1.35, 1.40] whose side the counter's face is: filled,
    # as OctoMap fills it; the next one toward the robot is not.
    assert occupied(1.375, 0.0) and not occupied(1.325, 0.0)
    assert not occupied(0.5, 0.0) and not occupied(0.5, -0.8)


def test_a_pose_on_the_stove_is_rejected_for_the_stove() -> None:
    v = checker().check("mug", "counter_back_top", 1.70, 1.00, 0.0)
    assert (v.placement, v.reason, v.detail) == (None, "fixture", "stove")


def test_a_pose_on_the_can_is_rejected_for_the_can() -> None:
    can = checker().layout.objects["can"]
    v = checker().check("mug", "counter_back_top", can.home[0], can.home[1] + 0.05, 0.0)
    assert (v.placement, v.reason, v.detail) == (None, "object", "can")


def test_a_pose_under_the_arms_home_pose_is_rejected_for_the_robot(tmp_path: Path) -> None:
    """The bottle drawn at (1.458, -0.001) on the back counter: the arm at home stands
    there (a bench run knocked it off the counter at t = 0). Rejected for the robot, with
    the overlap; in MuJoCo, with the robot composed at its start and at home, its geoms
    indeed touch the bottle there. 20 cm deeper on the counter the pose is not the
    robot's to reject."""
    yaw = math.radians(-3.74)
    v = checker().check("bottle", "counter_back_top", 1.4582, -0.0006, yaw)
    assert (v.placement, v.reason) == (None, "robot")
    assert re.fullmatch(r"overlaps the robot at its start by \d+\.\d cm", v.detail), v.detail
    deeper = checker().check("bottle", "counter_back_top", 1.6582, -0.0006, yaw)
    assert deeper.reason != "robot"
    from openral_cfg.components.mujoco_sim import index_joints
    from openral_cfg.kinds.mujoco_sim import MujocoSimParams
    from openral_cfg.sim.world import compose

    options = LaunchOptions(enable_octomap=True, enable_object_detector=True, grab="bottle")
    plan = compile_robot("panda_mobile", ROOT / "robots", options, scenes_dir=SCENES).plan
    assert plan is not None
    node = plan.component("mujoco_sim")
    assert node is not None
    sim = node.typed(MujocoSimParams)
    placed = pl.Placement("bottle", "counter_back_top", 1.4582, -0.0006,
                          checker().layout.objects["bottle"].body_z(0.9), yaw, (0, 0, 0))
    scenes = pl.write_scene(SCENES, tmp_path / "scenes", "kitchen", "obj_bottle", placed)
    world = compose(scenes / "kitchen.yaml", ROOT / "robots" / sim.robot_mjcf, "panda_mobile")
    m, d = world.model, world.data
    joints = index_joints(world, sim)  # as mujoco_sim sets home at its start
    for name, value in sim.home_joint_positions.items():
        d.qpos[joints.qpos_adr[joints.names.index(name)]] = value
    mujoco.mj_forward(m, d)
    bottle = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "obj_bottle")
    fromto = np.zeros(6)
    least = min(mujoco.mj_geomDistance(m, d, g, int(h), 1.0, fromto)
                for g in range(m.ngeom) if m.geom_bodyid[g] == bottle
                for h in world.robot_geom_ids)
    assert least < 0.0  # in contact at t = 0


def test_a_pose_hanging_over_the_edge_is_off_the_support() -> None:
    v = checker().check("mug", "counter_back_top", 1.41, 0.0, 0.0)
    assert (v.placement, v.reason) == (None, "off_support")


def _counts(detail: str) -> tuple[int, ...]:
    return tuple(int(n) for n in re.findall(r"(\d+) (?:free|at a|within|reached)", detail))


def test_a_pose_clear_of_everything_but_too_deep_for_the_arm_is_out_of_reach() -> None:
    """With the base free to turn (started in the open), the banana (3.6 cm tall) on the
    side counter: 30 cm deep it is reached facing the counter; 40 cm deep the IK reaches
    no grasp from the free standoffs within the reach bound; 50 cm deep no standoff is
    free at all (the standoffs near enough cover the cell the counter's face fills)."""
    c = checker()
    open_start = pl.Checker(c.layout, dataclasses.replace(c.reach, start=(0.7, 0.5, 0.0)))
    near = open_start.check("banana", "counter_side_top", 0.6, 1.7, 0.0)
    assert near.placement is not None and near.placement.base[2] == pytest.approx(math.pi / 2)
    deeper = open_start.check("banana", "counter_side_top", 0.6, 1.8, 0.0)
    assert (deeper.placement, deeper.reason) == (None, "out_of_reach")
    free, turn, bound, ik = _counts(deeper.detail)
    assert free > 0 and turn == free and bound == free and ik == 0, deeper.detail
    deepest = open_start.check("banana", "counter_side_top", 0.6, 1.9, 0.0)
    assert (deepest.placement, deepest.reason) == (None, "out_of_reach")
    free, turn, bound, ik = _counts(deepest.detail)
    assert free == 0, deepest.detail


def test_from_the_kitchens_start_the_base_turns_to_no_other_heading() -> None:
    """The default start is inside the counter's margin: the base backs out straight and
    its grown footprint then sweeps the counter in any turn (the task's plan_base_path
    turns first). So a reachable pose facing another way is out of reach from there."""
    c = checker()
    assert c.turns_to(0.0)
    assert not any(c.turns_to(2 * math.pi * k / 16) for k in range(1, 16))
    v = c.check("banana", "counter_side_top", 0.6, 1.7, 0.0)
    assert (v.placement, v.reason) == (None, "out_of_reach")
    free, turn, _, _ = _counts(v.detail)
    assert free > 0 and turn == 0, v.detail


def test_the_rectangle_overlap_is_exact_at_the_boundary() -> None:
    a = pl.Rect((0.0, 0.0), (1.0, 1.0)).corners()
    touching = pl.Rect((2.0, 0.0), (1.0, 1.0)).corners()
    apart = pl.Rect((2.0 + 1e-6, 0.0), (1.0, 1.0)).corners()
    diamond = pl.Rect((1.9, 0.0), (1.0, 1.0), math.pi / 4).corners()  # a corner at x 0.49
    assert pl.overlap(a, touching) and not pl.overlap(a, touching, touching=False)
    assert not pl.overlap(a, apart)
    assert pl.overlap(a, diamond) and pl.overlap(diamond, a)
    assert not pl.overlap(a, pl.Rect((2.5, 0.0), (1.0, 1.0), math.pi / 4).corners())
    # Their boxes overlap, the shapes do not: the diagonal separates them.
    assert not pl.overlap(a, pl.Rect((2.2, 2.2), (1.0, 1.0), math.pi / 4).corners())
