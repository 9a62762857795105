"""Uniqueness rules: sensor names, joint names, and each link's single parent joint."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence

from openral_cfg.description.models import JointSpec
from openral_cfg.diagnostics import Diagnostic
from openral_cfg.lint.context import LintInput
from openral_cfg.lint.kinematics import tree_order


def _repeated_names(
    ctx: LintInput, section: str, names: Sequence[str], code: str, what: str
) -> list[Diagnostic]:
    """One finding per repeat of a name in ``section``, pointing back at its first use."""
    seen: dict[str, int] = {}
    out = []
    for i, name in enumerate(names):
        first = seen.setdefault(name, i)
        if first != i:
            line = ctx.doc.pos((section, first, "name"))[0]
            out.append(
                ctx.report(
                    code,
                    f"{what} '{name}' is declared twice",
                    (section, i, "name"),
                    f"first declared on line {line}",
                )
            )
    return out


def duplicate_sensor(ctx: LintInput) -> list[Diagnostic]:
    """OR301: sensor names key topics and sensor_id, so two sensors cannot share one."""
    names = [s.name for s in ctx.description.sensors]
    return _repeated_names(ctx, "sensors", names, "OR301", "sensor")


def duplicate_joint(ctx: LintInput) -> list[Diagnostic]:
    """OR302: joint names key the kernel's envelope and joint states."""
    names = [j.name for j in ctx.description.joints]
    return _repeated_names(ctx, "joints", names, "OR302", "joint")


def duplicate_link(ctx: LintInput) -> list[Diagnostic]:
    """OR303: a link with two parent joints makes the kinematic tree a graph."""
    parent_of: dict[str, int] = {}
    out = []
    for i, joint in enumerate(ctx.description.joints):
        first = parent_of.setdefault(joint.child_link, i)
        if first != i:
            other = ctx.description.joints[first].name
            out.append(
                ctx.report(
                    "OR303",
                    f"link '{joint.child_link}' is the child of joints '{other}' and "
                    f"'{joint.name}'",
                    ("joints", i, "child_link"),
                    "every link has exactly one parent joint",
                )
            )
    return out


def link_unreachable(ctx: LintInput) -> list[Diagnostic]:
    """OR320: every arm link hangs off base_frame. A joint whose parent is not reachable
    (a typo, or a loop back into the arm) leaves its links without a pose: the kernel
    could not place their capsules."""
    joints = ctx.description.joints
    base = ctx.description.base_frame
    reached = set(tree_order(joints, base))
    # A link with two parents is OR303's finding; the second parent is not a new one.
    parents = Counter(j.child_link for j in joints)
    return [
        ctx.report(
            "OR320",
            f"joint '{j.name}' ({j.parent_link} -> {j.child_link}) is not reachable from "
            f"base_frame '{base}'{_missing_link(joints, j.parent_link, base)}",
            ("joints", i, "parent_link"),
            "every non-base joint's parent must be base_frame or a link below it, with no loop",
        )
        for i, j in enumerate(joints)
        if j.role != "base" and i not in reached and parents[j.child_link] == 1
    ]


def _missing_link(joints: Sequence[JointSpec], link: str, base: str) -> str:
    """Where the chain breaks: climb parent links from ``link`` to the first one no
    (non-base) joint produces; that link is the one missing between it and base_frame."""
    parent_of = {j.child_link: j.parent_link for j in joints if j.role != "base"}
    seen = {link}
    while link in parent_of and link != base:
        link = parent_of[link]
        if link in seen:
            return f": the chain through '{link}' is a loop"
        seen.add(link)
    return f": no joint has child_link '{link}'" if link != base else ""
