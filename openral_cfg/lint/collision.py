"""Collision rules: the kernel's capsules and allowed pairs must name real links."""

from __future__ import annotations

from openral_cfg.diagnostics import Diagnostic
from openral_cfg.lint.context import LintInput


def collision_unknown_link(ctx: LintInput) -> list[Diagnostic]:
    """OR311: a capsule on an unknown link would never move with the robot."""
    links = ctx.description.links
    return [
        ctx.report(
            "OR311",
            f"collision geometry on unknown link '{g.link_name}'",
            ("collision_geometry", i, "link_name"),
            "name a link from joints[]",
        )
        for i, g in enumerate(ctx.description.collision_geometry)
        if g.link_name not in links
    ]


def allowed_pair_unknown_link(ctx: LintInput) -> list[Diagnostic]:
    """OR312: an allowed pair naming a typo silently allows nothing (or the wrong pair)."""
    links = ctx.description.links
    return [
        ctx.report(
            "OR312",
            f"allowed collision pair names unknown link '{name}'",
            ("allowed_collision_pairs", i, j),
            "name a link from joints[]",
        )
        for i, pair in enumerate(ctx.description.allowed_collision_pairs)
        for j, name in enumerate(pair)
        if name not in links
    ]
