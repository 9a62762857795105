"""What a ROS 2 launch of a plan starts, and its parameters file.

The project's own components run as ``openral node KIND --plan PLAN --plan-hash HASH``
through ``launch.actions.ExecuteProcess``. Why not ``launch_ros.actions.Node``: a Node
needs an ament package with ``lib/<pkg>/<exe>`` on ``AMENT_PREFIX_PATH``; pip-installing
openral-cfg gives a console script, not an ament prefix, and writing one (package.xml,
resource index, wrapper scripts) would be a second install that can drift from the
first. The plan file is a launch argument (``plan:=...``, required) and the hash pins it:
a node refuses any plan but the one this file was rendered from.

Where a real ROS 2 package does the job the plan asks for, the launch starts that package
with its own parameter names and topic remappings (docs/ros2.md §2):

- ``robot_state_publisher`` always, fed with the URDF of ros2.urdf, for the link TFs;
- ``octomap_server/octomap_server_node`` instead of the project's map node when the plan
  says ``octomap_server.implementation=ros2``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import yaml

from openral_cfg.compiler.plan import ComponentNode, RuntimePlan
from openral_cfg.kinds import mujoco_sim as sim_kind
from openral_cfg.kinds import safety_kernel as kernel_kind
from openral_cfg.kinds.octomap_server import ROS2_EXECUTABLE, ROS2_PACKAGE, uses_ros2_octomap
from openral_cfg.ros2.params import Ros2Value, rule_violations, to_ros2_parameters
from openral_cfg.ros2.urdf import Ros2RenderError, render_urdf

RSP_NAME = "robot_state_publisher"


@dataclass(frozen=True)
class RosNode:
    """A launch_ros Node of a real ROS 2 package."""

    package: str
    executable: str
    name: str
    parameters: dict[str, Ros2Value]
    remappings: tuple[tuple[str, str], ...]


@dataclass(frozen=True)
class OpenralProcess:
    """One of the project's components, run as its own process."""

    name: str
    kind: str


def _octomap_node(plan: RuntimePlan, c: ComponentNode) -> RosNode:
    p = c.params
    # octomap_server's own parameter names (OctoMap/octomap_mapping, ros2 branch). It has
    # no occupancy threshold (its tree uses 0.5), no discretize and no rate: it inserts
    # every cloud. compile warns (OR462) when the plan's threshold differs.
    parameters: dict[str, Ros2Value] = {
        "frame_id": p["map_frame"],
        "base_frame_id": plan.robot.base_frame,
        "resolution": float(p["resolution"]),
        "sensor_model.max_range": float(p["max_range_m"]),
        "sensor_model.hit": float(p["prob_hit"]),
        "sensor_model.miss": float(p["prob_miss"]),
        "sensor_model.min": float(p["clamping_min"]),
        "sensor_model.max": float(p["clamping_max"]),
        "filter_speckles": bool(p["speckle_filter"]),
        # projected_map's z range (the real node marks a cell free where any free leaf of
        # the range projects, not only where the low slab is covered: docs/perception.md).
        "occupancy_min_z": float(p["projected_z_min_m"]),
        "occupancy_max_z": float(p["projected_z_max_m"]),
    }
    return RosNode(
        package=ROS2_PACKAGE,
        executable=ROS2_EXECUTABLE,
        name=c.name,
        parameters=parameters,
        remappings=(("cloud_in", p["cloud_topic"]), ("octomap_binary", p["octree_topic"]),
                     ("projected_map", p["projected_map_topic"])),
    )


def _state_publisher(plan: RuntimePlan) -> RosNode | None:
    sim = plan.component(sim_kind.KIND.name)
    kernel = plan.component(kernel_kind.KIND.name)
    if kernel is None:
        return None
    joint_states = (sim or kernel).params["joint_states_topic"]
    return RosNode(
        package="robot_state_publisher",
        executable="robot_state_publisher",
        name=RSP_NAME,
        parameters={"robot_description": render_urdf(plan)},
        remappings=(("joint_states", joint_states),),
    )


def ros_nodes(plan: RuntimePlan) -> list[RosNode]:
    nodes = [_octomap_node(plan, c) for c in plan.components if uses_ros2_octomap(c)]
    rsp = _state_publisher(plan)
    if rsp is not None:
        if any(c.name == RSP_NAME for c in plan.components):
            raise Ros2RenderError(
                "OR460", f"a component is named {RSP_NAME}, the state publisher's name",
                "rename the component",
            )
        nodes.append(rsp)
    for n in nodes:
        _require_rule(n.name, n.parameters)
    return nodes


def openral_processes(plan: RuntimePlan) -> list[OpenralProcess]:
    """One `openral node KIND` per process: the sensor bridge runs inside the
    simulator's process (it renders that process's MuJoCo world), so it has none."""
    from openral_cfg.kinds import HOSTED_BY

    kinds = {c.kind for c in plan.components}
    return [
        OpenralProcess(name=c.name, kind=str(c.kind))
        for c in plan.components
        if not uses_ros2_octomap(c) and HOSTED_BY.get(c.kind) not in kinds
    ]


def _require_rule(node: str, parameters: Mapping[str, Any]) -> None:
    # Belt and braces: to_ros2_parameters cannot produce a violation, and a hand-written
    # node above must not either. A violation here is a bug, rendered as a refusal.
    problems = rule_violations(parameters)
    if problems:
        raise Ros2RenderError(
            "OR460", f"node {node}: parameters break the launch rule: {problems[0]}",
            "report this: the renderer must never write such a parameter",
        )


def _component_parameters(c: ComponentNode) -> dict[str, Ros2Value]:
    try:
        parameters = to_ros2_parameters(c.params)
    except ValueError as exc:
        raise Ros2RenderError(
            "OR460", f"component {c.name}: {exc}", "compile the plan with `openral plan`"
        ) from exc
    _require_rule(c.name, parameters)
    return parameters


def render_params_file(plan: RuntimePlan) -> str:
    """A ROS 2 params file (``--params-file``): one ``ros__parameters`` block per node,
    names flat and dotted as launch_ros writes them."""
    by_node: dict[str, dict[str, Any]] = {}
    for c in plan.components:
        if not uses_ros2_octomap(c):
            by_node[c.name] = {"ros__parameters": _component_parameters(c)}
    for n in ros_nodes(plan):
        by_node[n.name] = {"ros__parameters": dict(n.parameters)}
    header = (
        f"# generated from robots/{plan.robot.description_path}, plan {plan.plan_hash}; "
        "do not edit\n"
    )
    header = "".join(ch if ch.isprintable() else " " for ch in header[:-1]) + "\n"
    body = yaml.safe_dump(by_node, sort_keys=True, allow_unicode=False, width=1_000_000)
    return header + body
