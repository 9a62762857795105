"""Frame rules: where a sensor's frame_id may point (DESIGN §4)."""

from __future__ import annotations

from openral_cfg.description.models import GLOBAL_FRAMES, OPTICAL_SUFFIX, RobotDescription
from openral_cfg.diagnostics import Diagnostic
from openral_cfg.lint.context import LintInput

CAMERA_MODALITIES = ("rgb", "depth")


def global_frames(description: RobotDescription) -> frozenset[str]:
    return GLOBAL_FRAMES | {description.odom_frame, description.map_frame}


def global_frame_camera(ctx: LintInput) -> list[Diagnostic]:
    """OR304: the global origin is not a camera pose (the lift used world as one)."""
    frames = global_frames(ctx.description)
    return [
        ctx.report(
            "OR304",
            f"camera '{s.name}' has frame_id '{s.frame_id}', a global frame",
            ("sensors", i, "frame_id"),
            f"use '{s.name}{OPTICAL_SUFFIX}' and set metadata.mjcf_camera",
        )
        for i, s in enumerate(ctx.description.sensors)
        if s.modality in CAMERA_MODALITIES and s.frame_id in frames
    ]


def optical_frame_without_mjcf_camera(ctx: LintInput) -> list[Diagnostic]:
    """OR305: in sim, the bridge broadcasts an RGB optical frame from the MJCF camera it
    names; without that name the frame is never broadcast. Real hardware (no ``sim``)
    gets the frame from the camera driver, so the rule applies to simulated robots."""
    if ctx.description.sim is None:
        return []
    return [
        ctx.report(
            "OR305",
            f"RGB camera '{s.name}' has optical frame '{s.frame_id}' but no metadata.mjcf_camera",
            ("sensors", i, "frame_id"),
            "add metadata: {mjcf_camera: <camera name in the MJCF>}",
        )
        for i, s in enumerate(ctx.description.sensors)
        if s.modality == "rgb" and s.has_optical_frame and s.metadata.mjcf_camera is None
    ]


def unknown_frame(ctx: LintInput) -> list[Diagnostic]:
    """OR317: a frame nothing broadcasts. A sensor's frame_id is a link (published by the
    robot_state_publisher) or a ``*_optical_frame`` (published by the bridge or driver);
    its parent_frame must be a link. Global frames are OR304's, not repeated here."""
    desc = ctx.description
    links = set(desc.links)
    assets = ctx.assets
    if assets is not None and assets.urdf is not None:
        links |= assets.urdf.links  # the URDF's links are published too (upstream)
    # An upstream URDF that cannot be read offline may hold the frame: say so as a
    # warning (OR343) rather than call a frame missing that may well exist.
    urdf_unread = assets is not None and any(kind == "urdf" for kind, _ in assets.offline)
    out = []
    for i, s in enumerate(desc.sensors):
        if (
            s.frame_id not in links
            and not s.has_optical_frame
            and s.frame_id not in global_frames(desc)
        ):
            ref = next((r for k, r in assets.offline if k == "urdf"), "") if assets else ""
            out.append(
                ctx.report(
                    "OR343",
                    f"sensor '{s.name}' frame_id '{s.frame_id}' is not a link of joints[]; "
                    f"the URDF ({ref}) may have it but cannot be read offline",
                    ("sensors", i, "frame_id"),
                    "add the link's joint to joints[], or vendor the URDF as file:",
                )
                if urdf_unread
                else ctx.report(
                    "OR317",
                    f"sensor '{s.name}' frame_id '{s.frame_id}' is neither a link nor an "
                    f"*{OPTICAL_SUFFIX}",
                    ("sensors", i, "frame_id"),
                    "name a link from joints[], or a dedicated <camera>_optical_frame",
                )
            )
        if s.parent_frame is not None and s.parent_frame not in links:
            out.append(
                ctx.report(
                    "OR317",
                    f"sensor '{s.name}' parent_frame '{s.parent_frame}' is not a link",
                    ("sensors", i, "parent_frame"),
                    "name a link from joints[] or base_frame",
                )
            )
    return out
