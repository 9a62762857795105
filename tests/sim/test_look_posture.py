"""The search's estimate of how much of a camera's image the arm hides (task/views.py)
against MuJoCo's own rendering of the robot's pixels, for the detection camera and the
depth camera, at home, in the carry posture and at look targets over the footprint."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from conftest import ROBOTS, SCENES, main_plan

from openral_cfg.components.mujoco_sim import index_joints
from openral_cfg.components.sim_sensor_bridge import optical_poses
from openral_cfg.components.task_controller import grab_config
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.geometry import Pinhole
from openral_cfg.kinds.mujoco_sim import MujocoSimParams
from openral_cfg.kinds.task_controller import TaskControllerParams
from openral_cfg.sim.offscreen import OffscreenRenderer
from openral_cfg.sim.world import compose
from openral_cfg.task.ik import look_rotation, solve_ik
from openral_cfg.task.views import ViewCamera, hidden_fraction

pytestmark = pytest.mark.sim

# The robot.yaml sensors' MJCF cameras (the bridge renders them by these names).
MJCF = {"agentview_left": "robot0_agentview_left", "front_depth": "robot0_front_depth"}


def test_the_hidden_share_estimated_from_capsules_matches_the_rendered_robot_pixels() -> None:
    plan = main_plan(LaunchOptions(enable_octomap=True, enable_object_detector=True,
                                   grab="mug"))
    sim_node, ctl_node = plan.component("mujoco_sim"), plan.component("task_controller")
    assert sim_node is not None and ctl_node is not None
    sim, ctl = sim_node.typed(MujocoSimParams), ctl_node.typed(TaskControllerParams)
    assert ctl.grab is not None
    assert [c.sensor_id for c in ctl.grab.view_cameras] == ["agentview_left", "front_depth"]
    cfg = grab_config(ctl.grab, ctl)
    world = compose(SCENES / "kitchen.yaml", ROBOTS / sim.robot_mjcf, "panda_mobile")
    m, d = world.model, world.data
    joints = index_joints(world, sim)
    names = cfg.arm.tree.movable_names
    home = np.array([ctl.home_joint_positions.get(n, 0.0) for n in names])

    def pose(q: np.ndarray) -> None:
        for n, v in zip(names, q, strict=True):
            d.qpos[joints.qpos_adr[joints.names.index(n)]] = v
        mujoco.mj_forward(m, d)

    pose(home)
    base = world.body_id(sim.base_body)
    cams = [(ViewCamera(c.sensor_id, optical_poses(world, base, np.array([
        world.camera_id(MJCF[c.sensor_id])]))[0], Pinhole.of(c.intrinsics)),
        world.camera_id(MJCF[c.sensor_id])) for c in ctl.grab.view_cameras]
    m.vis.global_.offwidth = max(m.vis.global_.offwidth, 320)
    m.vis.global_.offheight = max(m.vis.global_.offheight, 240)
    renderers = {(v.k.width, v.k.height): OffscreenRenderer(m, v.k.width, v.k.height)
                 for v, _ in cams}
    robot = np.zeros(m.ngeom + 1, dtype=bool)  # [-1]: background
    robot[world.robot_geom_ids] = True
    edges = cfg.arm.tree.edges_to(sorted(set(cfg.capsules.links)))
    down = look_rotation(np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0]))
    postures = {"home": home}
    for tcp in [cfg.carry_tcp_base, (-0.23, 0.35, 1.05), (0.0, -0.3, 1.05), (0.15, 0.3, 1.05)]:
        t = np.eye(4)
        t[:3, :3], t[:3, 3] = down, tcp
        r = solve_ik(cfg.arm, t, home)
        assert r.ok, tcp
        postures[str(tcp)] = r.q
    seen: dict[str, list[tuple[float, float]]] = {}
    try:
        for name, q in postures.items():
            pose(q)
            a, b = cfg.capsules.segments(cfg.arm.tree.link_poses(q[None], edges))
            seen[name] = []
            for v, cam_id in cams:
                ids = renderers[(v.k.width, v.k.height)].geom_ids(d, cam_id)
                seen[name].append((float(robot[ids].mean()),
                                   hidden_fraction(a[0], b[0], cfg.capsules.radius, v)))
    finally:
        for r in renderers.values():
            r.close()
    for name, per_cam in seen.items():
        for rendered, estimated in per_cam:
            # The capsules enclose the arm's geoms (a little more than them); the rendered
            # share also holds the base's own pixels (~1.5 % of the depth image).
            assert abs(estimated - rendered) <= 0.4 * rendered + 0.015, (name, per_cam)
    carry, left = seen[str(cfg.carry_tcp_base)], seen["(-0.23, 0.35, 1.05)"]
    for (r_carry, e_carry), (r_left, e_left) in zip(carry, left, strict=True):
        assert r_left < r_carry / 3 and e_left < e_carry / 3, (carry, left)
