"""The safety kernel's posture: decided in one place, checked against the baseline.

This module must stay importable without MuJoCo or the rest of the compiler: the runtime
calls ``baseline_violations`` again right before it starts the kernel, so a plan file
that was edited (or produced by a buggy compiler) still cannot run a weaker kernel.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from openral_cfg.compiler.params import BASELINE_CHECKS, KernelCheck, KernelPosture
from openral_cfg.description.models import CollisionGeometry, SafetySpec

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


def decide_posture(
    enable_octomap: bool,
    enable_octomap_kernel_check: bool,
    has_capsules: bool,
    safety: SafetySpec,
) -> KernelPosture:
    """The only function that decides which checks the kernel runs.

    The baseline checks are unconditional: no argument can remove them. ``world_voxel``
    is added iff there is a voxel map, the user kept the check, and the robot has capsules
    to test against the voxels. With the check off the result is exactly the
    ``--no-enable-octomap`` posture (ADR-0052, decision 4).
    """
    world_voxel = enable_octomap and enable_octomap_kernel_check and has_capsules
    checks: tuple[KernelCheck, ...] = BASELINE_CHECKS + (("world_voxel",) if world_voxel else ())
    return KernelPosture(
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
    return tuple(posture.checks) == BASELINE_CHECKS and not posture.world_voxel_enabled
