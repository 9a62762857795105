"""task_controller: holds home or plays a timed script; its commands go to the kernel."""

from __future__ import annotations

from typing import TYPE_CHECKING

from openral_cfg import topics as T
from openral_cfg.compiler.params import TaskControllerParams
from openral_cfg.kinds.spec import KindSpec, Ports

if TYPE_CHECKING:
    from openral_cfg.compiler.graph import NodeInputs


def build(inputs: NodeInputs) -> TaskControllerParams:
    d = inputs.description
    return TaskControllerParams(
        home_joint_positions=dict(d.sim.home_joint_positions) if d.sim else {},
    )


def ports(p: TaskControllerParams) -> Ports:
    return ((p.command_topic, T.JOINT_TRAJECTORY_MSG),), (
        (p.joint_states_topic, T.JOINT_STATE_MSG),)


KIND = KindSpec(
    name="task_controller", params=TaskControllerParams, present=lambda inputs: True,
    build=build, ports=ports,
    runtime="openral_cfg.runtime.components.task_controller:TaskController",
)
