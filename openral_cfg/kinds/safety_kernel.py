"""safety_kernel: the only path from a task command to the actuators (always present)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from openral_cfg import topics as T
from openral_cfg.kinds.spec import KindSpec, Ports, always
from openral_cfg.safety.params import SafetyKernelParams

if TYPE_CHECKING:
    from openral_cfg.kinds.spec import NodeInputs


def build(inputs: NodeInputs) -> SafetyKernelParams:
    d = inputs.description
    grasp = inputs.posture.grasp_exclusion
    return SafetyKernelParams(
        posture=inputs.posture,
        base_frame=d.base_frame,
        map_frame=d.map_frame,
        joints=d.joints,
        collision_geometry=d.collision_geometry,
        allowed_collision_pairs=d.allowed_collision_pairs,
        # Subscribed only when the check runs: with the check off the kernel is exactly the
        # baseline and has no voxel input at all.
        voxels_topic=T.WORLD_VOXELS if inputs.posture.world_voxel_enabled else None,
        # Subscribed only with the grasp exclusion (HZ-012): the controller's declaration
        # and world_state's tracks, against which the kernel verifies it.
        grasp_topic=T.GRASP if grasp else None,
        objects_topic=T.WORLD_OBJECTS if grasp else None,
    )


def ports(p: SafetyKernelParams) -> Ports:
    # The voxel input exists only when the check runs: with it off, the kernel is exactly
    # the baseline kernel, not one that reads voxels and ignores them.
    voxels: tuple[T.Port, ...] = ((p.voxels_topic, T.VOXEL_GRID_MSG),) \
        if p.voxels_topic is not None else ()
    grasp: tuple[T.Port, ...] = ()
    if p.grasp_topic is not None:
        grasp += ((p.grasp_topic, T.GRASP_DECLARATION_MSG),)
    if p.objects_topic is not None:
        grasp += ((p.objects_topic, T.WORLD_OBJECTS_MSG),)
    inputs = ((p.joint_states_topic, T.JOINT_STATE_MSG),
              (p.command_in_topic, T.JOINT_TRAJECTORY_MSG), *T.TF_IN, *voxels, *grasp)
    return ((p.command_out_topic, T.JOINT_TRAJECTORY_MSG),
            (p.status_topic, T.DIAGNOSTIC_ARRAY_MSG)), inputs


KIND = KindSpec(
    name="safety_kernel", params=SafetyKernelParams, presence=always,
    build=build, ports=ports,
    runtime="openral_cfg.components.safety_kernel:SafetyKernel",
)
