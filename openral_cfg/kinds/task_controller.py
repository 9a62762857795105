"""task_controller: holds home, plays a timed script, or runs the grab task (``--grab``);
its commands go to the kernel."""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated

from pydantic import Field

from openral_cfg import topics as T
from openral_cfg.contracts.params import Params, Rate, Topic
from openral_cfg.description.models import (
    CollisionGeometry,
    Finite,
    JointSpec,
    PositiveFinite,
    RosName,
)
from openral_cfg.kinds.spec import KindSpec, Ports, always
from openral_cfg.kinds.world_state import LiftCamera
from openral_cfg.safety.params import KernelPosture
from openral_cfg.safety.posture import hand_links

# What a grab plan keeps beyond the kernel's voxel margin (the kernel's margin itself is
# unchanged). 1 cm left a finger no room beside the 8 cm apple on the counter, whose top
# surface lies in a layer of cells just outside the apple's box + 1 voxel (issue 18: 3 of
# 10 noisy seeds); with 5 mm the mug is still lifted 10/10 with the kernel's check on.
PLAN_CUSHION_M = 0.005
# What the task's last check before the pre-grasp asks beyond the kernel's margin.
RECHECK_SLACK_M = 0.003


class ScriptedTarget(Params):
    t: Annotated[float, Field(ge=0)]
    positions: dict[RosName, Finite]

class GrabSpec(Params):
    """What the grab task needs, derived at compile time (``--grab LABEL``)."""

    label: RosName
    base_frame: RosName
    map_frame: RosName
    joints: tuple[JointSpec, ...]
    collision_geometry: tuple[CollisionGeometry, ...]
    hand_links: tuple[RosName, ...]
    tcp_link: RosName
    tcp_offset_xyz: tuple[Finite, Finite, Finite]
    gripper_max_opening_m: PositiveFinite
    # The kernel's speed factor times a safety fraction: the task is slower by construction.
    speed_fraction: Annotated[float, Field(gt=0, le=1)]
    # The kernel's voxel margin plus PLAN_CUSHION_M: the task plans clear of what the kernel
    # stops.
    voxel_clearance_m: Annotated[float, Field(ge=0, le=0.5)]
    kernel_margin_m: Annotated[float, Field(ge=0, le=0.5)]  # the kernel's world_voxel margin
    # A grasp under way whose recheck failed and found no better plan goes on iff it
    # still clears this (keep_clearance below).
    keep_clearance_m: Annotated[float, Field(ge=0, le=0.5)]
    grasp_lift_allowance_m: Annotated[float, Field(ge=0, le=0.3)] = 0.0  # the kernel's, if any
    objects_topic: Topic
    voxels_topic: Topic
    # The octree projected to the floor (octomap_server): the map of seen space the base
    # plans on with ``seen_map`` (task/navigation.Lattice).
    projected_map_topic: Topic = T.PROJECTED_MAP
    grasp_topic: Topic | None = None  # set iff the kernel has the grasp exclusion
    # The depth camera's cloud (the one the map is built from), read iff the kernel's
    # voxel check is off: the plan then measures its clearance to each cell's box, lowered
    # to where the cloud's points in the cell say its content reaches
    # (perception/cell_tops.py). With the check on, the kernel's rule is the plan's.
    cloud_topic: Topic | None = None
    held_topic: Topic = T.HELD  # what the task holds, for world_state (never the kernel)
    # The cameras a search view keeps the arm out of: the detection camera and the depth
    # camera the map is built from (their mounts come from /tf_static at run time).
    view_cameras: tuple[LiftCamera, ...] = ()
    # The link pairs the kernel's self-collision check leaves out (robot.yaml's): the look
    # posture keeps every other pair apart.
    allowed_collision_pairs: tuple[tuple[RosName, RosName], ...] = ()

class TaskControllerParams(Params):
    rate_hz: Rate = 50.0
    home_joint_positions: dict[str, float]
    script: tuple[ScriptedTarget, ...] = ()
    joint_states_topic: Topic = T.JOINT_STATES
    command_topic: Topic = T.TASK_COMMAND
    grab: GrabSpec | None = None
    # Grab tuning (overridable with --set task_controller.<name>=...).
    finger_half_length_m: Annotated[float, Field(gt=0, le=0.2)] = 0.027
    # The hand's underside above the pad centre: what must stay clear of an object's top.
    hand_underside_m: Annotated[float, Field(ge=0, le=0.3)] = 0.0254
    footprint_front_m: Annotated[float, Field(gt=0, le=3)] = 0.30
    footprint_back_m: Annotated[float, Field(gt=0, le=3)] = 0.31
    footprint_half_width_m: Annotated[float, Field(gt=0, le=3)] = 0.46
    # At least half a 5 cm cell's diagonal: a cell whose centre is outside the grown
    # rectangle cannot touch the footprint itself.
    footprint_margin_m: Annotated[float, Field(ge=0.0354, le=0.5)] = 0.0354
    recall_timeout_s: Annotated[float, Field(gt=0, le=120)] = 12.0
    # Not in the world state after look_after_s: look for it with the arm clear of the
    # detection camera's view (task/grab.py). Off: wait recall_timeout_s, then abort.
    search: bool = True
    look_after_s: Annotated[float, Field(gt=0, le=60)] = 2.0
    view_dwell_s: Annotated[float, Field(gt=0, le=30)] = 4.0
    # Plan the base on the map of seen space (issue 17, part 2): unknown and occupied
    # cells blocked, the cells under the robot's footprint where it stands or stood free,
    # x-y-yaw lattice A*. Off: the voxel grid's occupied cells, unseen space free (as
    # before). Off by default: with this robot's one forward depth camera the floor beside
    # and behind the base is never seen, so from the kitchen's starts the base cannot
    # move (docs/grab.md, "The map of seen space").
    seen_map: bool = False
    # The operator's declaration that the floor within this of the robot's footprint
    # where it starts is clear (0: nothing declared; only what the camera saw is free).
    start_clear_m: Annotated[float, Field(ge=0, le=2)] = 0.0
    hold_s: Annotated[float, Field(gt=0, le=60)] = 1.5
    lift_m: Annotated[float, Field(gt=0, le=0.3)] = 0.10


if TYPE_CHECKING:
    from openral_cfg.kinds.spec import NodeInputs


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
        voxel_clearance_m=round(posture.world_voxel_margin_m + PLAN_CUSHION_M, 6),
        kernel_margin_m=posture.world_voxel_margin_m,
        keep_clearance_m=keep_clearance(posture),
        grasp_lift_allowance_m=posture.grasp_lift_allowance_m,
        objects_topic=T.WORLD_OBJECTS,
        voxels_topic=T.WORLD_VOXELS,
        # The declaration exists only for a kernel that reads it (the grasp exclusion).
        grasp_topic=T.GRASP if posture.grasp_exclusion else None,
        cloud_topic=T.points_topic(inputs.cloud_source.name)
        if inputs.cloud_source is not None and keep_clearance(posture) == 0 else None,
        view_cameras=tuple(
            LiftCamera(sensor_id=s.name, frame_id=s.frame_id, intrinsics=s.intrinsics)
            for s in (*inputs.cameras.liftable[:1],
                      *((inputs.cloud_source,) if inputs.cloud_source is not None else ()))
            if s.intrinsics is not None),
        allowed_collision_pairs=d.allowed_collision_pairs,
    )


def keep_clearance(posture: KernelPosture) -> float:
    """What a grasp already under way must still clear to go on when the re-plan its
    recheck asked for finds nothing better. With the kernel's voxel check on: the recheck's
    own figure (the kernel must accept the rest of the motion). With it off, nothing stops
    on voxels and what is left to guard is contact: 0, no capsule inside an occupied
    cell's bounding sphere (the cell holds whatever made it occupied). Issue 18: the
    apple, seed 2, whose refined box left a counter cell 7 mm outside the exclusion and
    every re-plan short of 2.3 cm from it."""
    return round(posture.world_voxel_margin_m + RECHECK_SLACK_M, 6) \
        if posture.world_voxel_enabled else 0.0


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
        pubs += ((g.held_topic, T.GRASP_DECLARATION_MSG),)
        subs += ((g.objects_topic, T.WORLD_OBJECTS_MSG), (g.voxels_topic, T.VOXEL_GRID_MSG),
                 (g.projected_map_topic, T.OCCUPANCY_GRID_MSG), *T.TF_IN)
        if g.cloud_topic is not None:
            subs += ((g.cloud_topic, T.POINT_CLOUD2_MSG),)
    return pubs, subs


KIND = KindSpec(
    name="task_controller", params=TaskControllerParams, presence=always,
    build=build, ports=ports,
    runtime="openral_cfg.components.task_controller:TaskController",
)
