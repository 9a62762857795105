"""The wire form of every in-process message: the ROS 2 message its topic declares.

In-process the bus passes the decoded dataclasses of ``runtime/messages.py`` (no
serialisation cost); this module is the exact mapping to and from the plan's declared
ROS 2 type (``RuntimePlan.topics``), used by the recorder, the round-trip tests and any
transport that crosses a process boundary.

``encode(msg)`` needs only the message. ``decode(ros, ctx)`` may need what the ROS type
does not carry but the plan does, exactly as a ROS consumer pairs an image with its
CameraInfo: ``TopicContext`` gives, per topic, the camera (sensor name and the intrinsics
the bridge renders with) and the publishing component. Decoding what ``encode`` produced
gives back an equal message (``tests/unit/test_wire.py`` and ``tests/sim/test_record.py``
check every message of real runs); the only inexact fields are a transform's rotation
(matrix -> quaternion -> matrix, ~1e-16) and a 2-D box's corners (centre/size, ~1e-13 px).

Mapping notes (what is not one-to-one and why):
- depth: 32FC1 metres with NaN for "no return" (REP 118); in-process 0 means no return.
- joint commands: JointTrajectory with one point and ``time_from_start`` 0; the sender
  (``source``) is the topic's one publisher, as in ROS.
- kernel status: one DiagnosticStatus (level OK/WARN/ERROR for ok/rejected/estop|refused,
  ``name`` the kernel, ``message`` the detail) whose KeyValues hold state, kind, step and
  the E-stop's links, cell, min distance and extra figures (floats as ``repr``, exact).
- grasp declaration: openral_msgs/GraspDeclaration; the sender is the topic's publisher.
- projected map: nav_msgs/OccupancyGrid, data row-major x fastest; its resolution is a
  float32 on the wire, decoded to the 7 significant digits it carries (0.05 stays 0.05).
- octree: octomap_msgs/Octomap with OctoMap's own binary serialisation (binary = true,
  id "OcTree"), as octomap_server publishes ``octomap_binary``.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from openral_cfg import msgs
from openral_cfg import topics as T
from openral_cfg.compiler.plan import RuntimePlan
from openral_cfg.contracts import messages as m
from openral_cfg.geometry import Pinhole
from openral_cfg.kinds import PARAMS_BY_KIND
from openral_cfg.kinds import safety_kernel as kernel_kind
from openral_cfg.kinds.object_detector import ObjectDetectorParams
from openral_cfg.kinds.sim_sensor_bridge import BridgeCamera, SimSensorBridgeParams
from openral_cfg.kinds.world_state import WorldStateParams
from openral_cfg.msgs import convert as cv

OCTOMAP_HEADER = ("# Octomap OcTree binary file\n"
                  "# (feel free to add / change comments, but leave the first line as it is!)\n"
                  "#\nid {id}\nsize {size}\nres {res}\ndata\n")


@dataclass(frozen=True)
class CameraWire(Pinhole):
    """What a camera topic's consumer knows from the camera's CameraInfo: the pinhole of
    the image as rendered, its sensor and its frame."""

    sensor: str = ""
    frame_id: str = ""


@dataclass(frozen=True)
class TopicContext:
    topic: str
    publisher: str = ""
    camera: CameraWire | None = None


@dataclass(frozen=True)
class WireContext:
    """Per topic of a plan: its publisher and, for camera streams and detections, the
    camera. Built from the plan alone."""

    topics: dict[str, TopicContext] = field(default_factory=dict)

    def of(self, topic: str) -> TopicContext:
        return self.topics.get(topic, TopicContext(topic))


def _scaled(cam: BridgeCamera, scale: float) -> CameraWire:
    # The bridge's own rule (Pinhole.scaled): the rounded size rules.
    k = Pinhole.of(cam.intrinsics).scaled(scale)
    return CameraWire(k.width, k.height, k.fx, k.fy, k.cx, k.cy, cam.sensor, cam.frame_id)


def wire_context(plan: RuntimePlan) -> WireContext:
    topics: dict[str, TopicContext] = {}
    cams: dict[str, CameraWire] = {}
    for node in plan.components:
        for topic in node.publishes:
            topics.setdefault(topic, TopicContext(topic, publisher=node.name))
        if PARAMS_BY_KIND[node.kind] is SimSensorBridgeParams:
            bridge = node.typed(SimSensorBridgeParams)
            for c in bridge.cameras:
                wire = _scaled(c, bridge.render_scale)
                cams[c.sensor] = wire
                for t in (c.image_topic, c.depth_topic, c.points_topic, c.segmentation_topic):
                    if t is not None:
                        topics[t] = TopicContext(t, node.name, wire)
    for node in plan.components:
        # hardware robots: the plan's unscaled intrinsics
        if PARAMS_BY_KIND[node.kind] is WorldStateParams:
            for lc in node.typed(WorldStateParams).cameras:
                k = lc.intrinsics
                cams.setdefault(lc.sensor_id, CameraWire(k.width, k.height, k.fx, k.fy, k.cx,
                                                         k.cy, lc.sensor_id, lc.frame_id))
    for node in plan.components:
        if PARAMS_BY_KIND[node.kind] is ObjectDetectorParams:
            det = node.typed(ObjectDetectorParams)
            topics[det.detections_topic] = TopicContext(det.detections_topic, node.name,
                                                        cams.get(det.sensor_id))
    return WireContext(topics)


# -- encode -------------------------------------------------------------------------------

def _ros(name: str) -> Any:
    return msgs.message_class(name)


def _joint_state(msg: m.JointState) -> Any:
    return _ros(T.JOINT_STATE_MSG)(
        header=cv.header(msg.stamp, ""), name=list(msg.names),
        position=np.asarray(msg.positions, dtype=np.float64).copy(),
        velocity=np.asarray(msg.velocities, dtype=np.float64).copy(),
        effort=np.zeros(0, dtype=np.float64))


def _joint_command(msg: m.JointCommand) -> Any:
    point = _ros("trajectory_msgs/msg/JointTrajectoryPoint")(
        positions=np.asarray(msg.positions, dtype=np.float64).copy(),
        velocities=np.zeros(0), accelerations=np.zeros(0), effort=np.zeros(0),
        time_from_start=_ros("builtin_interfaces/msg/Duration")(sec=0, nanosec=0))
    return _ros(T.JOINT_TRAJECTORY_MSG)(header=cv.header(msg.stamp, ""),
                                       joint_names=list(msg.names), points=[point])


def _tf(msg: m.TFMessage) -> Any:
    ts = _ros("geometry_msgs/msg/TransformStamped")
    return _ros(T.TF_MSG)(transforms=[
        ts(header=cv.header(t.stamp, t.parent), child_frame_id=t.child,
           transform=cv.transform_msg(t.matrix)) for t in msg.transforms])


def _image(msg: m.Image) -> Any:
    return cv.image_msg(msg.stamp, msg.frame_id, msg.data, "rgb8")


def _depth(msg: m.DepthImage) -> Any:
    data = np.asarray(msg.data, dtype=np.float32)
    return cv.image_msg(msg.stamp, msg.frame_id, np.where(data > 0, data, np.nan), "32FC1")


def _points(msg: m.PointCloud) -> Any:
    return cv.point_cloud2_msg(msg.stamp, msg.frame_id, msg.points)


def _segmentation(msg: m.Segmentation) -> Any:
    vc = _ros("vision_msgs/msg/VisionClass")
    labels = _ros("vision_msgs/msg/LabelInfo")(
        header=cv.header(msg.stamp, ""), threshold=0.0,
        class_map=[vc(class_id=int(k), class_name=v) for k, v in sorted(msg.labels.items())])
    return _ros(T.SEGMENTATION_MSG)(
        header=cv.header(msg.stamp, ""), ids=cv.image_msg(msg.stamp, "", msg.ids, "32SC1"),
        labels=labels)


def _octree(msg: m.OctreeHandle) -> Any:
    tree = msg.tree
    data = binary_from_snapshot(tree) if isinstance(tree, OctreeSnapshot) else octree_binary(tree)
    return _ros(T.OCTOMAP_MSG)(header=cv.header(msg.stamp, msg.frame_id), binary=True,
                              id="OcTree", resolution=float(msg.resolution),
                              data=np.frombuffer(data, dtype=np.int8).copy())


def _voxels(msg: m.VoxelGrid) -> Any:
    point = _ros("geometry_msgs/msg/Point")
    o = np.asarray(msg.origin, dtype=float)
    return _ros(T.VOXEL_GRID_MSG)(
        header=cv.header(msg.stamp, msg.frame_id), origin=point(x=o[0], y=o[1], z=o[2]),
        resolution=float(msg.resolution), size=np.asarray(msg.size, dtype=np.uint32),
        occupancy=np.ascontiguousarray(msg.occupancy, dtype=np.uint8).ravel().copy(),
        status=msg.status, detail=msg.detail)


def _occupancy(msg: m.OccupancyGrid) -> Any:
    cells = np.asarray(msg.cells, dtype=np.int8)
    nx, ny = cells.shape
    o = np.asarray(msg.origin, dtype=float)
    info = _ros("nav_msgs/msg/MapMetaData")(
        map_load_time=cv.header(msg.stamp, "").stamp, resolution=float(msg.resolution),
        width=nx, height=ny, origin=cv.pose_msg((float(o[0]), float(o[1]), 0.0)))
    return _ros(T.OCCUPANCY_GRID_MSG)(header=cv.header(msg.stamp, msg.frame_id), info=info,
                                      data=np.ascontiguousarray(cells.T).ravel().copy())


def _hypothesis(label: str, score: float) -> Any:
    pose = _ros("geometry_msgs/msg/PoseWithCovariance")(pose=cv.pose_msg((0.0, 0.0, 0.0)),
                                                        covariance=np.zeros(36))
    return _ros("vision_msgs/msg/ObjectHypothesisWithPose")(
        hypothesis=_ros("vision_msgs/msg/ObjectHypothesis")(class_id=label, score=float(score)),
        pose=pose)


def _detections(msg: m.Detections) -> Any:
    d2 = _ros("vision_msgs/msg/Detection2D")
    box = _ros("vision_msgs/msg/BoundingBox2D")
    pose2 = _ros("vision_msgs/msg/Pose2D")
    pt2 = _ros("vision_msgs/msg/Point2D")
    frame = ""
    out = []
    for i, d in enumerate(msg.detections):
        x0, y0, x1, y1 = d.bbox_xyxy
        out.append(d2(header=cv.header(d.stamp, frame), id=str(i),
                      results=[_hypothesis(d.label, d.confidence)],
                      bbox=box(center=pose2(position=pt2(x=(x0 + x1) / 2, y=(y0 + y1) / 2),
                                            theta=0.0),
                               size_x=x1 - x0, size_y=y1 - y0)))
    return _ros(T.DETECTION2D_ARRAY_MSG)(header=cv.header(msg.stamp, frame), detections=out)


def _world_objects(msg: m.WorldObjects) -> Any:
    d3 = _ros("vision_msgs/msg/Detection3D")
    box = _ros("vision_msgs/msg/BoundingBox3D")
    vec = _ros("geometry_msgs/msg/Vector3")
    frame = msg.objects[0].frame_id if msg.objects else ""
    objects = _ros(T.DETECTION3D_ARRAY_MSG)(header=cv.header(msg.stamp, frame), detections=[
        d3(header=cv.header(o.last_seen, o.frame_id), id=str(o.track_id),
           results=[_hypothesis(o.label, o.confidence)],
           bbox=box(center=cv.pose_msg(o.xyz), size=vec(x=o.extent[0], y=o.extent[1],
                                                        z=o.extent[2])))
        for o in msg.objects])
    skip = _ros("openral_msgs/msg/SkippedDetection")
    pose, point, quat = (_ros("geometry_msgs/msg/Pose"), _ros("geometry_msgs/msg/Point"),
                         _ros("geometry_msgs/msg/Quaternion"))

    def geometry(o: m.DetectedObject) -> Any:
        c, z, yaw = o.geometry_centre, o.geometry_size, o.geometry_yaw
        if c is None or z is None or yaw is None:
            return box(center=cv.pose_msg((0.0, 0.0, 0.0)), size=vec(x=0.0, y=0.0, z=0.0))
        return box(center=pose(position=point(x=c[0], y=c[1], z=c[2]),
                               orientation=quat(x=0.0, y=0.0, z=float(np.sin(yaw / 2)),
                                                w=float(np.cos(yaw / 2)))),
                   size=vec(x=z[0], y=z[1], z=z[2]))

    return _ros(T.WORLD_OBJECTS_MSG)(
        header=cv.header(msg.stamp, frame), objects=objects,
        observations=np.array([o.observations for o in msg.objects], dtype=np.uint32),
        skipped=[skip(label=s.label, sensor_id=s.sensor_id, stamp=cv.to_time(s.stamp),
                      reason=s.reason, detail=s.detail) for s in msg.skipped],
        has_geometry=np.array([o.geometry_size is not None for o in msg.objects], dtype=bool),
        geometry=[geometry(o) for o in msg.objects],
        geometry_yaw=np.array([o.geometry_yaw if o.geometry_yaw is not None else 0.0
                               for o in msg.objects], dtype=np.float64),
        held=np.array([o.held for o in msg.objects], dtype=bool))


def _geometry_of(g: Any, yaw: float) -> dict[str, Any]:
    c, z = g.center.position, g.size
    return {"geometry_centre": (c.x, c.y, c.z), "geometry_size": (z.x, z.y, z.z),
            "geometry_yaw": float(yaw)}


def _grasp(msg: m.GraspDeclaration) -> Any:
    return _ros(T.GRASP_DECLARATION_MSG)(header=cv.header(msg.stamp, ""),
                                        track_id=int(msg.track_id), label=msg.label,
                                        active=bool(msg.active))


_LEVEL = {"ok": 0, "rejected": 1, "estop": 2, "refused": 2}


def _kernel_status(msg: m.KernelStatus, publisher: str = kernel_kind.KIND.name) -> Any:
    kv = _ros("diagnostic_msgs/msg/KeyValue")
    values = [kv(key="state", value=msg.state), kv(key="kind", value=msg.kind),
              kv(key="reason", value=msg.reason),
              kv(key="step", value=str(msg.step)),
              kv(key="links", value=json.dumps(list(msg.links)))]
    if msg.cell is not None:
        values.append(kv(key="cell", value=json.dumps(list(msg.cell))))
    if msg.min_distance_m is not None:
        values.append(kv(key="min_distance_m", value=repr(float(msg.min_distance_m))))
    values += [kv(key=f"extra.{k}", value=repr(float(v))) for k, v in sorted(msg.extra.items())]
    status = _ros("diagnostic_msgs/msg/DiagnosticStatus")(
        level=_LEVEL[msg.state], name=publisher, message=msg.detail,
        hardware_id="", values=values)
    return _ros(T.DIAGNOSTIC_ARRAY_MSG)(header=cv.header(msg.stamp, ""), status=[status])


ENCODERS: dict[type, tuple[str, Callable[[Any], Any]]] = {
    m.JointState: (T.JOINT_STATE_MSG, _joint_state),
    m.JointCommand: (T.JOINT_TRAJECTORY_MSG, _joint_command),
    m.TFMessage: (T.TF_MSG, _tf),
    m.Image: (T.IMAGE_MSG, _image),
    m.DepthImage: (T.IMAGE_MSG, _depth),
    m.PointCloud: (T.POINT_CLOUD2_MSG, _points),
    m.Segmentation: (T.SEGMENTATION_MSG, _segmentation),
    m.OctreeHandle: (T.OCTOMAP_MSG, _octree),
    m.VoxelGrid: (T.VOXEL_GRID_MSG, _voxels),
    m.OccupancyGrid: (T.OCCUPANCY_GRID_MSG, _occupancy),
    m.Detections: (T.DETECTION2D_ARRAY_MSG, _detections),
    m.WorldObjects: (T.WORLD_OBJECTS_MSG, _world_objects),
    m.KernelStatus: (T.DIAGNOSTIC_ARRAY_MSG, _kernel_status),
    m.GraspDeclaration: (T.GRASP_DECLARATION_MSG, _grasp),
}


# The classes' wire types are declared once, in messages.WIRE_TYPE.
assert {c: t for c, (t, _) in ENCODERS.items()} == m.WIRE_TYPE


def wire_type(msg: Any) -> str:
    """The ROS 2 type an in-process message travels as."""
    return ENCODERS[type(msg)][0]


def encode(msg: Any, ctx: TopicContext | None = None) -> tuple[str, Any]:
    """(ROS 2 type name, rosbags message) for an in-process message."""
    msg_type, fn = ENCODERS[type(msg)]
    if isinstance(msg, m.KernelStatus) and ctx is not None and ctx.publisher:
        return msg_type, _kernel_status(msg, ctx.publisher)
    return msg_type, fn(msg)


# -- decode -------------------------------------------------------------------------------

def _need_camera(ctx: TopicContext) -> CameraWire:
    if ctx.camera is None:
        raise ValueError(f"{ctx.topic}: the plan names no camera for this topic")
    return ctx.camera


def decode(msg_type: str, ros: Any, ctx: TopicContext) -> Any:
    """The in-process message for a ROS message received on ``ctx.topic``."""
    if msg_type == T.JOINT_STATE_MSG:
        return m.JointState(stamp=cv.from_time(ros.header.stamp), names=tuple(ros.name),
                            positions=np.asarray(ros.position, dtype=float).copy(),
                            velocities=np.asarray(ros.velocity, dtype=float).copy())
    if msg_type == T.JOINT_TRAJECTORY_MSG:
        if len(ros.points) != 1:
            raise ValueError(f"{ctx.topic}: a joint command has exactly one point")
        return m.JointCommand(stamp=cv.from_time(ros.header.stamp), names=tuple(ros.joint_names),
                              positions=np.asarray(ros.points[0].positions, float).copy(),
                              source=ctx.publisher)
    if msg_type == T.TF_MSG:
        tfs = tuple(m.TransformStamped(cv.from_time(t.header.stamp), t.header.frame_id,
                                       t.child_frame_id, cv.transform_matrix(t.transform))
                    for t in ros.transforms)
        return m.TFMessage(stamp=max((t.stamp for t in tfs), default=0.0), transforms=tfs)
    if msg_type == T.IMAGE_MSG:
        cam = _need_camera(ctx)
        stamp, frame = cv.from_time(ros.header.stamp), ros.header.frame_id
        data = cv.image_array(ros)
        if ros.encoding == "rgb8":
            return m.Image(stamp, cam.sensor, frame, data, cam.fx, cam.fy, cam.cx, cam.cy)
        if ros.encoding == "32FC1":
            depth = np.where(np.isfinite(data), data, 0.0).astype(np.float32)
            return m.DepthImage(stamp, cam.sensor, frame, depth, cam.fx, cam.fy, cam.cx, cam.cy)
        raise ValueError(f"{ctx.topic}: unsupported image encoding {ros.encoding!r}")
    if msg_type == T.POINT_CLOUD2_MSG:
        cam = _need_camera(ctx)
        return m.PointCloud(cv.from_time(ros.header.stamp), cam.sensor, ros.header.frame_id,
                            cv.point_cloud2_xyz(ros))
    if msg_type == T.SEGMENTATION_MSG:
        cam = _need_camera(ctx)
        return m.Segmentation(cv.from_time(ros.header.stamp), cam.sensor,
                              cv.image_array(ros.ids).astype(np.int32),
                              {int(c.class_id): c.class_name for c in ros.labels.class_map})
    if msg_type == T.OCTOMAP_MSG:
        return octree_handle(ros)
    if msg_type == T.VOXEL_GRID_MSG:
        size = tuple(int(v) for v in ros.size)
        occ = np.asarray(ros.occupancy, dtype=np.uint8)
        occ = occ.reshape(size) if occ.size == size[0] * size[1] * size[2] and occ.size \
            else np.zeros((0, 0, 0), dtype=np.uint8)
        return m.VoxelGrid(stamp=cv.from_time(ros.header.stamp), frame_id=ros.header.frame_id,
                           origin=np.array([ros.origin.x, ros.origin.y, ros.origin.z]),
                           resolution=float(ros.resolution), size=size,  # type: ignore[arg-type]
                           occupancy=occ.copy(), status=ros.status, detail=ros.detail)
    if msg_type == T.OCCUPANCY_GRID_MSG:
        nx, ny = int(ros.info.width), int(ros.info.height)
        data = np.asarray(ros.data, dtype=np.int8)
        cells = data.reshape(ny, nx).T if data.size == nx * ny \
            else np.zeros((0, 0), dtype=np.int8)
        p = ros.info.origin.position
        return m.OccupancyGrid(stamp=cv.from_time(ros.header.stamp),
                               frame_id=ros.header.frame_id, origin=np.array([p.x, p.y]),
                               # float32 on the wire: back to the 7 digits it carries
                               resolution=float(f"{float(ros.info.resolution):.7g}"),
                               cells=cells.copy())
    if msg_type == T.DETECTION2D_ARRAY_MSG:
        cam = _need_camera(ctx)
        dets = []
        for d in ros.detections:
            c, hx, hy = d.bbox.center.position, d.bbox.size_x / 2, d.bbox.size_y / 2
            hyp = d.results[0].hypothesis
            dets.append(m.Detection2D(
                label=hyp.class_id, confidence=float(hyp.score),
                bbox_xyxy=(c.x - hx, c.y - hy, c.x + hx, c.y + hy), sensor_id=cam.sensor,
                stamp=cv.from_time(d.header.stamp), image_width=cam.width,
                image_height=cam.height))
        return m.Detections(stamp=cv.from_time(ros.header.stamp), sensor_id=cam.sensor,
                            detections=tuple(dets))
    if msg_type == T.WORLD_OBJECTS_MSG:
        objs = tuple(
            m.DetectedObject(
                track_id=int(d.id), label=d.results[0].hypothesis.class_id,
                xyz=(d.bbox.center.position.x, d.bbox.center.position.y,
                     d.bbox.center.position.z),
                extent=(d.bbox.size.x, d.bbox.size.y, d.bbox.size.z),
                confidence=float(d.results[0].hypothesis.score), frame_id=d.header.frame_id,
                observations=int(n), last_seen=cv.from_time(d.header.stamp),
                held=bool(held), **_geometry_of(g, yaw) if has else {})
            for d, n, has, g, yaw, held in zip(ros.objects.detections, ros.observations,
                                               ros.has_geometry, ros.geometry,
                                               ros.geometry_yaw, ros.held, strict=True))
        skipped = tuple(m.SkippedDetection(s.label, s.sensor_id, cv.from_time(s.stamp),
                                           s.reason, s.detail) for s in ros.skipped)
        return m.WorldObjects(stamp=cv.from_time(ros.header.stamp), objects=objs,
                              skipped=skipped)
    if msg_type == T.GRASP_DECLARATION_MSG:
        # The sender is the topic's one publisher, as for joint commands.
        return m.GraspDeclaration(stamp=cv.from_time(ros.header.stamp),
                                  track_id=int(ros.track_id), label=ros.label,
                                  active=bool(ros.active), source=ctx.publisher)
    if msg_type == T.DIAGNOSTIC_ARRAY_MSG:
        st = ros.status[0]
        v = {kv.key: kv.value for kv in st.values}
        return m.KernelStatus(
            stamp=cv.from_time(ros.header.stamp), state=v["state"],  # type: ignore[arg-type]
            kind=v["kind"], detail=st.message, step=int(v["step"]),  # type: ignore[arg-type]
            links=tuple(json.loads(v["links"])),
            cell=tuple(json.loads(v["cell"])) if "cell" in v else None,  # type: ignore[arg-type]
            min_distance_m=float(v["min_distance_m"]) if "min_distance_m" in v else None,
            extra={k[6:]: float(x) for k, x in v.items() if k.startswith("extra.")},
            reason=v.get("reason", ""))
    raise ValueError(f"{ctx.topic}: no decoder for {msg_type}")


# -- octree (OctoMap's own binary serialisation) ------------------------------------------

@dataclass(frozen=True)
class OctreeSnapshot:
    """A live tree's full OctoMap serialisation (``.ot`` file bytes) and the thresholds a
    ``.ot`` does not hold: what a recorder hands to another process (picklable)."""

    full: bytes
    resolution: float
    occupancy_thres: float
    clamping_min: float
    clamping_max: float


def octree_snapshot(tree: Any) -> OctreeSnapshot:
    """The tree as it is now, through OctoMap's const ``write`` (~0.4 ms for 5k nodes).
    A snapshot is its own snapshot (a pipelined run's worker takes it at publish time)."""
    if isinstance(tree, OctreeSnapshot):
        return tree
    tmp = tempfile.mkdtemp(prefix="openral-octree-")
    path = os.path.join(tmp, "tree.ot")
    try:
        if not tree.write(path):
            raise RuntimeError("OctoMap could not serialise the tree")
        with open(path, "rb") as fh:
            full = fh.read()
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path)
        with contextlib.suppress(OSError):
            os.rmdir(tmp)
    return OctreeSnapshot(full, float(tree.getResolution()), float(tree.getOccupancyThres()),
                          float(tree.getClampingThresMin()), float(tree.getClampingThresMax()))


def detached(msg: Any) -> Any:
    """``msg`` without live state, for another process: an octree handle's tree becomes
    its snapshot as of now (a pipelined run's worker, runtime/pipeline.py, hands its
    outputs over this way; everything else is plain data already)."""
    if isinstance(msg, m.OctreeHandle) and not isinstance(msg.tree, OctreeSnapshot):
        from dataclasses import replace

        return replace(msg, tree=octree_snapshot(msg.tree))
    return msg


def octree_binary(tree: Any) -> bytes:
    """The tree's binary data as ``octomap_msgs::binaryMapToMsg`` puts it in ``data``: the
    body of a ``.bt`` file after its header. pyoctomap writes only to files.

    OctoMap's (non-const) ``writeBinary`` first turns the tree into its maximum-likelihood
    form in place (every log-odds to a clamping bound), which would change the live map
    the octomap server keeps integrating into. So the tree is copied first, through its
    full, const serialisation (``octree_snapshot``), and the copy is written."""
    return binary_from_snapshot(octree_snapshot(tree))


def binary_from_snapshot(snap: OctreeSnapshot) -> bytes:
    import pyoctomap

    tmp = tempfile.mkdtemp(prefix="openral-octree-")
    full, binary = os.path.join(tmp, "tree.ot"), os.path.join(tmp, "tree.bt")
    try:
        with open(full, "wb") as fh:
            fh.write(snap.full)
        copy = pyoctomap.OcTree(snap.resolution).read(full)
        if copy is None:
            raise RuntimeError("OctoMap could not copy the tree")
        # A .ot file holds no thresholds: the copy must judge occupancy as the tree does.
        copy.setOccupancyThres(snap.occupancy_thres)
        copy.setClampingThresMin(snap.clamping_min)
        copy.setClampingThresMax(snap.clamping_max)
        if not copy.writeBinary(binary):
            raise RuntimeError("OctoMap could not serialise the tree")
        with open(binary, "rb") as fh:
            raw = fh.read()
    finally:
        for path in (full, binary):
            with contextlib.suppress(OSError):
                os.unlink(path)
        with contextlib.suppress(OSError):
            os.rmdir(tmp)
    marker = raw.find(b"\ndata\n")
    if marker < 0:
        raise RuntimeError("unexpected OctoMap binary header")
    return raw[marker + len(b"\ndata\n"):]


def binary_node_count(data: bytes) -> int:
    """Nodes in an OctoMap binary body: every written node is 16 bits, two per child (00
    unknown, 01 / 10 a leaf, 11 an inner node, written after it); leaves are not written
    themselves, so the count is the written nodes plus the leaf codes."""
    words = np.frombuffer(data[: len(data) // 2 * 2], dtype="<u2")
    codes = (words[:, None] >> (2 * np.arange(8, dtype=np.uint16))) & 3
    return int(words.size + np.count_nonzero((codes == 1) | (codes == 2)))


def octree_from_binary(resolution: float, data: bytes, tree_id: str = "OcTree") -> Any:
    import pyoctomap

    tree = pyoctomap.OcTree(resolution)
    fd, path = tempfile.mkstemp(suffix=".bt")
    try:
        with os.fdopen(fd, "wb") as fh:
            # readBinary checks the header's node count against what it read; the message
            # carries none (binaryMsgToMap reads the body alone), so count it here.
            fh.write(OCTOMAP_HEADER.format(id=tree_id, size=binary_node_count(data),
                                           res=repr(resolution))
                     .encode("ascii"))
            fh.write(data)
        if not tree.readBinary(path):
            raise ValueError("OctoMap could not read the binary tree")
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path)
    return tree


def octree_handle(ros: Any) -> m.OctreeHandle:
    from openral_cfg.perception.voxels import occupied_leaves

    if not ros.binary or ros.id != "OcTree":
        raise ValueError(f"unsupported octomap (binary={ros.binary}, id={ros.id!r})")
    tree = octree_from_binary(float(ros.resolution), np.asarray(ros.data).tobytes(), ros.id)
    centres, sizes = occupied_leaves(tree)
    return m.OctreeHandle(stamp=cv.from_time(ros.header.stamp), frame_id=ros.header.frame_id,
                          resolution=float(ros.resolution), tree=tree,
                          occupied_centres=centres, occupied_sizes=sizes)


# -- comparison ---------------------------------------------------------------------------

# Fields whose wire form is a different parametrisation (see the module doc).
_INEXACT = {"matrix": 1e-12, "bbox_xyxy": 1e-9}


def same(a: Any, b: Any, where: str = "") -> list[str]:
    """Where two in-process messages differ (empty iff equal). Arrays compare exactly
    (NaN equal to NaN) except the re-parametrised fields in ``_INEXACT``; an octree
    compares by its occupied leaves (the tree object is the encoder's, not data)."""
    from dataclasses import fields, is_dataclass

    if type(a) is not type(b):
        return [f"{where}: {type(a).__name__} != {type(b).__name__}"]
    if is_dataclass(a):
        out: list[str] = []
        for f in fields(a):
            if not f.compare:
                continue
            va, vb = getattr(a, f.name), getattr(b, f.name)
            tol = _INEXACT.get(f.name)
            if f.name in ("occupied_centres", "occupied_sizes") and isinstance(a, m.OctreeHandle):
                continue
            if tol is not None:
                if not np.allclose(np.asarray(va, float), np.asarray(vb, float), rtol=0,
                                   atol=tol):
                    out.append(f"{where}.{f.name}: beyond {tol}")
                continue
            out += same(va, vb, f"{where}.{f.name}")
        if isinstance(a, m.OctreeHandle):
            out += _same_leaves(a, b, where)
        return out
    if isinstance(a, np.ndarray):
        ok = a.shape == b.shape and a.dtype == b.dtype and np.array_equal(
            a, b, equal_nan=a.dtype.kind in "fc")
        return [] if ok else [f"{where}: arrays differ ({a.dtype}{a.shape} vs {b.dtype}{b.shape})"]
    if isinstance(a, tuple | list):
        if len(a) != len(b):
            return [f"{where}: length {len(a)} != {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True))
                for d in same(x, y, f"{where}[{i}]")]
    if isinstance(a, dict):
        if a.keys() != b.keys():
            return [f"{where}: keys differ"]
        return [d for k in a for d in same(a[k], b[k], f"{where}[{k!r}]")]
    return [] if a == b else [f"{where}: {a!r} != {b!r}"]


def _same_leaves(a: m.OctreeHandle, b: m.OctreeHandle, where: str) -> list[str]:
    """The same occupied space, cell by cell at the finest resolution. Not the same
    leaves: OctoMap's binary keeps occupied/free only, so eight occupied children whose
    log-odds differed (unpruned in the sender's tree) arrive equal and are pruned into
    one leaf by the reader."""
    from openral_cfg.perception.voxels import expand_leaves

    def keys(h: m.OctreeHandle) -> np.ndarray:
        res = float(h.resolution)
        c = expand_leaves(np.asarray(h.occupied_centres, float).reshape(-1, 3),
                          np.asarray(h.occupied_sizes, float).reshape(-1), res)
        # Cell centres sit at (k + 1/2)·res; a pruned leaf's cells come from its (float32)
        # centre, so compare the lattice indices, not the floats.
        k = np.rint(c / res - 0.5).astype(np.int64)
        return k[np.lexsort(k.T[::-1])] if k.shape[0] else k.reshape(0, 3)

    ka, kb = keys(a), keys(b)
    if ka.shape != kb.shape or not np.array_equal(ka, kb):
        return [f"{where}: occupied cells differ ({ka.shape[0]} vs {kb.shape[0]})"]
    return []
