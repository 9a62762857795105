"""The safety kernel's posture: decided in one place, checked against the baseline.

This module must stay importable without MuJoCo or the rest of the compiler: the runtime
calls ``baseline_violations`` again right before it starts the kernel, so a plan file
that was edited (or produced by a buggy compiler) still cannot run a weaker kernel.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from openral_cfg.contracts.params import KernelCheck
from openral_cfg.description.models import CollisionGeometry, JointSpec, SafetySpec
from openral_cfg.safety.params import BASELINE_CHECKS, KernelPosture, SafetyKernelParams

# The knobs an override may change, and the direction that makes the kernel stricter.
# "min" = the value may only go down (slower joints, less time before a stale voxel map
# stops the robot); "max" = it may only go up (a larger keep-out margin); "any" = any
# valid value (a cell budget bounds work, it does not relax a check).
KNOB_DIRECTION: Mapping[str, str] = {
    "max_joint_speed_factor": "min",
    "world_voxel_deadline_s": "min",
    "world_voxel_margin_m": "max",
    "world_voxel_max_cells": "any",
}


def testable_link_pairs(
    geometry: Iterable[CollisionGeometry], allowed: Iterable[tuple[str, str]]
) -> tuple[int, int]:
    """(links with collision geometry, link pairs the self-collision check tests): a
    self_collision check whose allowed pairs cover every pair tests nothing at all."""
    links = sorted({g.link_name for g in geometry})
    allowed_set = {frozenset(p) for p in allowed}
    pairs = sum(
        1
        for i, a in enumerate(links)
        for b in links[i + 1 :]
        if frozenset((a, b)) not in allowed_set
    )
    return len(links), pairs


# How far the grasp exclusion's box is raised above the declared object: the task's 10 cm
# lift, the space the held object is carried into (the box's one-voxel pad covers the rest).
# Fixed here, not a knob: it is part of what the exclusion is.
GRASP_LIFT_ALLOWANCE_M = 0.10


def hand_links(joints: Iterable[JointSpec]) -> tuple[str, ...]:
    """The links of the hand: the rigid body the gripper joints hang from (their parent
    link and every link joined to it by fixed joints) and the gripper joints' children.
    On panda_mobile: panda_link7, panda_link8, panda_hand and the two fingers (link7 is
    bolted to the hand through fixed joints; its capsule is the hand's)."""
    joints = tuple(joints)
    grip = [j for j in joints if j.role == "gripper"]
    if not grip:
        return ()
    body = {j.parent_link for j in grip}
    fixed = [j for j in joints if j.joint_type == "fixed"]
    grown = True
    while grown:
        grown = False
        for j in fixed:
            if (j.parent_link in body) != (j.child_link in body):
                body |= {j.parent_link, j.child_link}
                grown = True
    return tuple(sorted(body | {j.child_link for j in grip}))


def decide_posture(
    enable_octomap: bool,
    enable_octomap_kernel_check: bool,
    has_capsules: bool,
    safety: SafetySpec,
    grasp_requested: bool = False,
    grasp_links: tuple[str, ...] = (),
) -> KernelPosture:
    """The only function that decides which checks the kernel runs.

    The baseline checks are unconditional: no argument can remove them. ``world_voxel``
    is added iff there is a voxel map, the user kept the check, and the robot has capsules
    to test against the voxels. With the check off the result is exactly the
    ``--no-enable-octomap`` posture (ADR-0052, decision 4).

    The grasp exclusion (HZ-012) exists only on top of ``world_voxel``: a grab was asked
    for and the robot has hand links. It narrows the voxel check, so without the voxel
    check there is nothing to narrow, and the baseline never carries it.
    """
    world_voxel = enable_octomap and enable_octomap_kernel_check and has_capsules
    checks: tuple[KernelCheck, ...] = BASELINE_CHECKS + (("world_voxel",) if world_voxel else ())
    grasp = world_voxel and grasp_requested and bool(grasp_links)
    return KernelPosture(
        grasp_exclusion=grasp,
        grasp_links=tuple(grasp_links) if grasp else (),
        grasp_lift_allowance_m=GRASP_LIFT_ALLOWANCE_M if grasp else 0.0,
        checks=checks,
        world_voxel_enabled=world_voxel,
        max_joint_speed_factor=safety.max_joint_speed_factor,
        world_voxel_margin_m=safety.world_voxel_margin_m,
        world_voxel_max_cells=safety.world_voxel_max_cells,
        world_voxel_deadline_s=safety.world_voxel_deadline_s,
    )


def baseline_violations(posture: KernelPosture, safety_floor: SafetySpec) -> list[str]:
    """Every way ``posture`` is weaker than the baseline; empty iff it is not.

    ``safety_floor`` is the robot.yaml safety block: knobs may be tightened relative to
    it, never loosened.
    """
    problems = [
        f"the {check} check is missing (it is part of the baseline and cannot be dropped)"
        for check in BASELINE_CHECKS
        if check not in posture.checks
    ]
    if posture.world_voxel_enabled != ("world_voxel" in posture.checks):
        # A kernel that believes it checks voxels but does not (or the reverse) is a
        # posture nobody decided; refuse it rather than guess which half is meant.
        problems.append("world_voxel_enabled disagrees with the world_voxel check")
    if (posture.grasp_exclusion or posture.grasp_links) and not posture.world_voxel_enabled:
        problems.append("a grasp exclusion without the world_voxel check (it may only narrow "
                        "a voxel check that runs)")
    if posture.grasp_exclusion != bool(posture.grasp_links):
        problems.append("grasp_exclusion disagrees with grasp_links")
    if not posture.grasp_lift_allowance_m <= (
            GRASP_LIFT_ALLOWANCE_M if posture.grasp_exclusion else 0.0):
        problems.append(f"grasp_lift_allowance_m={posture.grasp_lift_allowance_m} is more than "
                        "the posture decides")
    for knob, direction in KNOB_DIRECTION.items():
        value, floor = getattr(posture, knob), getattr(safety_floor, knob)
        # Comparisons are written as "not (allowed)" so a NaN, which compares False with
        # everything, counts as a violation instead of slipping through.
        if direction == "min" and not value <= floor:
            problems.append(f"{knob}={value} is above robot.yaml's {floor} (it may only go down)")
        elif direction == "max" and not value >= floor:
            problems.append(f"{knob}={value} is below robot.yaml's {floor} (it may only go up)")
        elif direction == "any" and not value > 0:
            problems.append(f"{knob}={value} must be positive")
    return problems


def is_baseline(posture: KernelPosture) -> bool:
    """True iff the posture runs exactly the baseline checks (no world voxel check)."""
    return (tuple(posture.checks) == BASELINE_CHECKS and not posture.world_voxel_enabled
            and not posture.grasp_exclusion and not posture.grasp_links
            and posture.grasp_lift_allowance_m == 0.0)


# The loosest knob values a posture may carry at all (the SafetySpec bounds). The runtime
# does not read robot.yaml, so it re-checks the baseline checks and posture consistency
# against this floor; the robot's own, tighter floor was enforced at compile time.
RUNTIME_FLOOR = SafetySpec(
    max_joint_speed_factor=1.0, world_voxel_margin_m=0.0, world_voxel_deadline_s=5.0
)


def posture_problems(params: SafetyKernelParams) -> list[str]:
    """Why this kernel configuration is weaker than the baseline (empty iff it is not)."""
    problems = baseline_violations(params.posture, RUNTIME_FLOOR)
    # Belt and braces against a future change of the compiler helper's semantics.
    problems += [f"the {c} check is missing" for c in BASELINE_CHECKS
                 if c not in params.posture.checks and not any(c in p for p in problems)]
    if params.posture.world_voxel_enabled and params.voxels_topic is None:
        problems.append("world_voxel is enabled but the kernel has no voxels_topic")
    if params.posture.grasp_exclusion and (params.grasp_topic is None
                                           or params.objects_topic is None):
        problems.append("the grasp exclusion is on but the kernel has no grasp or objects topic")
    if params.command_in_topic == params.command_out_topic:
        problems.append("command_in_topic equals command_out_topic: the kernel is bypassed")
    return problems
