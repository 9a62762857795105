"""Facts from an upstream robot's ``file:`` asset references (URDF, SRDF), read once.

The pipeline calls ``asset_facts`` after validation, like ``mjcf_facts``, so lint rules
stay pure. Only ``file:`` references are read, and only inside the robot's folder;
``rd:``, ``menagerie:``, ``gym_aloha:``, ``openarm:`` and ``ros2://`` need a package or
a running system and are recorded as unresolved (OR338 names the checks that could not
run). Nothing here touches the network.

The URDF is parsed by MuJoCo's own URDF reader (``mujoco.MjSpec.from_string``), which
is maintained with MuJoCo, already a dependency, and reads the kinematic tree without
compiling the model: the mesh files a URDF names (``package://...``, never next to a
robot.yaml) are not opened. yourdfpy (meshes off) was tried first: its import pulls in
trimesh and scipy, 1.1 s on this machine, which alone breaks the 200-files-in-2-s lint
budget. The XML is refused first if it declares a DOCTYPE or an entity, so parsing
cannot read another file or expand a bomb.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from openral_cfg.description.loader import SourceDoc
from openral_cfg.description.upstream import UpstreamRobot
from openral_cfg.diagnostics import Diagnostic, diag

if TYPE_CHECKING:  # numpy loads with a URDF to read, not with every lint and plan
    import numpy as np

MAX_ASSET_BYTES = 4 * 1024 * 1024
OFFLINE_SCHEMES = ("rd:", "menagerie:", "gym_aloha:", "openarm:", "ros2://")


@dataclass(frozen=True)
class UrdfJoint:
    name: str
    joint_type: str
    parent: str
    child: str
    origin: np.ndarray  # 4x4 parent -> joint frame
    axis: tuple[float, float, float]
    lower: float | None
    upper: float | None
    velocity: float | None
    effort: float | None = None  # <limit effort>, N·m or N


@dataclass(frozen=True)
class UrdfFacts:
    links: frozenset[str]
    joints: tuple[UrdfJoint, ...]
    root: str | None

    def joint(self, name: str) -> UrdfJoint | None:
        return next((j for j in self.joints if j.name == name), None)


@dataclass(frozen=True)
class SrdfFacts:
    disabled: tuple[tuple[str, str], ...]  # disable_collisions pairs, in file order
    links: frozenset[str]  # every link an SRDF element names


@dataclass(frozen=True)
class AssetFacts:
    urdf: UrdfFacts | None = None
    srdf: SrdfFacts | None = None
    # (asset key, reference) of references that cannot be read offline.
    offline: tuple[tuple[str, str], ...] = ()
    diagnostics: tuple[Diagnostic, ...] = field(default_factory=tuple)


def asset_facts(robot: UpstreamRobot, doc: SourceDoc) -> AssetFacts:
    """Read every ``file:`` asset of the robot; never raises on bad input."""
    refs: list[tuple[tuple[str, ...], str]] = []
    if robot.assets.urdf is not None:
        refs.append((("assets", "urdf", "ref"), robot.assets.urdf.ref))
    if robot.assets.mjcf is not None:
        refs.append((("assets", "mjcf"), robot.assets.mjcf))
    if robot.assets.srdf is not None:
        refs.append((("assets", "srdf"), robot.assets.srdf))
    urdf: UrdfFacts | None = None
    srdf: SrdfFacts | None = None
    offline: list[tuple[str, str]] = []
    found: list[Diagnostic] = []
    for key, ref in refs:
        kind = key[1]
        if not ref.startswith("file:"):
            offline.append((kind, ref))
            continue
        text, problem = _read(doc.path.parent, ref[len("file:") :])
        if text is None:
            found.append(
                diag("OR339", f"assets.{kind} '{ref}': {problem}", **doc.at(key),
                     hint="file: references are relative to the robot.yaml's folder")
            )
            continue
        try:
            if kind == "urdf":
                urdf = parse_urdf(text)
            elif kind == "srdf":
                srdf = parse_srdf(text)
            else:
                offline.append((kind, ref))  # a vendored MJCF is not compiled for upstream
        except ValueError as exc:
            found.append(diag("OR339", f"assets.{kind} '{ref}': {exc}", **doc.at(key)))
    return AssetFacts(urdf, srdf, tuple(offline), tuple(found))


def _read(folder: Path, rel: str) -> tuple[str | None, str]:
    if not rel or rel.startswith(("/", "\\")) or ".." in rel.replace("\\", "/").split("/"):
        return None, "must be a relative path inside the robot's folder"
    base = folder.resolve()
    target = (folder / rel).resolve()
    if not target.is_relative_to(base):
        return None, "leaves the robot's folder through a link"
    try:
        if not target.is_file():
            return None, "does not exist next to the robot.yaml"
        if target.stat().st_size > MAX_ASSET_BYTES:
            return None, f"is larger than {MAX_ASSET_BYTES // 1024 // 1024} MiB"
        return target.read_text(encoding="utf-8"), ""
    except (OSError, UnicodeDecodeError) as exc:
        return None, f"cannot be read ({exc})"


def _refuse_doctype(text: str) -> None:
    if "<!DOCTYPE" in text or "<!ENTITY" in text:
        raise ValueError("a DOCTYPE or entity declaration is not allowed")


def parse_srdf(text: str) -> SrdfFacts:
    _refuse_doctype(text)
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ValueError(f"not well-formed XML: {exc}") from exc
    disabled: list[tuple[str, str]] = []
    links: set[str] = set()
    for el in root.iter():
        if el.tag == "disable_collisions":
            a, b = el.get("link1"), el.get("link2")
            if a and b:
                disabled.append((a, b))
                links.update((a, b))
        for attr in ("link", "base_link", "tip_link", "parent_link"):
            if el.tag in ("link", "chain", "end_effector", "virtual_joint") and el.get(attr):
                links.add(str(el.get(attr)))
    return SrdfFacts(tuple(disabled), frozenset(links))


def parse_urdf(text: str) -> UrdfFacts:
    """Kinematics by MuJoCo's URDF parser (``MjSpec.from_string``; parsing only, so no
    mesh file is ever opened and no inertia is required), joint names, types and
    velocity limits from the same text's ``<joint>`` elements (MuJoCo keeps no velocity
    limit and gives fixed joints no name)."""
    _refuse_doctype(text)
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ValueError(f"not well-formed XML: {exc}") from exc
    if root.tag != "robot":
        raise ValueError(f"the root element is <{root.tag}>, not <robot>")
    by_child: dict[str, tuple[str, str, float | None, float | None]] = {}
    for el in root.findall("joint"):
        child = el.find("child")
        limit = el.find("limit")
        velocity = limit.get("velocity") if limit is not None else None
        effort = limit.get("effort") if limit is not None else None
        if child is not None and child.get("link"):
            by_child[str(child.get("link"))] = (
                str(el.get("name", "")), str(el.get("type", "")),
                _number(velocity) if velocity is not None else None,
                _number(effort) if effort is not None else None,
            )
    import mujoco  # already a dependency; imported here so lint imports it only when needed
    import numpy as np

    try:
        spec = mujoco.MjSpec.from_string(text)
    except Exception as exc:  # MuJoCo raises ValueError and others on a bad URDF
        raise ValueError(f"not a readable URDF: {exc}") from exc
    joints = []
    links = set()
    for body in spec.bodies:
        if body.name == "world":
            continue
        links.add(body.name)
        parent = body.parent.name if body.parent is not None else ""
        if parent == "world" or body.name not in by_child:
            continue  # the root link
        name, jtype, velocity, effort = by_child[body.name]
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, np.asarray(body.quat, dtype=float))
        origin = np.eye(4)
        origin[:3, :3] = rot.reshape(3, 3)
        origin[:3, 3] = np.asarray(body.pos, dtype=float)
        mj_joints = list(body.joints)
        axis = (tuple(float(v) for v in mj_joints[0].axis) if mj_joints else (1.0, 0.0, 0.0))
        lower = upper = None
        if mj_joints and jtype in ("revolute", "prismatic") and _has_limit(root, name):
            lower, upper = (float(v) for v in mj_joints[0].range)
        joints.append(UrdfJoint(name, jtype, parent, body.name, origin, axis,  # type: ignore[arg-type]
                                lower, upper, velocity, effort))
    children = {j.child for j in joints}
    roots = sorted(links - children)
    return UrdfFacts(frozenset(links), tuple(joints), roots[0] if len(roots) == 1 else None)


def _has_limit(root: ET.Element, joint: str) -> bool:
    el = next((j for j in root.findall("joint") if j.get("name") == joint), None)
    limit = el.find("limit") if el is not None else None
    return limit is not None and limit.get("lower") is not None and limit.get("upper") is not None


def _number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None
