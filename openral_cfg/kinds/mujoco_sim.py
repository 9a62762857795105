"""mujoco_sim: owns the composed MuJoCo world, steps physics, publishes joint states and
odometry TF; reads commands only from the kernel's output."""

from __future__ import annotations

import posixpath
from typing import TYPE_CHECKING

from openral_cfg import topics as T
from openral_cfg.compiler.params import MujocoSimParams, SimJoint
from openral_cfg.kinds.spec import KindSpec, Ports

if TYPE_CHECKING:
    from openral_cfg.compiler.graph import NodeInputs


def build(inputs: NodeInputs) -> MujocoSimParams:
    d = inputs.description
    assert d.sim is not None
    robot_dir = posixpath.dirname(inputs.path)
    return MujocoSimParams(
        robot_mjcf=posixpath.normpath(posixpath.join(robot_dir, d.sim.mjcf)),
        scene=inputs.options.scene,
        base_body=d.sim.base_body,
        base_frame=d.base_frame,
        odom_frame=d.odom_frame,
        map_frame=d.map_frame,
        joints=tuple(
            SimJoint(name=j.name, sim_joint_name=j.sim_joint_name, role=j.role)
            for j in d.joints
            if j.movable and j.sim_joint_name is not None
        ),
        home_joint_positions=dict(d.sim.home_joint_positions),
        start=inputs.options.start,
    )


def ports(p: MujocoSimParams) -> Ports:
    # map -> odom is fixed: /tf_static; odom -> base_link moves: /tf.
    return ((p.joint_states_topic, T.JOINT_STATE_MSG), (T.TF, T.TF_MSG),
            (T.TF_STATIC, T.TF_MSG)), ((p.command_topic, T.JOINT_TRAJECTORY_MSG),)


KIND = KindSpec(
    name="mujoco_sim", params=MujocoSimParams,
    present=lambda inputs: inputs.description.sim is not None,
    build=build, ports=ports,
    runtime="openral_cfg.runtime.components.mujoco_sim:MujocoSim",
)
