"""The rule table: every lint rule, in the order findings are usually read."""

from __future__ import annotations

from collections.abc import Callable

from openral_cfg.diagnostics import Diagnostic
from openral_cfg.lint import cameras, collision, frames, kinematics, names, sim, upstream
from openral_cfg.lint.context import LintInput

Rule = Callable[[LintInput], list[Diagnostic]]

# code -> rule; a rule needing the MJCF returns [] when there is none.
RULES: dict[str, Rule] = {
    "OR301": names.duplicate_sensor,
    "OR302": names.duplicate_joint,
    "OR303": names.duplicate_link,
    "OR304": frames.global_frame_camera,
    "OR305": frames.optical_frame_without_mjcf_camera,
    "OR306": cameras.mjcf_camera_missing,
    "OR307": cameras.intrinsics_fovy_mismatch,
    "OR308": cameras.principal_point_outside,
    "OR309": sim.sim_joint_missing,
    "OR310": sim.base_body_missing,
    "OR311": collision.collision_unknown_link,
    "OR312": collision.allowed_pair_unknown_link,
    "OR313": kinematics.kinematics_mismatch,
    "OR314": cameras.no_liftable_camera,
    "OR315": cameras.no_depth_sensor,
    "OR317": frames.unknown_frame,
    "OR319": sim.home_position_invalid,
    "OR320": names.link_unreachable,
    "OR330": upstream.camera_pose_aliased,
    "OR331": upstream.intrinsics_fov_mismatch,
    "OR332": upstream.capability_contradiction,
    "OR333": upstream.base_axis_vertical,
    "OR334": upstream.base_yaw_limited,
    "OR335": upstream.gripper_limits_contradict,
    "OR336": upstream.footprint_radius_too_small,
    "OR337": upstream.name_folder_mismatch,
    "OR338": upstream.asset_ref_offline,
    "OR340": upstream.urdf_mismatch,
    "OR341": upstream.srdf_mismatch,
    "OR342": upstream.root_frame_unused,
}


def lint(ctx: LintInput) -> list[Diagnostic]:
    """Every rule's findings for one valid description."""
    return [d for rule in RULES.values() for d in rule(ctx)]
