"""The component graph: building the nodes, their topics, and the compile-time checks.

Each node's params are filled from the description, the derived cameras and posture, and
the validated `--set` overrides; nothing here decides *whether* a component runs beyond
what the options and the description say (the rejections live in compile.py).

Wiring is read from the params (never restated), so a node cannot claim one topic in
the plan and use another at run time. The checks make a dangling or doubly-driven topic
a compile error: at run time it would be a silent stall or two writers racing.
"""

from __future__ import annotations

import posixpath
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, get_args

from pydantic import ValidationError

from openral_cfg.compiler import cameras as cam
from openral_cfg.compiler.options import LaunchOptions
from openral_cfg.compiler.overrides import apply_param_overrides
from openral_cfg.compiler.params import (
    BridgeCamera,
    ComponentKind,
    GrabSpec,
    KernelPosture,
    LiftCamera,
    MujocoSimParams,
    ObjectDetectorParams,
    OctomapServerParams,
    Params,
    SafetyKernelParams,
    SimJoint,
    SimSensorBridgeParams,
    TaskControllerParams,
    TfBroadcast,
    VoxelBridgeParams,
    WorldStateParams,
)
from openral_cfg.compiler.plan import ComponentNode
from openral_cfg.compiler.posture import hand_links
from openral_cfg.description.models import (
    ROS_NAME_PATTERN,
    MjcfFacts,
    RobotDescription,
    SensorSpec,
)
from openral_cfg.diagnostics import Diagnostic, diag

TF = "/tf"
# /tf is the one topic with several publishers (as in ROS): each broadcaster owns its own
# frames. Every other topic has exactly one writer.
MULTI_PUBLISHER_TOPICS = frozenset({TF})

_NAME = re.compile(ROS_NAME_PATTERN)
_TOPIC = re.compile(r"^(/[A-Za-z][A-Za-z0-9_]*)+$")

Topics = tuple[tuple[str, ...], tuple[str, ...]]  # (publishes, subscribes)


JOINT_STATES = "/openral/joint_states"

# Plan order is start/step order at run time: ComponentKind lists the kinds in it.
COMPONENT_ORDER: tuple[ComponentKind, ...] = get_args(ComponentKind)


@dataclass(frozen=True)
class NodeInputs:
    """What every builder reads; derived once so the builders cannot disagree."""

    description: RobotDescription
    mjcf: MjcfFacts | None
    options: LaunchOptions
    path: str
    cameras: cam.CameraDerivation
    cloud_source: SensorSpec | None
    tfs: tuple[TfBroadcast, ...]
    posture: KernelPosture


# --- building -----------------------------------------------------------------------


def external_topics(inputs: NodeInputs) -> tuple[str, ...]:
    """What hardware drivers must publish for a robot without a sim: joint states, TF
    and every camera's topics (the segmentation stream only if the detector needs it)."""
    d = inputs.description
    if d.sim is not None:
        return ()
    topics = {JOINT_STATES, TF}
    for s in d.sensors:
        if s.modality == "rgb":
            topics.add(cam.image_topic(s.name))
        elif s.modality == "depth":
            topics |= {cam.depth_topic(s.name), cam.points_topic(s.name)}
    detection = inputs.cameras.detection
    if inputs.options.enable_object_detector and detection is not None:
        topics.add(cam.segmentation_topic(detection.sensor_id))
    return tuple(sorted(topics))


def build_nodes(
    inputs: NodeInputs, param_overrides: Mapping[str, Mapping[str, Any]]
) -> tuple[list[ComponentNode], list[Diagnostic]]:
    try:
        built = _component_params(inputs)
    except ValidationError as exc:
        # A description value the description model accepts but a component cannot run
        # with (e.g. a camera rate above the bridge's 1000 Hz): a finding, not a crash.
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"])
        return [], [
            diag(
                "OR414",
                f"robot.yaml value rejected by {exc.title}: {where}: {first['msg']}",
                path=inputs.path,
                hint="bring the value into the component's range",
            )
        ]
    final: dict[ComponentKind, Params] = {}
    found: list[Diagnostic] = []
    for kind in COMPONENT_ORDER:
        params = built.get(kind)
        if params is None:
            continue
        try:
            final[kind] = apply_param_overrides(params, param_overrides.get(kind, {}))
        except ValidationError as exc:
            found.append(
                diag("OR408", f"--set on {kind}: {exc.errors()[0]['msg']}", path=inputs.path)
            )
    _link_segmentation_rate(final)
    return [make_node(kind, params) for kind, params in final.items()], found


def _link_segmentation_rate(final: dict[ComponentKind, Params]) -> None:
    """The bridge renders the detector's segmentation at the detector's final rate (after
    --set), never faster than the camera: a frame the detector would skip is not drawn."""
    bridge, detector = final.get("sim_sensor_bridge"), final.get("object_detector")
    if not isinstance(bridge, SimSensorBridgeParams) or not isinstance(
        detector, ObjectDetectorParams
    ):
        return
    cameras = tuple(
        c.model_copy(update={"segmentation_rate_hz": min(c.rate_hz, detector.rate_hz)})
        if c.segmentation_topic is not None
        else c
        for c in bridge.cameras
    )
    final["sim_sensor_bridge"] = bridge.model_copy(update={"cameras": cameras})


def _component_params(inputs: NodeInputs) -> dict[ComponentKind, Params]:
    d, o = inputs.description, inputs.options
    out: dict[ComponentKind, Params] = {
        "task_controller": TaskControllerParams(
            home_joint_positions=dict(d.sim.home_joint_positions) if d.sim else {},
            grab=_grab_spec(inputs),
        ),
        "safety_kernel": _kernel(inputs),
    }
    if d.sim is not None:
        out["mujoco_sim"] = _mujoco_sim(inputs)
        out["sim_sensor_bridge"] = _bridge(inputs)
    if o.enable_octomap and inputs.cloud_source is not None:
        out["octomap_server"] = OctomapServerParams(
            map_frame=d.map_frame,
            sensor_frame=inputs.cloud_source.frame_id,
            cloud_topic=cam.points_topic(inputs.cloud_source.name),
        )
        out["voxel_bridge"] = VoxelBridgeParams(
            base_frame=d.base_frame,
            map_frame=d.map_frame,
            # The bridge's budget is the kernel's: the kernel must never receive more
            # cells than it promised to check within its deadline.
            max_cells=inputs.posture.world_voxel_max_cells,
        )
    detection = inputs.cameras.detection
    if o.enable_object_detector and detection is not None:
        out["object_detector"] = ObjectDetectorParams(
            sensor_id=detection.sensor_id,
            image_topic=detection.image_topic,
            segmentation_topic=cam.segmentation_topic(detection.sensor_id),
        )
        out["world_state"] = WorldStateParams(
            map_frame=d.map_frame,
            base_frame=d.base_frame,
            cameras=tuple(
                LiftCamera(sensor_id=s.name, frame_id=s.frame_id, intrinsics=s.intrinsics)
                for s in inputs.cameras.liftable
                if s.intrinsics is not None
            ),
        )
    return out


GRASP_TOPIC = "/openral/task/grasp"
OBJECTS_TOPIC = "/openral/world_state/detected_objects"
VOXELS_TOPIC = "/openral/world_voxels"


def _grab_spec(inputs: NodeInputs) -> GrabSpec | None:
    """The grab task's inputs, iff --grab was given (compile.py has rejected a robot or a
    flag set the task cannot run with)."""
    d, o, posture = inputs.description, inputs.options, inputs.posture
    if o.grab is None:
        return None
    grip = [j for j in d.joints if j.role == "gripper"]
    tcp_link = grip[0].parent_link
    depth = max(j.origin_xyz[2] for j in grip)
    return GrabSpec(
        label=o.grab,
        base_frame=d.base_frame,
        map_frame=d.map_frame,
        joints=d.joints,
        collision_geometry=d.collision_geometry,
        hand_links=hand_links(d.joints),
        tcp_link=tcp_link,
        # The pads' centre: past the finger joints' origin by the finger half length
        # (TaskControllerParams.finger_half_length_m's default).
        tcp_offset_xyz=(0.0, 0.0, round(depth + 0.027, 6)),
        gripper_max_opening_m=sum((j.position_limits or (0.0, 0.0))[1] for j in grip),
        speed_fraction=round(0.8 * posture.max_joint_speed_factor, 6),
        voxel_clearance_m=round(posture.world_voxel_margin_m + 0.01, 6),
        kernel_margin_m=posture.world_voxel_margin_m,
        grasp_lift_allowance_m=posture.grasp_lift_allowance_m,
        objects_topic=OBJECTS_TOPIC,
        voxels_topic=VOXELS_TOPIC,
        grasp_topic=GRASP_TOPIC if posture.grasp_exclusion else None,
    )


def _kernel(inputs: NodeInputs) -> SafetyKernelParams:
    d = inputs.description
    grasp = inputs.posture.grasp_exclusion
    return SafetyKernelParams(
        grasp_topic=GRASP_TOPIC if grasp else None,
        objects_topic=OBJECTS_TOPIC if grasp else None,
        posture=inputs.posture,
        base_frame=d.base_frame,
        map_frame=d.map_frame,
        joints=d.joints,
        collision_geometry=d.collision_geometry,
        allowed_collision_pairs=d.allowed_collision_pairs,
        # Subscribed only when the check runs: with the check off the kernel is exactly the
        # baseline and has no voxel input at all.
        voxels_topic="/openral/world_voxels" if inputs.posture.world_voxel_enabled else None,
    )


def _mujoco_sim(inputs: NodeInputs) -> MujocoSimParams:
    d = inputs.description
    assert d.sim is not None
    robot_dir = posixpath.dirname(inputs.path)
    return MujocoSimParams(
        robot_mjcf=posixpath.normpath(posixpath.join(robot_dir, d.sim.mjcf)),
        scene=inputs.options.scene,
        base_body=d.sim.base_body,
        base_frame=d.base_frame,
        odom_frame=d.odom_frame,
        map_frame=d.map_frame,
        joints=tuple(
            SimJoint(name=j.name, sim_joint_name=j.sim_joint_name, role=j.role)
            for j in d.joints
            if j.movable and j.sim_joint_name is not None
        ),
        home_joint_positions=dict(d.sim.home_joint_positions),
        start=inputs.options.start,
    )


def _bridge(inputs: NodeInputs) -> SimSensorBridgeParams:
    d = inputs.description
    assert d.sim is not None
    detection = inputs.cameras.detection
    segmented = (
        detection.sensor_id if (detection and inputs.options.enable_object_detector) else None
    )
    return SimSensorBridgeParams(
        base_frame=d.base_frame,
        base_body=d.sim.base_body,
        cameras=tuple(_bridge_camera(s, segmented) for s in cam.bridged_cameras(d, inputs.mjcf)),
        tf_broadcasts=inputs.tfs,
    )


def _bridge_camera(s: SensorSpec, segmented: str | None) -> BridgeCamera:
    assert s.intrinsics is not None and s.metadata.mjcf_camera is not None
    rgb = s.modality == "rgb"
    seg = s.name == segmented
    return BridgeCamera(
        sensor=s.name,
        modality="rgb" if rgb else "depth",
        mjcf_camera=s.metadata.mjcf_camera,
        frame_id=s.frame_id,
        intrinsics=s.intrinsics,
        rate_hz=s.rate_hz,
        range_min_m=s.range_min_m,
        range_max_m=s.range_max_m,
        image_topic=cam.image_topic(s.name) if rgb else None,
        depth_topic=None if rgb else cam.depth_topic(s.name),
        points_topic=None if rgb else cam.points_topic(s.name),
        # Ground-truth segmentation is rendered only for the camera the detector reads.
        segmentation_topic=cam.segmentation_topic(s.name) if seg else None,
    )


# --- wiring and checks ------------------------------------------------------------


def wiring(params: Params) -> Topics:
    """(publishes, subscribes) of a component, read from its own params."""
    match params:
        case MujocoSimParams():
            return (params.joint_states_topic, TF), (params.command_topic,)
        case SimSensorBridgeParams():
            streams = [
                t
                for c in params.cameras
                for t in (c.image_topic, c.segmentation_topic, c.depth_topic, c.points_topic)
                if t is not None
            ]
            return (*([TF] if params.tf_broadcasts else []), *streams), ()
        case OctomapServerParams():
            return (params.octree_topic,), (params.cloud_topic, TF)
        case VoxelBridgeParams():
            return (params.voxels_topic,), (params.octree_topic, TF)
        case ObjectDetectorParams():
            return (params.detections_topic,), (params.image_topic, params.segmentation_topic)
        case WorldStateParams():
            return (params.objects_topic,), (params.detections_topic, params.voxels_topic, TF)
        case SafetyKernelParams():
            # The voxel input exists only when the check runs: with it off, the kernel is
            # exactly the baseline kernel, not one that reads voxels and ignores them.
            voxels = (params.voxels_topic,) if params.voxels_topic is not None else ()
            grasp = tuple(t for t in (params.grasp_topic, params.objects_topic) if t)
            inputs = (params.joint_states_topic, params.command_in_topic, TF, *voxels, *grasp)
            return (params.command_out_topic, params.status_topic), inputs
        case TaskControllerParams():
            g = params.grab
            if g is None:
                return (params.command_topic,), (params.joint_states_topic,)
            pubs = (params.command_topic, *((g.grasp_topic,) if g.grasp_topic else ()))
            return pubs, (params.joint_states_topic, g.objects_topic, g.voxels_topic, TF)
    raise TypeError(f"no wiring for {type(params).__name__}")


def node_topics(params: Params) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """A node's (publishes, subscribes) as the plan records them: sorted, unique. The
    runtime re-derives them with this to check a plan file's declared lists."""
    pubs, subs = wiring(params)
    return tuple(sorted(set(pubs))), tuple(sorted(set(subs)))


def make_node(kind: ComponentKind, params: Params, name: str | None = None) -> ComponentNode:
    """A plan node; its name is its kind unless told otherwise."""
    pubs, subs = node_topics(params)
    return ComponentNode(
        name=name or kind,
        kind=kind,
        params=params.model_dump(mode="json"),
        publishes=pubs,
        subscribes=subs,
    )


def check_graph(
    nodes: Sequence[ComponentNode], external_topics: Iterable[str], path: str
) -> list[Diagnostic]:
    """OR409..OR412 over the whole graph; every problem, not just the first."""
    external = tuple(external_topics)
    found: list[Diagnostic] = []
    seen: set[str] = set()
    for node in nodes:
        if not _NAME.match(node.name):
            found.append(
                diag("OR411", f"component name {node.name!r} is not a ROS name", path=path)
            )
        if node.name in seen:
            found.append(
                diag(
                    "OR412",
                    f"two components are named {node.name}",
                    path=path,
                    hint="give each component a unique name",
                )
            )
        seen.add(node.name)
    for topic in sorted({*external, *(t for n in nodes for t in (*n.publishes, *n.subscribes))}):
        if not _TOPIC.match(topic):
            found.append(diag("OR411", f"topic {topic!r} is not a valid ROS topic name", path=path))
    publishers = _publishers(nodes, external)
    for topic, names in sorted(publishers.items()):
        if len(names) > 1 and topic not in MULTI_PUBLISHER_TOPICS:
            found.append(
                diag(
                    "OR410",
                    f"topic {topic} has {len(names)} publishers: {', '.join(names)}",
                    path=path,
                    hint="every topic but /tf has exactly one publisher",
                )
            )
    for node in nodes:
        for topic in node.subscribes:
            if topic not in publishers:
                found.append(
                    diag(
                        "OR409",
                        f"{node.name} subscribes to {topic}, which nothing publishes",
                        path=path,
                    )
                )
    return found


def _publishers(nodes: Sequence[ComponentNode], external: tuple[str, ...]) -> dict[str, list[str]]:
    # External topics (hardware drivers) count as published by "external".
    out: dict[str, list[str]] = {t: ["external"] for t in external}
    for node in nodes:
        for topic in node.publishes:
            out.setdefault(topic, []).append(node.name)
    return out
