"""task_controller: holds home, plays a timed script, or runs the grab task (``--grab``);
its commands go to the kernel."""

from __future__ import annotations

from typing import TYPE_CHECKING

from openral_cfg import topics as T
from openral_cfg.compiler.params import GrabSpec, TaskControllerParams
from openral_cfg.compiler.posture import hand_links
from openral_cfg.kinds.spec import KindSpec, Ports

if TYPE_CHECKING:
    from openral_cfg.compiler.graph import NodeInputs


def grab_spec(inputs: NodeInputs) -> GrabSpec | None:
    """The grab task's inputs, iff --grab was given (compile.py has rejected a robot or a
    flag set the task cannot run with)."""
    d, o, posture = inputs.description, inputs.options, inputs.posture
    if o.grab is None:
        return None
    grip = [j for j in d.joints if j.role == "gripper"]
    tcp_link = grip[0].parent_link
    depth = max(j.origin_xyz[2] for j in grip)
    return GrabSpec(
        label=o.grab,
        base_frame=d.base_frame,
        map_frame=d.map_frame,
        joints=d.joints,
        collision_geometry=d.collision_geometry,
        hand_links=hand_links(d.joints),
        tcp_link=tcp_link,
        # The pads' centre: past the finger joints' origin by the finger half length
        # (TaskControllerParams.finger_half_length_m's default).
        tcp_offset_xyz=(0.0, 0.0, round(depth + 0.027, 6)),
        gripper_max_opening_m=sum((j.position_limits or (0.0, 0.0))[1] for j in grip),
        speed_fraction=round(0.8 * posture.max_joint_speed_factor, 6),
        voxel_clearance_m=round(posture.world_voxel_margin_m + 0.01, 6),
        kernel_margin_m=posture.world_voxel_margin_m,
        grasp_lift_allowance_m=posture.grasp_lift_allowance_m,
        objects_topic=T.WORLD_OBJECTS,
        voxels_topic=T.WORLD_VOXELS,
        # The declaration exists only for a kernel that reads it (the grasp exclusion).
        grasp_topic=T.GRASP if posture.grasp_exclusion else None,
    )


def build(inputs: NodeInputs) -> TaskControllerParams:
    d = inputs.description
    return TaskControllerParams(
        home_joint_positions=dict(d.sim.home_joint_positions) if d.sim else {},
        grab=grab_spec(inputs),
    )


def ports(p: TaskControllerParams) -> Ports:
    pubs: tuple[T.Port, ...] = ((p.command_topic, T.JOINT_TRAJECTORY_MSG),)
    subs: tuple[T.Port, ...] = ((p.joint_states_topic, T.JOINT_STATE_MSG),)
    g = p.grab
    if g is not None:
        # The grab task works from what the robot perceives: world_state's tracks, the
        # voxel map and TF; never the simulator.
        if g.grasp_topic is not None:
            pubs += ((g.grasp_topic, T.GRASP_DECLARATION_MSG),)
        subs += ((g.objects_topic, T.WORLD_OBJECTS_MSG), (g.voxels_topic, T.VOXEL_GRID_MSG),
                 *T.TF_IN)
    return pubs, subs


KIND = KindSpec(
    name="task_controller", params=TaskControllerParams, present=lambda inputs: True,
    build=build, ports=ports,
    runtime="openral_cfg.runtime.components.task_controller:TaskController",
)
