"""A URDF of the robot's link tree below its base frame, from the plan alone.

robot_state_publisher turns joint states into the link TFs (the plan already says link-
framed cameras such as ``panda_hand`` belong to it). The tree is the one rooted at the
base frame, walked parent -> child only: the planar base joints above ``base_link`` move
``base_link`` in ``odom``, which the simulator (or a real base's odometry) publishes, and
a frame may have only one TF parent.

Built with ElementTree, not a template: every attribute is escaped by the XML writer, and
every name is additionally required to be a ROS name, so nothing in the plan can add an
element, and the file is always well-formed XML. URDF has no capsule, so a capsule (along
its frame's +z, ``length_m`` between the two hemisphere centres) is written as the cylinder
between the centres plus the two end spheres: the same solid.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from openral_cfg.compiler.plan import RuntimePlan
from openral_cfg.geometry import rpy_to_matrix
from openral_cfg.kinds import safety_kernel as kernel_kind
from openral_cfg.ros2 import Ros2RenderError

NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_COMMENT_SAFE = re.compile(r"[^A-Za-z0-9_./,;: ]")


def _name(value: Any, what: str) -> str:
    if not isinstance(value, str) or not NAME.match(value):
        raise Ros2RenderError(
            "OR460", f"{what} {value!r} is not a ROS name", "compile the plan with `openral plan`"
        )
    return value


def _num(value: Any) -> str:
    # 12 decimals is far below a micrometre and hides float noise such as 4.8e-13 from
    # rotating a zero offset; + 0.0 turns -0.0 into 0.0.
    return repr(round(float(value), 12) + 0.0)


def _vec(values: Sequence[Any]) -> str:
    return " ".join(_num(v) for v in values)


def _origin(parent: ET.Element, xyz: Sequence[float], rpy: Sequence[float]) -> None:
    ET.SubElement(parent, "origin", xyz=_vec(xyz), rpy=_vec(rpy))


def _collision(
    link: ET.Element, name: str, geometry: str, size: Mapping[str, str],
    xyz: Sequence[float], rpy: Sequence[float],
) -> None:
    element = ET.SubElement(link, "collision", name=name)
    _origin(element, xyz, rpy)
    ET.SubElement(ET.SubElement(element, "geometry"), geometry, **size)


def _add_geometry(link: ET.Element, index: int, g: Mapping[str, Any]) -> None:
    x, y, z, roll, pitch, yaw = (float(v) for v in g["origin_xyz_rpy"])
    shape = g["shape"]
    radius = {"radius": _num(shape["radius_m"])}
    base = f"{link.get('name')}_collision_{index}"
    if shape["shape"] == "sphere":
        _collision(link, base, "sphere", radius, (x, y, z), (roll, pitch, yaw))
        return
    length = float(shape["length_m"])
    axis = rpy_to_matrix((roll, pitch, yaw))[:, 2]
    start = np.array([x, y, z])
    rpy = (roll, pitch, yaw)
    if length > 0:
        mid = start + axis * (length / 2)
        _collision(link, f"{base}_cylinder", "cylinder",
                   {**radius, "length": _num(length)}, mid.tolist(), rpy)
    _collision(link, f"{base}_start", "sphere", radius, start.tolist(), rpy)
    if length > 0:
        _collision(link, f"{base}_end", "sphere", radius, (start + axis * length).tolist(), rpy)


def _joint(robot: ET.Element, j: Mapping[str, Any]) -> None:
    name = _name(j["name"], "joint")
    kind = j["joint_type"]
    if kind not in ("revolute", "prismatic", "continuous", "fixed"):
        raise Ros2RenderError("OR460", f"joint {name} has type {kind!r}", "compile with openral")
    element = ET.SubElement(robot, "joint", name=name, type=kind)
    _origin(element, j["origin_xyz"], j["origin_rpy"])
    ET.SubElement(element, "parent", link=_name(j["parent_link"], "link"))
    ET.SubElement(element, "child", link=_name(j["child_link"], "link"))
    if kind == "fixed":
        return
    ET.SubElement(element, "axis", xyz=_vec(j["axis_xyz"]))
    # urdfdom (robot_state_publisher's parser) refuses a <limit> without effort. robot.yaml
    # may leave it out; 0 then stands for "unknown": robot_state_publisher ignores effort,
    # and a consumer that enforces it (ros2_control's limits) would command no effort at
    # all, the conservative reading, rather than one nobody chose.
    effort = j.get("effort_limit")
    limit = {"effort": _num(effort or 0.0), "velocity": _num(j["velocity_limit"])}
    if kind in ("revolute", "prismatic"):
        lower, upper = j["position_limits"]
        limit = {"lower": _num(lower), "upper": _num(upper), **limit}
    ET.SubElement(element, "limit", **limit)


def tree_below(joints: Sequence[Mapping[str, Any]], root: str) -> list[Mapping[str, Any]]:
    """The joints reachable from ``root`` going parent -> child, in breadth-first order."""
    children: dict[str, list[Mapping[str, Any]]] = {}
    for j in joints:
        children.setdefault(j["parent_link"], []).append(j)
    order: list[Mapping[str, Any]] = []
    frontier = [root]
    while frontier:
        link = frontier.pop(0)
        for j in children.get(link, ()):
            order.append(j)
            frontier.append(j["child_link"])
    return order


def render_urdf(plan: RuntimePlan) -> str:
    kernel = plan.component(kernel_kind.KIND.name)
    if kernel is None:
        raise Ros2RenderError(
            "OR460", f"the plan has no {kernel_kind.KIND.name}, whose params carry the joint "
            "tree",
            "compile the plan with `openral plan`",
        )
    params = kernel.params
    root = _name(plan.robot.base_frame, "base frame")
    joints = tree_below(params["joints"], root)
    robot = ET.Element("robot", name=_name(plan.robot.name, "robot"))
    links = [root, *(j["child_link"] for j in joints)]
    link_elements = {name: ET.SubElement(robot, "link", name=_name(name, "link")) for name in links}
    counts: dict[str, int] = {}
    for g in params["collision_geometry"]:
        link = link_elements.get(g["link_name"])
        if link is not None:  # geometry above base_frame has no place in this tree
            counts[g["link_name"]] = counts.get(g["link_name"], 0) + 1
            _add_geometry(link, counts[g["link_name"]] - 1, g)
    for j in joints:
        _joint(robot, j)
    ET.indent(robot)
    provenance = _COMMENT_SAFE.sub("_", f"generated from robots/{plan.robot.description_path}, "
                                        f"plan {plan.plan_hash}; do not edit")
    body = ET.tostring(robot, encoding="unicode")
    return f'<?xml version="1.0"?>\n<!-- {provenance} -->\n{body}\n'
