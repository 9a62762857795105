"""Sim rules: robot.yaml names that must exist in the MJCF."""

from __future__ import annotations

import difflib

from openral_cfg.description.models import JointSpec
from openral_cfg.diagnostics import Diagnostic
from openral_cfg.lint.context import LintInput


def _closest(name: str, options: tuple[str, ...], what: str) -> str:
    close = difflib.get_close_matches(name, options, n=1, cutoff=0.6)
    return f"did you mean '{close[0]}'?" if close else f"no {what} of that name in the MJCF"


def sim_joint_missing(ctx: LintInput) -> list[Diagnostic]:
    """OR309: the sim would read and command a joint that does not exist."""
    if ctx.mjcf is None:
        return []
    joints = ctx.mjcf.joints
    return [
        ctx.report(
            "OR309",
            f"joint '{j.name}' maps to MJCF joint '{j.sim_joint_name}', which "
            f"{ctx.mjcf.path} does not define",
            ("joints", i, "sim_joint_name"),
            _closest(j.sim_joint_name, joints, "joint"),
        )
        for i, j in enumerate(ctx.description.joints)
        if j.sim_joint_name is not None and j.sim_joint_name not in joints
    ]


def base_body_missing(ctx: LintInput) -> list[Diagnostic]:
    """OR310: base_link follows sim.base_body's live pose; it must exist."""
    sim = ctx.description.sim
    if ctx.mjcf is None or sim is None or sim.base_body in ctx.mjcf.bodies:
        return []
    return [
        ctx.report(
            "OR310",
            f"sim.base_body '{sim.base_body}' is not a body in {ctx.mjcf.path}",
            ("sim", "base_body"),
            _closest(sim.base_body, ctx.mjcf.bodies, "body"),
        )
    ]


def home_position_invalid(ctx: LintInput) -> list[Diagnostic]:
    """OR319: the simulator sets each home position on the joint's MJCF joint at start;
    a name without a simulated joint (a typo, or an MJCF name instead of the robot.yaml
    one) would only fail at run time, and a value outside the limits would start the
    kernel in an envelope violation."""
    sim = ctx.description.sim
    if sim is None:
        return []
    joints: dict[str, JointSpec] = {}
    for j in ctx.description.joints:  # the first of duplicate names (OR302 reports the rest)
        if j.sim_joint_name is not None:
            joints.setdefault(j.name, j)
    out = []
    for name, value in sim.home_joint_positions.items():
        key = ("sim", "home_joint_positions", name)
        joint = joints.get(name)
        if joint is None:
            simulated = tuple(joints)
            out.append(
                ctx.report(
                    "OR319",
                    f"home position for '{name}', which is not a simulated joint",
                    key,
                    _closest(name, simulated, "simulated joint").replace(" in the MJCF", ""),
                )
            )
            continue
        limits = joint.position_limits
        if limits is not None and not limits[0] <= value <= limits[1]:
            out.append(
                ctx.report(
                    "OR319",
                    f"home position {value:g} of '{name}' is outside its limits "
                    f"[{limits[0]:g}, {limits[1]:g}]",
                    key,
                )
            )
    return out
