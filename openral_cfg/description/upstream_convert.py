"""UpstreamRobot -> the data of the one internal RobotDescription, keeping meaning.

The output is plain data in format 1's shape plus a position for every key, so the
internal model validates it exactly as it validates a format-1 file and every finding
(here and in lint) lands on the line of the upstream key it came from.

What changes on the way (docs/upstream-format.md lists it all):

- capsules: upstream's are centred on their origin, ours start there, so the origin moves
  by -length/2 along the capsule's own z (same segment, same volume);
- ``assets.urdf.root_frame`` + ``base_to_root_xyz_rpy`` become a fixed joint from
  ``base_frame`` (what upstream's launch publishes as a static transform);
- ``safety.max_joint_speed_factor`` keeps upstream's default 0.7 when absent;
- embodiment kinds and joint roles map onto ours; sensors other than rgb/depth/lidar_2d
  and encodings the bridge does not know are not carried (no later stage reads them);
- ``sim`` names no MJCF, so the robot has no simulator: a hardware description.
  ``sim_joint_name`` is HAL plumbing of that missing simulator and is not carried.

Floating and planar joints have no counterpart the kernel can check: OR211, refused.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from openral_cfg.description.loader import PathKey, Position, SourceDoc
from openral_cfg.description.models import ROS_NAME_PATTERN
from openral_cfg.description.upstream import UpstreamRobot, USensor
from openral_cfg.diagnostics import Diagnostic, diag
from openral_cfg.geometry import rpy_to_matrix

EMBODIMENT = {
    "manipulator": "fixed_manipulator",
    "bimanual": "fixed_manipulator",
    "mobile_manipulator": "mobile_manipulator",
    "mobile_base": "mobile_base",
    "humanoid": "humanoid",
    "quadruped": "quadruped",
    "drone": "other",
}
ROLE = {
    "arm": "arm",
    "base": "base",
    "gripper": "gripper",
    "torso": "torso",
    "head": "head",
    "leg": "other",
    "neck": "other",
    "wheel": "other",
    "unknown": "other",
}
CARRIED_MODALITIES = frozenset({"rgb", "depth", "lidar_2d"})
CARRIED_ENCODINGS = frozenset({"rgb8", "bgr8", "mono8", "32FC1", "16UC1"})
_ROS_NAME = re.compile(ROS_NAME_PATTERN)


@dataclass
class Converted:
    """The internal data, positions keyed by internal paths, and conversion findings."""

    data: dict[str, Any]
    positions: dict[PathKey, Position]
    diagnostics: list[Diagnostic] = field(default_factory=list)
    # section -> {upstream list index: internal list index}, for the items carried
    index: dict[str, dict[int, int]] = field(default_factory=dict)

    def view(self, doc: SourceDoc) -> SourceDoc:
        """A SourceDoc of the internal data whose positions are the upstream file's."""
        return SourceDoc(
            path=doc.path,
            display=doc.display,
            data=self.data,
            positions=self.positions,
            sha256=doc.sha256,
        )


def centred_capsule_origin(xyz_rpy: tuple[float, ...], length: float) -> tuple[float, ...]:
    """The origin of a capsule that starts where a centred one of ``length`` begins:
    the same segment, expressed from its -z end."""
    rot = rpy_to_matrix(np.asarray(xyz_rpy[3:], dtype=float))
    start = np.asarray(xyz_rpy[:3], dtype=float) + rot @ np.array([0.0, 0.0, -length / 2.0])
    return (*(float(v) for v in start), *(float(v) for v in xyz_rpy[3:]))


def convert(robot: UpstreamRobot, doc: SourceDoc) -> Converted:
    out = Converted(data={}, positions={})
    data = out.data
    data["schema_version"] = 1
    data["name"] = robot.name
    data["embodiment_kind"] = EMBODIMENT[robot.embodiment_kind]
    for key in ("base_frame", "odom_frame", "map_frame"):
        data[key] = getattr(robot, key)
    data["joints"] = _joints(robot, doc, out)
    data["sensors"] = _sensors(robot, doc, out)
    data["collision_geometry"] = _collision(robot)
    data["allowed_collision_pairs"] = [list(p) for p in robot.allowed_collision_pairs]
    data["safety"] = {"max_joint_speed_factor": robot.safety.max_joint_speed_factor}
    out.positions = {**_positions(doc, out.index), **out.positions}
    return out


_SAME_PLACE = frozenset({"collision_geometry", "allowed_collision_pairs", "safety"})


def _positions(
    doc: SourceDoc, index: dict[str, dict[int, int]]
) -> dict[PathKey, Position]:
    """Every upstream position under the internal key it now belongs to, in one pass:
    top-level keys and the sections kept in place map to themselves, joints and sensors
    through ``index`` (upstream list index -> internal one; dropped items map nowhere).
    Positions set by the conversion itself (the mount joint, a camera name's new key)
    are already in ``out.positions`` and win."""
    found: dict[PathKey, Position] = {}
    for key, pos in doc.positions.items():
        if len(key) <= 1 or key[0] in _SAME_PLACE:
            found[key] = pos
            continue
        moved = index.get(str(key[0]))
        if moved is not None and isinstance(key[1], int) and key[1] in moved:
            found[(key[0], moved[key[1]], *key[2:])] = pos
    return found


def _joints(robot: UpstreamRobot, doc: SourceDoc, out: Converted) -> list[dict[str, Any]]:
    joints: list[dict[str, Any]] = []
    for i, j in enumerate(robot.joints):
        if j.joint_type in ("floating", "planar"):
            out.diagnostics.append(
                diag(
                    "OR211",
                    f"joint '{j.name}' is {j.joint_type}: the kernel's envelope and FK have "
                    "no counterpart for it",
                    hint="describe the base with prismatic/revolute joints of role base",
                    **doc.at(("joints", i, "joint_type")),
                )
            )
            continue
        k = len(joints)
        item: dict[str, Any] = {
            "name": j.name,
            "joint_type": j.joint_type,
            "parent_link": j.parent_link,
            "child_link": j.child_link,
            "origin_xyz": list(j.origin_xyz),
            "origin_rpy": list(j.origin_rpy),
            "axis_xyz": list(j.axis_xyz),
            "role": ROLE[j.role],
        }
        for key in ("position_limits", "velocity_limit", "effort_limit"):
            value = getattr(j, key)
            if value is not None:
                item[key] = list(value) if isinstance(value, tuple) else value
        joints.append(item)
        out.index.setdefault("joints", {})[i] = k
    urdf = robot.assets.urdf
    if urdf is not None and urdf.root_frame is not None and urdf.root_frame != robot.base_frame:
        xyz_rpy = urdf.base_to_root_xyz_rpy or (0.0,) * 6
        k = len(joints)
        joints.append(
            {
                "name": _mount_joint_name(robot.base_frame, urdf.root_frame),
                "joint_type": "fixed",
                "parent_link": robot.base_frame,
                "child_link": urdf.root_frame,
                "origin_xyz": list(xyz_rpy[:3]),
                "origin_rpy": list(xyz_rpy[3:]),
            }
        )
        here = doc.pos(("assets", "urdf", "root_frame"))
        for sub in ((), ("name",), ("child_link",), ("parent_link",), ("joint_type",)):
            out.positions[("joints", k, *sub)] = here
        offset = doc.pos(("assets", "urdf", "base_to_root_xyz_rpy"))
        for sub in (("origin_xyz",), ("origin_rpy",)):
            out.positions[("joints", k, *sub)] = offset
    return joints


def _mount_joint_name(base: str, root: str) -> str:
    return f"{base}_to_{root}"


def _sensors(robot: UpstreamRobot, doc: SourceDoc, out: Converted) -> list[dict[str, Any]]:
    sensors: list[dict[str, Any]] = []
    for i, s in enumerate(robot.sensors):
        if s.modality not in CARRIED_MODALITIES:
            continue
        k = len(sensors)
        item: dict[str, Any] = {
            "name": s.name,
            "modality": s.modality,
            "frame_id": s.frame_id,
            "rate_hz": s.rate_hz,
        }
        if s.parent_frame is not None:
            item["parent_frame"] = s.parent_frame
        if s.intrinsics is not None:
            k_ = s.intrinsics
            item["intrinsics"] = {
                "width": k_.width, "height": k_.height,
                "fx": k_.fx, "fy": k_.fy, "cx": k_.cx, "cy": k_.cy,
            }
        if s.encoding in CARRIED_ENCODINGS:
            item["encoding"] = s.encoding
        for key in ("range_min_m", "range_max_m"):
            if getattr(s, key) is not None:
                item[key] = getattr(s, key)
        camera = _carried_camera(s)
        if camera is not None:
            item["metadata"] = {"mjcf_camera": camera}
        sensors.append(item)
        out.index.setdefault("sensors", {})[i] = k
        if s.metadata.mjcf_camera is None and s.sim_camera_name is not None:
            out.positions[("sensors", k, "metadata", "mjcf_camera")] = doc.pos(
                ("sensors", i, "sim_camera_name")
            )
    return sensors


def _carried_camera(s: USensor) -> str | None:
    """The MJCF camera name, recorded in the plan when it is also a valid ROS name (MJCF
    names may hold '/'; a hardware plan does not render from it either way)."""
    name = s.mjcf_camera
    return name if name is not None and _ROS_NAME.fullmatch(name) else None


def _collision(robot: UpstreamRobot) -> list[dict[str, Any]]:
    geometry: list[dict[str, Any]] = []
    for g in robot.collision_geometry:
        origin = tuple(g.origin_xyz_rpy)
        shape: dict[str, Any] = {"shape": g.shape.shape, "radius_m": g.shape.radius_m}
        if g.shape.shape == "capsule":
            shape["length_m"] = g.shape.length_m
            origin = centred_capsule_origin(origin, g.shape.length_m)
        geometry.append(
            {"link_name": g.link_name, "shape": shape, "origin_xyz_rpy": list(origin)}
        )
    return geometry

