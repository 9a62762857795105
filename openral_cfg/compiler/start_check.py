"""OR455: predict the kernel's step-1 E-stop from the start pose's clearances.

With the world-voxel check on, the kernel E-stops on its first tick if a capsule of the
arm at home is already within the check's reach of the map: a voxel counts when its
centre is within margin + half a voxel diagonal of a capsule's surface
(runtime/collision.py). ``SceneClearance`` is measured by openral_cfg/start_clearance.py
(the only part that reads files); this module compares it with the plan's own margin
and resolution (after any --set), so the compiler stays a pure function of its input.

The warning is a prediction, not a decision: the map holds only what the depth camera
has seen, and the voxel grid's alignment decides within half a diagonal. It is meant to
say before anything runs what the run would otherwise say at step 1.
"""

from __future__ import annotations

import math

from pydantic import BaseModel, ConfigDict

from openral_cfg.description.scene import Pose2D
from openral_cfg.diagnostics import Diagnostic, diag
from openral_cfg.safety.params import KernelPosture


class _Frozen(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class CapsuleClearance(_Frozen):
    link: str
    clearance_m: float  # capsule surface to the nearest scene geometry (negative: overlap)
    nearest: str  # that geometry, as a person reads it (a geom or its body)


class StartClearance(_Frozen):
    """The kernel's capsules at home with the robot at one start pose."""

    name: str | None  # a scene start pose (`--start NAME`); None: the robot's default
    pose: Pose2D
    capsules: tuple[CapsuleClearance, ...]

    def nearest(self) -> CapsuleClearance | None:
        return min(self.capsules, key=lambda c: c.clearance_m, default=None)

    def clear_of(self, reach: float) -> bool:
        return all(c.clearance_m >= reach for c in self.capsules)


class SceneClearance(_Frozen):
    scene: str
    starts: tuple[StartClearance, ...]  # the default first, then the named ones

    def at(self, start: str | None) -> StartClearance | None:
        return next((s for s in self.starts if s.name == start), None)


def voxel_reach_m(posture: KernelPosture, resolution: float) -> float:
    """How close a capsule surface may come to scene geometry before a voxel on it can
    trip the check: margin + half a voxel's diagonal."""
    return posture.world_voxel_margin_m + resolution * math.sqrt(3.0) / 2.0


def _cm(metres: float) -> str:
    return f"{metres * 100:.1f} cm"


def start_pose_findings(clearance: SceneClearance | None, posture: KernelPosture,
                        resolution: float | None, start: str | None,
                        path: str) -> list[Diagnostic]:
    """OR455 when the check is on and a capsule at the start pose is inside its reach."""
    if clearance is None or resolution is None or not posture.world_voxel_enabled:
        return []
    here = clearance.at(start)
    if here is None:  # an unknown --start is OR452's to report
        return []
    reach = voxel_reach_m(posture, resolution)
    # Ties to the micrometre (the two open fingers, 1e-12 m apart in float noise) go by
    # link name, so the message is the same on every machine.
    inside = sorted((c for c in here.capsules if c.clearance_m < reach),
                    key=lambda c: (round(c.clearance_m, 6), c.link))
    if not inside:
        return []
    worst, others = inside[0], inside[1:]
    where = (f"start pose {here.name!r}" if here.name is not None else "default start pose")
    x, y, _ = here.pose.xyz
    also = ""
    if others:
        also = " (also " + ", ".join(f"{c.link} {_cm(c.clearance_m)}" for c in others) + ")"
    message = (
        f"at the {clearance.scene} scene's {where} (x {x:.2f} m, y {y:.2f} m, yaw "
        f"{here.pose.yaw_deg:g} deg) in its home configuration, {worst.link} is "
        f"{_cm(worst.clearance_m)} from {worst.nearest}{also}; the kernel's voxel check "
        f"stops within {_cm(reach)} (margin {_cm(posture.world_voxel_margin_m)} + half a "
        f"{_cm(resolution)} voxel's diagonal): expect an E-stop at step 1"
    )
    clear = [s for s in clearance.starts
             if s.name is not None and s.name != start and s.clear_of(reach)]
    decoupled = ("keep the map without the kernel's voxel check: `--enable-octomap "
                 "--no-enable-octomap-kernel-check`")
    starts = ", ".join(f"`--start {s.name}`" for s in clear)
    hint = f"start where the arm is clear: {starts}; or {decoupled}" if clear else decoupled
    return [diag("OR455", message, path=path, hint=hint)]
