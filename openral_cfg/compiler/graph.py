"""The component graph: building the nodes, their topics, and the compile-time checks.

Each node's params are filled from the description, the derived cameras and posture, and
the validated `--set` overrides; nothing here decides *whether* a component runs beyond
what the options and the description say (the rejections live in compile.py).

Wiring is read from the params (never restated), so a node cannot claim one topic in
the plan and use another at run time. The checks make a dangling or doubly-driven topic
a compile error: at run time it would be a silent stall or two writers racing.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from pydantic import ValidationError

from openral_cfg import kinds
from openral_cfg import topics as T
from openral_cfg.compiler.overrides import apply_param_overrides
from openral_cfg.compiler.plan import ComponentNode, TopicDecl
from openral_cfg.contracts.params import Params
from openral_cfg.description.models import ROS_NAME_PATTERN
from openral_cfg.diagnostics import Diagnostic, diag
from openral_cfg.kinds import object_detector, sim_sensor_bridge, typed_wiring
from openral_cfg.kinds.object_detector import ObjectDetectorParams
from openral_cfg.kinds.sim_sensor_bridge import SimSensorBridgeParams
from openral_cfg.kinds.spec import NodeInputs

_NAME = re.compile(ROS_NAME_PATTERN)
_TOPIC = re.compile(r"^(/[A-Za-z][A-Za-z0-9_]*)+$")

Topics = tuple[tuple[str, ...], tuple[str, ...]]  # (publishes, subscribes)


# --- building -----------------------------------------------------------------------


def external_topics(inputs: NodeInputs) -> tuple[str, ...]:
    """What hardware drivers must publish for a robot without a sim: joint states, TF
    and every camera's topics (the segmentation stream only if the detector needs it)."""
    d = inputs.description
    if d.sim is not None:
        return ()
    topics = {T.JOINT_STATES, T.TF, T.TF_STATIC}
    for s in d.sensors:
        if s.modality == "rgb":
            topics.add(T.image_topic(s.name))
        elif s.modality == "depth":
            topics |= {T.depth_topic(s.name), T.points_topic(s.name)}
    detection = inputs.cameras.detection
    if inputs.options.enable_object_detector and detection is not None:
        topics.add(T.segmentation_topic(detection.sensor_id))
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
    final: dict[str, Params] = {}
    found: list[Diagnostic] = []
    for kind in kinds.KIND_NAMES:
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


def _link_segmentation_rate(final: dict[str, Params]) -> None:
    """The bridge renders the detector's segmentation at the detector's final rate (after
    --set), never faster than the camera: a frame the detector would skip is not drawn."""
    bridge_kind = sim_sensor_bridge.KIND.name
    bridge, detector = final.get(bridge_kind), final.get(object_detector.KIND.name)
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
    final[bridge_kind] = bridge.model_copy(update={"cameras": cameras})


def _component_params(inputs: NodeInputs) -> dict[str, Params]:
    """Each present kind's params, from its own declaration (openral_cfg/kinds)."""
    return {k.name: k.build(inputs) for k in kinds.KINDS if k.present(inputs)}


# --- wiring and checks ------------------------------------------------------------


def wiring(params: Params) -> Topics:
    """(publishes, subscribes) topic names of a component, read from its own params."""
    pubs, subs = typed_wiring(params)
    return tuple(t for t, _ in pubs), tuple(t for t, _ in subs)




def topic_table(nodes: Sequence[ComponentNode], path: str
                ) -> tuple[tuple[TopicDecl, ...], list[Diagnostic]]:
    """Every topic a node publishes or subscribes, with its one message type (OR440 when
    two ports disagree on a topic's type: one side could not decode the other)."""
    seen: dict[str, tuple[str, str]] = {}  # topic -> (type, first node declaring it)
    found: list[Diagnostic] = []
    for node in nodes:
        params = kinds.PARAMS_BY_KIND[node.kind].model_validate(node.params)
        pubs, subs = typed_wiring(params)
        for topic, msg_type in (*pubs, *subs):
            first = seen.setdefault(topic, (msg_type, node.name))
            if first[0] != msg_type:
                found.append(diag(
                    "OR440", f"{node.name} declares {topic} as {msg_type} but {first[1]} "
                    f"declares it as {first[0]}", path=path,
                    hint="every port of a topic carries the same ROS 2 message type"))
    return tuple(TopicDecl(name=t, msg_type=ty, qos=T.topic_qos(t, ty))  # type: ignore[arg-type]
                 for t, (ty, _) in sorted(seen.items())), found


def node_topics(params: Params) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """A node's (publishes, subscribes) as the plan records them: sorted, unique. The
    runtime re-derives them with this to check a plan file's declared lists."""
    pubs, subs = wiring(params)
    return tuple(sorted(set(pubs))), tuple(sorted(set(subs)))


def make_node(kind: str, params: Params, name: str | None = None) -> ComponentNode:
    """A plan node; its name is its kind unless told otherwise."""
    pubs, subs = node_topics(params)
    return ComponentNode(
        name=name or kind,
        kind=kind,  # type: ignore[arg-type]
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
        if len(names) > 1 and topic not in T.MULTI_PUBLISHER_TOPICS:
            found.append(
                diag(
                    "OR410",
                    f"topic {topic} has {len(names)} publishers: {', '.join(names)}",
                    path=path,
                    hint="every topic but /tf and /tf_static has exactly one publisher",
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
