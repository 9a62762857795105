"""Camera rules: MJCF camera names, intrinsics against the MJCF, the liftable camera."""

from __future__ import annotations

import math

from openral_cfg.description.models import MjcfFacts, RobotDescription, SensorSpec
from openral_cfg.diagnostics import Diagnostic
from openral_cfg.lint.context import LintInput

FOCAL_TOLERANCE = 0.01  # 1 %: a rendered image and its intrinsics must agree


def is_liftable(sensor: SensorSpec, description: RobotDescription, mjcf: MjcfFacts | None) -> bool:
    """DESIGN §4: rgb, a dedicated optical frame, and (in sim) an MJCF camera to pose it."""
    if sensor.modality != "rgb" or not sensor.has_optical_frame:
        return False
    if description.sim is None:
        return True
    name = sensor.metadata.mjcf_camera
    return name is not None and mjcf is not None and mjcf.camera(name) is not None


def mjcf_camera_missing(ctx: LintInput) -> list[Diagnostic]:
    """OR306: the bridge would look up a camera the MJCF does not have."""
    if ctx.mjcf is None:
        return []
    names = sorted(c.name for c in ctx.mjcf.cameras)
    listed = ", ".join(names) if names else "none"
    return [
        ctx.report(
            "OR306",
            f"sensor '{s.name}' names MJCF camera '{s.metadata.mjcf_camera}', "
            f"which {ctx.mjcf.path} does not define",
            ("sensors", i, "metadata", "mjcf_camera"),
            f"cameras in the MJCF: {listed}",
        )
        for i, s in enumerate(ctx.description.sensors)
        if s.metadata.mjcf_camera is not None and ctx.mjcf.camera(s.metadata.mjcf_camera) is None
    ]


def intrinsics_fovy_mismatch(ctx: LintInput) -> list[Diagnostic]:
    """OR307: MuJoCo renders square pixels with f = (height/2)/tan(fovy/2); intrinsics that
    disagree make the lifter project voxels to the wrong pixels. fx is held to the same
    focal length as fy because MuJoCo's pixels are square."""
    if ctx.mjcf is None:
        return []
    out = []
    for i, s in enumerate(ctx.description.sensors):
        cam = ctx.mjcf.camera(s.metadata.mjcf_camera) if s.metadata.mjcf_camera else None
        if cam is None or s.intrinsics is None:
            continue
        k = s.intrinsics
        expected = (k.height / 2.0) / math.tan(math.radians(cam.fovy_deg) / 2.0)
        for field, value in (("fy", k.fy), ("fx", k.fx)):
            off = abs(value - expected) / expected
            if off > FOCAL_TOLERANCE:
                out.append(
                    ctx.report(
                        "OR307",
                        f"sensor '{s.name}' {field}={value:g} but MJCF camera '{cam.name}' "
                        f"(fovy {cam.fovy_deg:g}°, height {k.height}) gives {expected:.2f} "
                        f"({off:.1%} off)",
                        ("sensors", i, "intrinsics", field),
                        f"set {field}: {expected:.2f}, or change the camera's fovy",
                    )
                )
    return out


def principal_point_outside(ctx: LintInput) -> list[Diagnostic]:
    """OR308: a principal point outside the image is a typo (often width/height swapped)."""
    out = []
    for i, s in enumerate(ctx.description.sensors):
        k = s.intrinsics
        if k is None:
            continue
        for field, value, size, dim in (
            ("cx", k.cx, k.width, "width"),
            ("cy", k.cy, k.height, "height"),
        ):
            if not 0 <= value <= size:
                out.append(
                    ctx.report(
                        "OR308",
                        f"sensor '{s.name}' {field}={value:g} is outside [0, {size}]",
                        ("sensors", i, "intrinsics", field),
                        f"{field} is usually {dim}/2 = {size / 2:g}",
                    )
                )
    return out


def no_liftable_camera(ctx: LintInput) -> list[Diagnostic]:
    """OR314: without a liftable RGB camera the object detector has nothing to run on.
    Skipped when a simulated robot's MJCF could not be read (OR316 says why)."""
    desc = ctx.description
    if desc.sim is not None and ctx.mjcf is None:
        return []
    if any(is_liftable(s, desc, ctx.mjcf) for s in desc.sensors):
        return []
    return [
        ctx.report(
            "OR314",
            f"robot '{desc.name}' has no liftable RGB camera",
            ("sensors",),
            "an RGB camera needs frame_id <name>_optical_frame (and, in sim, metadata.mjcf_camera)",
        )
    ]


def no_depth_sensor(ctx: LintInput) -> list[Diagnostic]:
    """OR315: OctoMap needs a depth sensor; worth knowing, not wrong."""
    if any(s.modality == "depth" for s in ctx.description.sensors):
        return []
    return [
        ctx.report(
            "OR315",
            f"robot '{ctx.description.name}' has no depth sensor",
            ("sensors",),
            "--enable-octomap will be refused for this robot",
        )
    ]
