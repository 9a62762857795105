"""mujoco_sim: joint states, odometry TF, and commands from the kernel topic only."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
from conftest import (
    FIXTURE_ROBOTS,
    FIXTURE_SCENES,
    ROBOTS,
    SCENES,
    Harness,
    compile_robot,
    start_harness,
)

from openral_cfg.compiler.plan import RuntimePlan
from openral_cfg.components.mujoco_sim import MujocoSim
from openral_cfg.contracts.messages import JointCommand, JointState
from openral_cfg.kinds.mujoco_sim import MujocoSimParams


@pytest.fixture(scope="module")
def kitchen(kitchen_sim_plan: RuntimePlan) -> Iterator[Harness]:
    h = start_harness(kitchen_sim_plan, ROBOTS, SCENES)
    yield h
    h.executor.close()


@pytest.fixture(scope="module")
def fixture_plan() -> RuntimePlan:
    return compile_robot(FIXTURE_ROBOTS, "two_cam_sim", "two_cam_room", kinds=("mujoco_sim",))


def _sim(h: Harness) -> MujocoSim:
    sim = h.executor.component("mujoco_sim")
    assert isinstance(sim, MujocoSim)
    return sim


def _params(plan: RuntimePlan) -> MujocoSimParams:
    node = plan.component("mujoco_sim")
    assert node is not None
    return node.typed(MujocoSimParams)


def _command(names: tuple[str, ...], positions: list[float]) -> JointCommand:
    return JointCommand(stamp=0.0, names=names, positions=np.array(positions), source="test")


def test_joint_states_use_robot_yaml_names_and_start_at_home(kitchen: Harness) -> None:
    p = _params(kitchen.plan)
    state: JointState = kitchen.run_until(p.joint_states_topic)
    assert state.names == tuple(j.name for j in p.joints)
    assert {"mobilebase0_joint_mobile_forward", "mobilebase0_joint_mobile_yaw",
            "panda_joint1"} <= set(state.names)
    got = dict(zip(state.names, state.positions, strict=True))
    for name, value in p.home_joint_positions.items():
        assert got[name] == pytest.approx(value, abs=2e-2), name
    assert state.positions.shape == state.velocities.shape == (len(state.names),)


def test_odometry_tf_follows_the_base_body(kitchen: Harness) -> None:
    p, world = _params(kitchen.plan), kitchen.world
    kitchen.executor.run(0.1)
    t = kitchen.executor.sim_time
    np.testing.assert_allclose(kitchen.ctx.tf.lookup(p.map_frame, p.odom_frame, t), np.eye(4))
    # Against MuJoCo's own state, not the function that published it: the base body's
    # position and its quaternion (w, x, y, z), turned into a rotation here.
    body = world.body_id(p.base_body)
    w, x, y, z = world.data.xquat[body]
    rot = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                    [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                    [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    odom_base = kitchen.ctx.tf.lookup(p.odom_frame, p.base_frame, t)
    np.testing.assert_allclose(odom_base[:3, :3], rot, atol=1e-9)
    np.testing.assert_allclose(odom_base[:3, 3], world.data.xpos[body], atol=1e-12)
    start = world.scene.start_for("panda_mobile")
    # The base stands where the scene starts it, heading its start yaw (+ the yaw joint).
    yaw_joint = world.joint_id(next(j.sim_joint_name for j in p.joints
                                    if j.name == "mobilebase0_joint_mobile_yaw"))
    yaw = np.radians(start.yaw_deg) + world.data.qpos[world.model.jnt_qposadr[yaw_joint]]
    assert np.arctan2(odom_base[1, 0], odom_base[0, 0]) == pytest.approx(
        np.arctan2(np.sin(yaw), np.cos(yaw)), abs=1e-6)
    assert kitchen.ctx.tf.lookup(p.map_frame, p.base_frame, t)[:2, 3] == pytest.approx(
        start.xyz[:2], abs=0.02)
    assert world.data.time == pytest.approx(t, abs=1e-9)  # physics is at the sim clock


def test_only_the_command_topic_reaches_the_actuators(kitchen: Harness) -> None:
    p, sim = _params(kitchen.plan), _sim(kitchen)
    slot = sim.joints.names.index("panda_joint1")
    q0 = float(kitchen.world.data.qpos[sim.joints.qpos_adr[slot]])
    for topic in ("/openral/task/joint_command", "/openral/some/other_command"):
        assert topic != p.command_topic
        kitchen.ctx.bus.publish(topic, _command(("panda_joint1",), [q0 + 0.4]))
    kitchen.executor.run(0.5)
    assert kitchen.world.data.qpos[sim.joints.qpos_adr[slot]] == pytest.approx(q0, abs=0.01)
    kitchen.ctx.bus.publish(p.command_topic, _command(("panda_joint1",), [q0 + 0.4]))
    kitchen.executor.run(1.0)
    assert kitchen.world.data.qpos[sim.joints.qpos_adr[slot]] == pytest.approx(q0 + 0.4, abs=0.05)


def test_base_commands_move_base_link(fixture_plan: RuntimePlan) -> None:
    h = start_harness(fixture_plan, FIXTURE_ROBOTS, FIXTURE_SCENES)
    p = _params(fixture_plan)
    h.ctx.bus.publish(p.command_topic, _command(("base_x", "base_yaw"), [0.3, 0.2]))
    assert h.executor.run(2.0).ok
    t = h.ctx.tf.lookup("odom", "base_link", h.executor.sim_time)
    assert t[0, 3] == pytest.approx(0.3, abs=0.02)
    assert np.arctan2(t[1, 0], t[0, 0]) == pytest.approx(0.2, abs=0.02)
    state = h.subs[p.joint_states_topic].drain()[-1]
    assert dict(zip(state.names, state.positions, strict=True))["tool_lift"] == pytest.approx(
        0.3, abs=0.02)  # home position, held by its servo
    h.executor.close()


def test_command_for_an_unknown_joint_is_a_fault_not_ignored(fixture_plan: RuntimePlan) -> None:
    h = start_harness(fixture_plan, FIXTURE_ROBOTS, FIXTURE_SCENES)
    h.ctx.bus.publish(_params(fixture_plan).command_topic, _command(("elbow",), [1.0]))
    result = h.executor.run(1.0)
    assert result.fault is not None and result.fault.component_name == "mujoco_sim"
    assert "elbow" in str(result.fault.exception)


def test_ground_truth_is_the_geometric_centre(fixture_plan: RuntimePlan) -> None:
    h = start_harness(fixture_plan, FIXTURE_ROBOTS, FIXTURE_SCENES)
    truth, world = h.world.ground_truth(), h.world
    assert set(truth) == {"ball", "cube", "crate"}
    np.testing.assert_allclose(truth["ball"], world.data.xpos[world.objects["ball"]])
    assert all(not world.robot_body_mask[b] for b in world.objects.values())
    h.executor.close()
