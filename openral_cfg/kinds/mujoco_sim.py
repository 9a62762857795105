"""mujoco_sim: owns the composed MuJoCo world, steps physics, publishes joint states and
odometry TF; reads commands only from the kernel's output."""

from __future__ import annotations

import posixpath
from typing import TYPE_CHECKING, Annotated

from pydantic import Field

from openral_cfg import topics as T
from openral_cfg.contracts.params import Params, Rate, Topic
from openral_cfg.description.models import (
    RosName,
)
from openral_cfg.kinds.spec import KindSpec, Ports
from openral_cfg.resources import DEFAULT_SCENE


class SimJoint(Params):
    name: RosName
    sim_joint_name: RosName
    role: str

class MujocoSimParams(Params):
    rate_hz: Rate = 50.0  # control rate: one step() advances physics by 1/rate_hz
    physics_dt: Annotated[float, Field(gt=0, le=0.01)] = 0.002
    # Relative to the robots dir, e.g. "panda_mobile/panda_mobile.xml"; never absolute or
    # climbing out of it (a plan file is user-editable, its hash is no signature).
    robot_mjcf: Annotated[
        str, Field(pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.\-]*(/[A-Za-z0-9_][A-Za-z0-9_.\-]*)*\.xml$",
                   max_length=256)
    ]
    scene: RosName | None = DEFAULT_SCENE
    base_body: RosName
    base_frame: RosName
    odom_frame: RosName
    map_frame: RosName
    joints: tuple[SimJoint, ...]
    home_joint_positions: dict[str, float] = Field(default_factory=dict)
    start: RosName | None = None  # a named start pose of the scene (None: its default)
    # The only topic whose commands reach the actuators; the plan shows it explicitly.
    command_topic: Topic = T.KERNEL_COMMAND
    joint_states_topic: Topic = T.JOINT_STATES


if TYPE_CHECKING:
    from openral_cfg.contracts.options import LaunchOptions
    from openral_cfg.description.models import RobotDescription
    from openral_cfg.kinds.spec import NodeInputs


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


def has_sim(description: RobotDescription, options: LaunchOptions) -> bool:
    """A robot with a `sim:` block runs on MuJoCo: the simulator and its sensor bridge."""
    return description.sim is not None


KIND = KindSpec(
    name="mujoco_sim", params=MujocoSimParams, presence=has_sim,
    added_by="a `sim:` block in robot.yaml",
    build=build, ports=ports,
    runtime="openral_cfg.components.mujoco_sim:MujocoSim",
)
