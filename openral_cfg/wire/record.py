"""``openral run ... --record PATH``: a rosbag2 bag (MCAP storage) of a run.

The recorder is a bus tap: every message on a selected plan topic is encoded to the
topic's declared ROS 2 type (``runtime/wire.py``), serialised to CDR and written with
its log time = the sim time of the tick that published it. Alongside the plan's topics
it writes what people look at (all derived from recorded messages, nothing the run
does not publish):

- ``/clock`` (rosgraph_msgs/Clock) once per base tick;
- ``/openral/cameras/<sensor>/camera_info`` (sensor_msgs/CameraInfo) with each image or
  depth frame, from the intrinsics the bridge rendered with;
- ``/openral/viz/voxels`` (visualization_msgs/MarkerArray): the occupied cells of the
  world voxel grid as one CUBE_LIST in ``map`` (moved with the TF at the grid's stamp),
  at most once per sim second (``VOXEL_MARKER_HZ``);
- ``/openral/viz/objects`` (MarkerArray): each tracked object as a CUBE of its extent,
  turned to its yaw
  and a text label, in ``map``, whenever the world state publishes;
- ``/openral/viz/detections`` (foxglove_msgs/ImageMarkerArray): each 2-D detection as a
  box outline over the detection camera's image, stamped with the image's stamp
  (Foxglove's Image panel draws ImageMarkerArrays, not vision_msgs).

The bag is written into a temporary folder beside PATH and renamed to PATH only when it
is complete, so a failed run leaves nothing half-written. PATH must not exist yet (or be
an empty folder); otherwise OR509 before the run starts.

A tap is not a subscriber (``Bus.add_tap``): recording never makes the bridge render a
camera nobody reads, so a recorded run steps exactly like an unrecorded one.

Cost: the tap only pickles (topic, message, sim time) down a pipe; a recorder process
(spawned, ``BagSink``) encodes, serialises and writes, so the run's thread is not held
up by CDR, MCAP or rosbags' one-off code generation (and a thread would not help: that
work is Python, under the same GIL). That is safe because bus messages are immutable
once published (frozen dataclasses holding arrays their publishers never touch again);
the one exception is the octree, whose ``tree`` is live, so the tap swaps it for a
snapshot (OctoMap's const full serialisation, ``wire.octree_snapshot``) first.
"""

from __future__ import annotations

import contextlib
import fnmatch
import math
import os
import pickle
import queue
import shutil
import tempfile
import threading
from collections import Counter
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer

from openral_cfg import msgs
from openral_cfg import topics as T
from openral_cfg.compiler.plan import RuntimePlan
from openral_cfg.contracts import messages as m
from openral_cfg.msgs import convert as cv
from openral_cfg.runtime.tf import TfBuffer, TfError
from openral_cfg.wire import convert as wire

# Voxel markers are thousands of points each (one Python object per cell, for rosbags):
# drawn once per sim second, the grid itself is recorded at its full rate.
VOXEL_MARKER_HZ = 1.0
BAG_VERSION = 9  # rosbag2 metadata version of Jazzy

_ZERO = QosTime(0, 0)
_INFINITE = QosTime(2147483647, 4294967295)  # rmw's "infinite" as rosbag2 writes it


def qos(profile: str) -> Qos:
    """The QoS a publisher of this plan offers, as rosbag2 stores it."""
    best_effort = profile == "sensor_data"
    latched = profile == "transient_local"
    return Qos(
        history=QosHistory.KEEP_LAST, depth=1 if latched else (5 if best_effort else 10),
        reliability=QosReliability.BEST_EFFORT if best_effort else QosReliability.RELIABLE,
        durability=QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE,
        deadline=_INFINITE, lifespan=_INFINITE, liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=_INFINITE, avoid_ros_namespace_conventions=False)


class RecordError(RuntimeError):
    """The bag cannot be written where asked (OR509)."""


@dataclass
class Recording:
    """What was written: for the report."""

    path: Path
    counts: dict[str, int] = field(default_factory=dict)
    types: dict[str, str] = field(default_factory=dict)
    size_bytes: int = 0


def check_target(path: Path) -> None:
    """OR509 before anything runs: PATH must be new (or an empty folder) and its parent
    a folder we can write."""
    if path.exists() and (not path.is_dir() or any(path.iterdir())):
        raise RecordError(f"{path} already exists and is not an empty folder")
    parent = path.parent if str(path.parent) else Path(".")
    if parent.exists() and not parent.is_dir():
        raise RecordError(f"{parent} is not a folder")


def select_topics(plan: RuntimePlan, patterns: tuple[str, ...] = ()) -> tuple[str, ...]:
    """The plan's topics that match any glob (all of them without patterns)."""
    names = [t.name for t in plan.topics]
    if not patterns:
        return tuple(names)
    return tuple(n for n in names if any(fnmatch.fnmatchcase(n, p) for p in patterns))


class BagSink:
    """Encodes, serialises and writes; runs in the recorder's own process."""

    def __init__(self, plan: RuntimePlan, tmp: Path, path: Path,
                 topics: tuple[str, ...]) -> None:
        self.plan = plan
        self.path = path
        self._tmp = tmp
        self._wire = wire.wire_context(plan)
        self._types = {t.name: t.msg_type for t in plan.topics}
        self._qos = {t.name: t.qos for t in plan.topics}
        self._selected = frozenset(topics)
        self._tf = TfBuffer(history_s=30.0)  # for the map-frame voxel markers
        self.counts: Counter[str] = Counter()
        self._bag_dir = tmp / path.name  # rosbag2 names the .mcap after its folder
        self._writer = Writer(self._bag_dir, version=BAG_VERSION,
                              storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._conns: dict[str, Any] = {}
        self._next_voxel_markers = 0.0

    def _conn(self, topic: str, msg_type: str, profile: str) -> Any:
        conn = self._conns.get(topic)
        if conn is None:
            conn = self._writer.add_connection(
                topic, msg_type, typestore=msgs.typestore(), serialization_format="cdr",
                offered_qos_profiles=[qos(profile)])
            self._conns[topic] = conn
        return conn

    def _write(self, topic: str, msg_type: str, ros: Any, t: float, profile: str) -> None:
        data = msgs.serialize(ros, msg_type)
        self._writer.write(self._conn(topic, msg_type, profile), cv.time_ns(t), data)
        self.counts[topic] += 1

    def declare_all(self) -> None:
        """Every selected topic gets its channel, even one that stays silent (the report
        and ``ros2 bag info`` then show it with 0 messages)."""
        for topic in sorted(self._selected):
            self._conn(topic, self._types[topic], self._qos[topic])

    def declared_types(self) -> set[str]:
        return {self._types[t] for t in self._selected}

    def process(self, topic: str, msg: Any, now: float) -> None:
        if topic == T.CLOCK:
            clock = msgs.message_class(T.CLOCK_MSG)(clock=cv.to_time(now))
            self._write(T.CLOCK, T.CLOCK_MSG, clock, now, "reliable")
            return
        if topic in (T.TF, T.TF_STATIC):
            for ts in msg.transforms:
                self._tf.set_transform(ts, static=topic == T.TF_STATIC)
        if topic not in self._selected:
            return
        msg_type, ros = wire.encode(msg, self._wire.of(topic))
        self._write(topic, msg_type, ros, now, self._qos[topic])
        if isinstance(msg, m.Image | m.DepthImage):
            base = topic.rsplit("/", 1)[0]
            h, w = msg.data.shape[:2]
            self._write(f"{base}/camera_info", T.CAMERA_INFO_MSG,
                        cv.camera_info_msg(msg.stamp, msg.frame_id, w, h, msg.fx, msg.fy,
                                           msg.cx, msg.cy), now, "sensor_data")
        elif isinstance(msg, m.VoxelGrid) and now >= self._next_voxel_markers:
            markers = self._voxel_markers(msg)
            if markers is not None:
                self._next_voxel_markers = now + 1.0 / VOXEL_MARKER_HZ
                self._write(T.VIZ_VOXELS, T.MARKER_ARRAY_MSG, markers, now, "reliable")
        elif isinstance(msg, m.WorldObjects):
            self._write(T.VIZ_OBJECTS, T.MARKER_ARRAY_MSG, object_markers(msg), now, "reliable")
        elif isinstance(msg, m.Detections):
            cam = self._wire.of(topic).camera
            frame = cam.frame_id if cam is not None else ""
            self._write(T.VIZ_DETECTIONS, T.IMAGE_MARKER_ARRAY_MSG, box_markers(msg, frame), now,
                        "reliable")

    def _voxel_markers(self, grid: m.VoxelGrid) -> Any | None:
        map_frame = self.plan.robot.map_frame
        try:
            t_map = self._tf.lookup(map_frame, grid.frame_id, grid.stamp)
        except TfError:
            return None
        cells = np.argwhere(grid.occupancy > 0) if grid.status == "ok" else np.zeros((0, 3))
        centres = np.asarray(grid.origin) + (cells + 0.5) * grid.resolution
        pts = centres @ t_map[:3, :3].T + t_map[:3, 3] if cells.size else np.zeros((0, 3))
        return voxel_markers(pts, grid.resolution, grid.stamp, map_frame)

    def finish(self) -> Recording:
        """Close the bag and move it to PATH (a rename within PATH's parent)."""
        self._writer.close()
        if self.path.exists():  # an empty folder (checked at start)
            self.path.rmdir()
        os.replace(self._bag_dir, self.path)
        shutil.rmtree(self._tmp, ignore_errors=True)
        size = sum(f.stat().st_size for f in self.path.iterdir() if f.is_file())
        counts = {t: self.counts.get(t, 0) for t in sorted(self._conns)}
        types = {t: c.msgtype for t, c in sorted(self._conns.items())}
        return Recording(path=self.path, counts=counts, types=types, size_bytes=size)


def _sink_main(conn: Any, plan_json: str, tmp: str, path: str, topics: tuple[str, ...]) -> None:
    """The recorder process: messages in, a bag out. Replies ("ok", Recording) or
    ("error", text) once the parent sends None (finish) or "abort"."""
    import pickle

    # Lower priority than the run: on a busy machine the bag waits, not the simulation
    # (the queue absorbs the backlog; close() waits for it).
    with contextlib.suppress(OSError, AttributeError):
        os.nice(5)
    try:
        sink = BagSink(RuntimePlan.model_validate_json(plan_json), Path(tmp), Path(path),
                       topics)
        sink.declare_all()
        # rosbags generates each type's (de)serialiser on first use; do it now, while the
        # run is still being built, not in the middle of stepping.
        store = msgs.typestore()
        for msg_type in {*sink.declared_types(), T.CLOCK_MSG, T.CAMERA_INFO_MSG,
                         T.MARKER_ARRAY_MSG, T.IMAGE_MARKER_ARRAY_MSG}:
            store.get_msgdef(msg_type)
        conn.send(("ready", None))
    except BaseException as exc:
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    error: str | None = None
    while True:
        try:
            item = pickle.loads(conn.recv_bytes())
        except EOFError:  # the run's process is gone: leave no half-written bag
            shutil.rmtree(tmp, ignore_errors=True)
            return
        if item == _END or item == "abort":
            break
        if error is None:
            try:
                sink.process(*item)
            except BaseException as exc:  # reported at finish as OR509
                error = f"{type(exc).__name__}: {exc}"
    if item == "abort" or error is not None:
        shutil.rmtree(tmp, ignore_errors=True)
        conn.send(("error", error or "aborted"))
        return
    try:
        conn.send(("ok", sink.finish()))
    except BaseException as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        conn.send(("error", f"{type(exc).__name__}: {exc}"))


_END = ("__end__", None, 0.0)  # tells the recorder process the run is over


class Recorder:
    """The bus tap of ``--record``: queues each message to the recorder process."""

    def __init__(self, plan: RuntimePlan, path: Path, topics: tuple[str, ...],
                 clock: Any) -> None:
        import multiprocessing as mp

        check_target(path)
        self.path = path
        self._clock = clock  # () -> sim time of the tick being run
        self._wire = wire.wire_context(plan)
        self._wanted = frozenset(topics) | {T.TF, T.TF_STATIC}
        parent = path.parent if str(path.parent) else Path(".")
        parent.mkdir(parents=True, exist_ok=True)
        self._tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=parent))
        # fork where there is one: the recorder is made before any component (no GL
        # context, no MuJoCo state yet), and a forked child needs no second import of
        # numpy, pydantic and rosbags (a second of CPU on a loaded machine).
        ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_sink_main, name="openral-recorder", daemon=True,
                                 args=(child, plan.model_dump_json(), str(self._tmp),
                                       str(path), tuple(topics)))
        self._proc.start()
        child.close()
        self._closed = False
        # A pipe holds 64 KiB: sending from the run's thread would wait for the child on
        # every image. A sender thread does the (GIL-free) pipe writes instead.
        self._outbox: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._sender = threading.Thread(target=self._pump, name="openral-recorder-send",
                                        daemon=True)
        self._sender.start()

    def _pump(self) -> None:
        # Pickling here, not in the tap: the run's thread only queues a reference (bus
        # messages are immutable), and this thread works while the run is in MuJoCo or
        # numpy with the GIL released.
        while (item := self._outbox.get()) is not None:
            try:
                self._conn.send_bytes(pickle.dumps(item, protocol=pickle.HIGHEST_PROTOCOL))
            except OSError:  # the child is gone; close() reports it
                return

    def _reply(self) -> tuple[str, Any]:
        try:
            return self._conn.recv()
        except EOFError:
            return "error", "the recorder process ended unexpectedly"

    def _send(self, item: Any) -> None:
        self._outbox.put(item)

    def _flush(self) -> None:
        self._outbox.put(_END)
        self._outbox.put(None)
        self._sender.join()

    def __call__(self, topic: str, msg: Any) -> None:
        """Bus tap: runs synchronously inside ``publish``; only hands the message on."""
        if topic not in self._wanted:
            return
        if isinstance(msg, m.OctreeHandle):  # the tree is live: snapshot it now
            msg = replace(msg, tree=wire.octree_snapshot(msg.tree))
        self._send((topic, msg, float(self._clock())))

    def tick(self, t: float) -> None:
        """After each base tick: the sim clock."""
        self._send((T.CLOCK, None, t))

    def close(self) -> Recording:
        if self._closed:
            raise RuntimeError("recorder already closed")
        self._closed = True
        self._flush()
        # The child answers "ready" once it has opened the bag (not waited for at start:
        # it opens while the run builds), then the outcome.
        status, detail = self._reply()
        if status == "ready":
            status, detail = self._reply()
        self._proc.join(timeout=60)
        shutil.rmtree(self._tmp, ignore_errors=True)
        if status != "ok":
            raise RecordError(str(detail))
        return detail

    def abort(self) -> None:
        """Drop everything written so far (a failed run leaves no bag)."""
        if self._closed:
            return
        self._closed = True
        try:
            self._send("abort")
            self._flush()
            if self._reply()[0] == "ready":
                self._reply()
        except OSError:
            pass
        self._proc.join(timeout=60)
        if self._proc.is_alive():
            self._proc.kill()
        shutil.rmtree(self._tmp, ignore_errors=True)


# -- markers --------------------------------------------------------------------------------

def _color(r: float, g: float, b: float, a: float = 1.0) -> Any:
    return msgs.message_class("std_msgs/msg/ColorRGBA")(r=r, g=g, b=b, a=a)


def _marker(**kw: Any) -> Any:
    vec = msgs.message_class("geometry_msgs/msg/Vector3")
    defaults: dict[str, Any] = dict(
        ns="", id=0, type=0, action=0, pose=cv.pose_msg((0.0, 0.0, 0.0)),
        scale=vec(x=1.0, y=1.0, z=1.0), color=_color(1, 1, 1),
        lifetime=msgs.message_class("builtin_interfaces/msg/Duration")(sec=0, nanosec=0),
        frame_locked=False, points=[], colors=[], texture_resource="",
        texture=msgs.message_class("sensor_msgs/msg/CompressedImage")(
            header=cv.header(0.0, ""), format="", data=np.zeros(0, np.uint8)),
        uv_coordinates=[], text="", mesh_resource="",
        mesh_file=msgs.message_class("visualization_msgs/msg/MeshFile")(
            filename="", data=np.zeros(0, np.uint8)),
        mesh_use_embedded_materials=False)
    defaults.update(kw)
    return msgs.message_class("visualization_msgs/msg/Marker")(**defaults)


CUBE, CUBE_LIST, TEXT_VIEW_FACING, DELETEALL = 1, 6, 9, 3


def box_markers(dets: m.Detections, frame: str) -> Any:
    point = msgs.message_class("geometry_msgs/msg/Point")
    image_marker = msgs.message_class("visualization_msgs/msg/ImageMarker")
    duration = msgs.message_class("builtin_interfaces/msg/Duration")
    out = []
    for i, d in enumerate(dets.detections):
        x0, y0, x1, y1 = d.bbox_xyxy
        corners = [point(x=float(x), y=float(y), z=0.0)
                   for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1))]
        out.append(image_marker(
            header=cv.header(d.stamp, frame), ns=d.label, id=i, type=3, action=0,
            position=point(x=0.0, y=0.0, z=0.0), scale=2.0,
            outline_color=_color(0.1, 1.0, 0.2), filled=0, fill_color=_color(0, 0, 0, 0),
            lifetime=duration(sec=0, nanosec=0), points=corners, outline_colors=[]))
    return msgs.message_class(T.IMAGE_MARKER_ARRAY_MSG)(markers=out)


def voxel_markers(centres_map: np.ndarray, resolution: float, stamp: float,
                  frame: str) -> Any:
    vec = msgs.message_class("geometry_msgs/msg/Vector3")
    point = msgs.message_class("geometry_msgs/msg/Point")
    pts = [point(x=float(x), y=float(y), z=float(z)) for x, y, z in centres_map]
    cubes = _marker(header=cv.header(stamp, frame), ns="voxels", id=0, type=CUBE_LIST,
                    scale=vec(x=resolution, y=resolution, z=resolution),
                    color=_color(0.2, 0.6, 1.0, 0.6), points=pts)
    return msgs.message_class(T.MARKER_ARRAY_MSG)(markers=[cubes])


def object_markers(world: m.WorldObjects) -> Any:
    vec = msgs.message_class("geometry_msgs/msg/Vector3")
    out = [_marker(header=cv.header(world.stamp, ""), ns="objects", action=DELETEALL)]
    for o in world.objects:
        h = cv.header(world.stamp, o.frame_id)
        pose = cv.pose_msg(o.xyz)  # turned to the object's principal axis
        pose.orientation.z, pose.orientation.w = math.sin(o.yaw / 2), math.cos(o.yaw / 2)
        out.append(_marker(header=h, ns="objects", id=o.track_id, type=CUBE, pose=pose,
                           scale=vec(x=max(o.extent[0], 1e-3), y=max(o.extent[1], 1e-3),
                                     z=max(o.extent[2], 1e-3)),
                           color=_color(1.0, 0.2, 0.8, 0.5)))
        above = (o.xyz[0], o.xyz[1], o.xyz[2] + o.extent[2] / 2 + 0.05)
        out.append(_marker(header=h, ns="labels", id=o.track_id, type=TEXT_VIEW_FACING,
                           pose=cv.pose_msg(above), scale=vec(x=0.0, y=0.0, z=0.05),
                           color=_color(1, 1, 1), text=f"{o.label} ({o.confidence:.2f})"))
    return msgs.message_class(T.MARKER_ARRAY_MSG)(markers=out)
