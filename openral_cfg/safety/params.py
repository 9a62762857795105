"""The safety kernel's typed inputs: its posture and its params (the plan node's contract).

Only ``safety.posture.decide_posture`` makes a ``KernelPosture``; ``BASELINE_CHECKS`` are the
checks no plan may drop (DESIGN §3).
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from openral_cfg import topics as T
from openral_cfg.contracts.params import KernelCheck, Params, Rate, Topic
from openral_cfg.description.models import CollisionGeometry, JointSpec, RosName

BASELINE_CHECKS: tuple[KernelCheck, ...] = ("envelope", "self_collision")

class KernelPosture(Params):
    """What the safety kernel checks. Decided by compiler.posture.decide_posture only."""

    checks: tuple[KernelCheck, ...]
    world_voxel_enabled: bool
    max_joint_speed_factor: Annotated[float, Field(gt=0, le=1, allow_inf_nan=False)]
    world_voxel_margin_m: Annotated[float, Field(ge=0, le=0.5, allow_inf_nan=False)]
    world_voxel_max_cells: Annotated[int, Field(gt=0)]
    world_voxel_deadline_s: Annotated[float, Field(gt=0, le=5.0, allow_inf_nan=False)]
    # Grasp exclusion (HZ-012): while the controller declares a grasp of one world_state
    # track, that track's box (+1 voxel) is left out of the world-voxel check for
    # ``grasp_links`` only. Decided by decide_posture alone; never without world_voxel.
    grasp_exclusion: bool = False
    grasp_links: tuple[RosName, ...] = ()
    # The exclusion box also reaches this far above the object: the space it is lifted into
    # (a held object hides from the detector, so world_state's track cannot follow it).
    grasp_lift_allowance_m: Annotated[float, Field(ge=0, le=0.3)] = 0.0

class SafetyKernelParams(Params):
    rate_hz: Rate = 50.0
    posture: KernelPosture
    base_frame: RosName
    # A grid in base_frame describes the base as it was at the grid's stamp; the kernel
    # moves it to the base's pose now through this frame.
    map_frame: RosName = "map"
    joints: tuple[JointSpec, ...]
    collision_geometry: tuple[CollisionGeometry, ...]
    allowed_collision_pairs: tuple[tuple[RosName, RosName], ...]
    joint_states_topic: Topic = T.JOINT_STATES
    command_in_topic: Topic = T.TASK_COMMAND
    command_out_topic: Topic = T.KERNEL_COMMAND
    status_topic: Topic = T.KERNEL_STATUS
    voxels_topic: Topic | None = None  # set iff posture.world_voxel_enabled
    # Set iff posture.grasp_exclusion: the controller's declaration and the world state's
    # tracks it is verified against.
    grasp_topic: Topic | None = None
    objects_topic: Topic | None = None
    # A declaration is accepted only for a track seen this recently; it then lasts at most
    # grasp_max_duration_s (the hand hides the object it holds, so the track goes stale).
    grasp_track_max_age_s: Annotated[float, Field(gt=0, le=5.0)] = 2.0
    grasp_max_duration_s: Annotated[float, Field(gt=0, le=60.0)] = 30.0
