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
- ``/openral/viz/objects`` (MarkerArray): each tracked object as a CUBE of its extent
  and a text label, in ``map``, whenever the world state publishes;
- ``/openral/viz/detections`` (foxglove_msgs/ImageMarkerArray): each 2-D detection as a
  box outline over the detection camera's image, stamped with the image's stamp
  (Foxglove's Image panel draws ImageMarkerArrays, not vision_msgs).

The bag is written into a temporary folder beside PATH (``.NAME.xxxxxxxx/``) and renamed
to PATH only when it is complete, so a failed run leaves nothing half-written. PATH must
not exist yet (or be an empty folder); otherwise OR509 before the run starts.

Nothing is left behind, whatever ends the run (issue 18):

- an exception, Ctrl-C or SIGTERM (``openral run`` turns SIGTERM into an exception,
  ``runner/terminate.py``) aborts the recorder: the child removes the temporary folder;
- the recorder dies with the run's process: it asks the kernel for SIGTERM when its parent
  dies (``PR_SET_PDEATHSIG``, Linux), and it holds no copy of the parent's pipe end (a
  forked child inherits one; it is closed first thing), so a parent killed even by SIGKILL
  gives the child EOF or SIGTERM, and either removes the temporary folder;
- when both are killed too fast for that (SIGKILL of both, power loss), the folder holds a
  lock (``.lock``, ``flock``) that dies with them: the next recorder over the same PATH
  removes every unlocked ``.NAME.*`` folder beside it (``remove_leftovers``; OR526 says so).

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
import fcntl
import fnmatch
import os
import pickle
import queue
import shutil
import signal
import tempfile
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterator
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


LOCK_NAME = ".lock"  # held (flock) by the run and its recorder while they live
# A leftover folder without a lock file is taken for stale only when it is this old: a
# live run creates its lock right after the folder, and this leaves that moment alone.
UNLOCKED_GRACE_S = 60.0


def _temp_prefix(path: Path) -> str:
    return f".{path.name}."


def remove_leftovers(path: Path) -> list[Path]:
    """Remove the temporary folders beside PATH that no live run holds: the partial bags
    of runs killed too fast to clean up. Returns the folders removed."""
    parent = path.parent if str(path.parent) else Path(".")
    prefix = _temp_prefix(path)
    removed: list[Path] = []
    try:
        candidates = sorted(c for c in parent.iterdir()
                            if c.name.startswith(prefix) and c.is_dir() and not c.is_symlink())
    except OSError:
        return removed
    for folder in candidates:
        rest = folder.name[len(prefix):]
        if not rest or "." in rest:  # mkdtemp's suffix has no dot: not one of ours
            continue
        if _held(folder):
            continue
        shutil.rmtree(folder, ignore_errors=True)
        if not folder.exists():
            removed.append(folder)
    return removed


def _held(folder: Path) -> bool:
    """Whether a live run holds FOLDER (its lock is taken)."""
    lock = folder / LOCK_NAME
    try:
        fd = os.open(lock, os.O_RDONLY | os.O_NOFOLLOW)
    except FileNotFoundError:
        try:
            return time.time() - folder.stat().st_mtime < UNLOCKED_GRACE_S
        except OSError:
            return True
    except OSError:
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)  # closing drops the lock we may just have taken
    return False


def _lock(folder: Path) -> int:
    """Take FOLDER's lock for as long as this process (and a forked recorder) lives."""
    fd = os.open(folder / LOCK_NAME, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o600)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    return fd


class BagFolder:
    """Where a bag of PATH is written until it is whole: a new folder beside PATH
    (``.NAME.xxxxxxxx/``), locked for as long as this process (and a forked child) lives.
    Made only after PATH was checked (OR509) and the partial bags of killed runs beside it
    were removed (``leftovers_removed``, OR526)."""

    def __init__(self, path: Path) -> None:
        check_target(path)
        parent = path.parent if str(path.parent) else Path(".")
        parent.mkdir(parents=True, exist_ok=True)
        self.leftovers_removed = remove_leftovers(path)
        self.tmp = Path(tempfile.mkdtemp(prefix=_temp_prefix(path), dir=parent))
        self._lock_fd: int | None = None
        try:
            self._lock_fd = _lock(self.tmp)
        except BaseException:
            self.release()
            raise

    def release(self) -> None:
        """Remove the folder (nothing once the bag was moved to PATH), then drop the lock:
        the folder goes first, so no other run ever sees it unlocked."""
        shutil.rmtree(self.tmp, ignore_errors=True)
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None


PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def die_with_parent(parent_pid: int) -> None:
    """SIGTERM this process when its parent dies (Linux; elsewhere the pipe's EOF is the
    only signal). Note the kernel sends it when the *thread* that forked us ends: the
    recorder is made on the run's main thread. If the parent is already gone (it died
    before the request), exit now."""
    import ctypes
    import sys

    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    if os.getppid() != parent_pid:
        raise SystemExit(0)


def _on_term(signum: int, frame: Any) -> None:
    raise SystemExit(128 + signum)


def select_topics(plan: RuntimePlan, patterns: tuple[str, ...] = ()) -> tuple[str, ...]:
    """The plan's topics that match any glob (all of them without patterns)."""
    names = [t.name for t in plan.topics]
    if not patterns:
        return tuple(names)
    return tuple(n for n in names if any(fnmatch.fnmatchcase(n, p) for p in patterns))


class RosStream:
    """Bus messages -> the ROS 2 messages of a bag or a live view: each selected plan
    topic in its declared type (``wire.encode``), plus ``/clock`` and the derived topics
    (CameraInfo, the voxel, object and detection markers). The one conversion both the
    recorder (``BagSink``) and ``openral run --foxglove`` (``live/foxglove.py``) use.

    ``convert`` yields (topic, ROS 2 type, rosbags message, QoS profile); ``wanted(topic)``
    lets a consumer skip building what nobody reads (a live view with no subscriber)."""

    def __init__(self, plan: RuntimePlan, topics: tuple[str, ...]) -> None:
        self.plan = plan
        self._wire = wire.wire_context(plan)
        self._types = {t.name: t.msg_type for t in plan.topics}
        self._qos = {t.name: t.qos for t in plan.topics}
        self._selected = frozenset(topics)
        self._tf = TfBuffer(history_s=30.0)  # for the map-frame voxel markers
        self._next_voxel_markers = 0.0

    def outputs(self) -> dict[str, tuple[str, str]]:
        """Every topic ``convert`` can yield: topic -> (ROS 2 type, QoS profile)."""
        out = {t: (self._types[t], self._qos[t]) for t in sorted(self._selected)}
        out[T.CLOCK] = (T.CLOCK_MSG, "reliable")
        for t in sorted(self._selected):
            msg_type = self._types[t]
            if msg_type == T.IMAGE_MSG:
                out[f"{t.rsplit('/', 1)[0]}/camera_info"] = (T.CAMERA_INFO_MSG, "sensor_data")
            elif msg_type == T.VOXEL_GRID_MSG:
                out[T.VIZ_VOXELS] = (T.MARKER_ARRAY_MSG, "reliable")
            elif msg_type == T.WORLD_OBJECTS_MSG:
                out[T.VIZ_OBJECTS] = (T.MARKER_ARRAY_MSG, "reliable")
            elif msg_type == T.DETECTION2D_ARRAY_MSG:
                out[T.VIZ_DETECTIONS] = (T.IMAGE_MARKER_ARRAY_MSG, "reliable")
        return out

    def decode(self, topic: str, ros: Any) -> Any:
        """A ROS 2 message of ``topic`` (received, e.g. over DDS) as the runtime's own."""
        return wire.decode(self._types[topic], ros, self._wire.of(topic))

    def derived(self, topic: str) -> tuple[str, ...]:
        """The derived topics a message on ``topic`` may add to (besides ``topic``)."""
        msg_type = self._types.get(topic)
        if msg_type == T.IMAGE_MSG:
            return (f"{topic.rsplit('/', 1)[0]}/camera_info",)
        return {T.VOXEL_GRID_MSG: (T.VIZ_VOXELS,), T.WORLD_OBJECTS_MSG: (T.VIZ_OBJECTS,),
                T.DETECTION2D_ARRAY_MSG: (T.VIZ_DETECTIONS,)}.get(msg_type or "", ())

    def convert(self, topic: str, msg: Any, now: float,
                wanted: Callable[[str], bool] = lambda _: True,
                ) -> Iterator[tuple[str, str, Any, str]]:
        if topic == T.CLOCK:
            if wanted(T.CLOCK):
                yield T.CLOCK, T.CLOCK_MSG, msgs.message_class(T.CLOCK_MSG)(
                    clock=cv.to_time(now)), "reliable"
            return
        if topic in ("/tf", "/tf_static"):
            for ts in msg.transforms:
                self._tf.set_transform(ts, static=topic == "/tf_static")
        if topic not in self._selected:
            return
        if wanted(topic):
            msg_type, ros = wire.encode(msg, self._wire.of(topic))
            yield topic, msg_type, ros, self._qos[topic]
        if isinstance(msg, m.Image | m.DepthImage):
            info = f"{topic.rsplit('/', 1)[0]}/camera_info"
            if wanted(info):
                h, w = msg.data.shape[:2]
                yield info, T.CAMERA_INFO_MSG, cv.camera_info_msg(
                    msg.stamp, msg.frame_id, w, h, msg.fx, msg.fy, msg.cx, msg.cy), "sensor_data"
        elif isinstance(msg, m.VoxelGrid) and now >= self._next_voxel_markers \
                and wanted(T.VIZ_VOXELS):
            markers = self._voxel_markers(msg)
            if markers is not None:
                self._next_voxel_markers = now + 1.0 / VOXEL_MARKER_HZ
                yield T.VIZ_VOXELS, T.MARKER_ARRAY_MSG, markers, "reliable"
        elif isinstance(msg, m.WorldObjects) and wanted(T.VIZ_OBJECTS):
            yield T.VIZ_OBJECTS, T.MARKER_ARRAY_MSG, object_markers(msg), "reliable"
        elif isinstance(msg, m.Detections) and wanted(T.VIZ_DETECTIONS):
            cam = self._wire.of(topic).camera
            frame = cam.frame_id if cam is not None else ""
            yield T.VIZ_DETECTIONS, T.IMAGE_MARKER_ARRAY_MSG, box_markers(msg, frame), "reliable"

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


class BagFile:
    """One rosbag2 bag (MCAP) written into ``tmp`` and moved to ``path`` when finished:
    the one bag writer of the project (``BagSink`` in a run, the DDS recorders of
    ``transport/dds_record.py``)."""

    def __init__(self, tmp: Path, path: Path) -> None:
        self.path = path
        self._tmp = tmp
        self.counts: Counter[str] = Counter()
        self._bag_dir = tmp / path.name  # rosbag2 names the .mcap after its folder
        self._writer = Writer(self._bag_dir, version=BAG_VERSION,
                              storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._conns: dict[str, Any] = {}

    def conn(self, topic: str, msg_type: str, profile: str) -> Any:
        """The channel of ``topic`` (declared on first use, with its offered QoS)."""
        conn = self._conns.get(topic)
        if conn is None:
            conn = self._writer.add_connection(
                topic, msg_type, typestore=msgs.typestore(), serialization_format="cdr",
                offered_qos_profiles=[qos(profile)])
            self._conns[topic] = conn
        return conn

    def write_cdr(self, topic: str, msg_type: str, profile: str, data: bytes,
                  log_ns: int) -> None:
        """One message already in CDR (with its encapsulation header, as on the wire)."""
        self._writer.write(self.conn(topic, msg_type, profile), log_ns, data)
        self.counts[topic] += 1

    def write(self, topic: str, msg_type: str, ros: Any, t: float, profile: str) -> None:
        self.write_cdr(topic, msg_type, profile, msgs.serialize(ros, msg_type), cv.time_ns(t))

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


class BagSink:
    """Encodes, serialises and writes; runs in the recorder's own process."""

    def __init__(self, plan: RuntimePlan, tmp: Path, path: Path,
                 topics: tuple[str, ...]) -> None:
        self.plan = plan
        self.path = path
        self._stream = RosStream(plan, topics)
        self._types = {t.name: t.msg_type for t in plan.topics}
        self._qos = {t.name: t.qos for t in plan.topics}
        self._selected = frozenset(topics)
        self._bag = BagFile(tmp, path)
        self.counts = self._bag.counts

    def _write(self, topic: str, msg_type: str, ros: Any, t: float, profile: str) -> None:
        self._bag.write(topic, msg_type, ros, t, profile)

    def declare_all(self) -> None:
        """Every selected topic gets its channel, even one that stays silent (the report
        and ``ros2 bag info`` then show it with 0 messages)."""
        for topic in sorted(self._selected):
            self._bag.conn(topic, self._types[topic], self._qos[topic])

    def declared_types(self) -> set[str]:
        return {self._types[t] for t in self._selected}

    def process(self, topic: str, msg: Any, now: float) -> None:
        for out_topic, msg_type, ros, profile in self._stream.convert(topic, msg, now):
            self._write(out_topic, msg_type, ros, now, profile)

    def process_cdr(self, topic: str, data: bytes, log_ns: int) -> None:
        """One sample as it came off the DDS wire (CDR, the plan topic's declared type),
        logged at ``log_ns``: written as it is (no second encoding), and decoded only
        where the derived topics need the message (camera info, markers) or the TF
        buffer does; the result is the bag ``process`` writes for the same message."""
        now = log_ns / 1e9
        if topic == T.CLOCK:
            self.process(T.CLOCK, None, now)
            return
        msg_type = self._types.get(topic)
        if msg_type is None:
            return
        if topic in self._selected:
            self._bag.write_cdr(topic, msg_type, self._qos[topic], data, log_ns)
        if topic in (T.TF, T.TF_STATIC) or (topic in self._selected
                                             and self._stream.derived(topic)):
            msg = self._stream.decode(topic, msgs.deserialize(data, msg_type))
            for out_topic, out_type, ros, profile in self._stream.convert(
                    topic, msg, now, wanted=lambda t: t != topic):
                self._bag.write(out_topic, out_type, ros, now, profile)

    def finish(self) -> Recording:
        return self._bag.finish()


def child_main(conn: Any, parent_end: Any, parent_pid: int, tmp: str,
               loop: Callable[..., None], args: tuple[Any, ...]) -> None:
    """A recorder process: ``loop(conn, *args)`` writes the bag; it replies ("ok",
    Recording) or ("error", text) once the parent sends the end or "abort". Whatever
    ends it (EOF, SIGTERM, an error), the temporary folder goes with it."""
    # First: our own SIGTERM (a fork inherits the run's), Ctrl-C left to the run (which
    # then aborts us), and no copy of the parent's pipe end, so its death is our EOF.
    signal.signal(signal.SIGTERM, _on_term)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if parent_end is not None:
        parent_end.close()
    try:
        die_with_parent(parent_pid)
        loop(conn, *args)
    finally:
        # Not to be cut short by a SIGTERM (the parent's death) arriving meanwhile.
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM})
        shutil.rmtree(tmp, ignore_errors=True)  # gone already after a finished bag


def _sink_loop(conn: Any, plan_json: str, tmp: str, path: str,
               topics: tuple[str, ...]) -> None:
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
    except Exception as exc:
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    error: str | None = None
    while True:
        try:
            item = pickle.loads(conn.recv_bytes())
        except EOFError:  # the run's process is gone: leave no half-written bag
            shutil.rmtree(tmp, ignore_errors=True)
            return
        if item == END or item == "abort":
            break
        if error is None:
            try:
                sink.process(*item)
            except Exception as exc:  # reported at finish as OR509
                error = f"{type(exc).__name__}: {exc}"
    send_result(conn, sink, tmp, error or ("aborted" if item == "abort" else None))


def send_result(conn: Any, sink: BagSink, tmp: Path | str, error: str | None) -> None:
    """A recorder process's last word to its parent: the closed bag's summary, or why there
    is none (``error``, or the close failing), with the partial folder removed."""
    if error is not None:
        shutil.rmtree(tmp, ignore_errors=True)
        conn.send(("error", error))
        return
    try:
        conn.send(("ok", sink.finish()))
    except Exception as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        conn.send(("error", f"{type(exc).__name__}: {exc}"))


END = ("__end__", None, 0.0)  # tells the recorder process the run is over


class Recorder:
    """The bus tap of ``--record``: queues each message to the recorder process."""

    def __init__(self, plan: RuntimePlan, path: Path, topics: tuple[str, ...],
                 clock: Any, start_method: str | None = None) -> None:
        self.path = path
        self._clock = clock  # () -> sim time of the tick being run
        self._wire = wire.wire_context(plan)
        self._wanted = frozenset(topics) | {T.TF, T.TF_STATIC}
        self._folder = BagFolder(path)
        self.leftovers_removed = self._folder.leftovers_removed
        self._tmp = self._folder.tmp
        try:  # a failure (or SIGTERM) while starting leaves no folder either
            self._start(plan, path, topics, start_method)
        except BaseException:
            proc = getattr(self, "_proc", None)
            if proc is not None and proc.is_alive():
                proc.terminate()
                proc.join(timeout=10)
            self._release()
            raise
        self._closed = False
        # A pipe holds 64 KiB: sending from the run's thread would wait for the child on
        # every image. A sender thread does the (GIL-free) pipe writes instead.
        self._outbox: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._sender = threading.Thread(target=self._pump, name="openral-recorder-send",
                                        daemon=True)
        self._sender.start()

    def _start(self, plan: RuntimePlan, path: Path, topics: tuple[str, ...],
               start_method: str | None) -> None:
        import multiprocessing as mp

        # fork where there is one: the recorder is made before any component (no GL
        # context, no MuJoCo state yet), and a forked child needs no second import of
        # numpy, pydantic and rosbags (a second of CPU on a loaded machine).
        if start_method is None:
            start_method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
        ctx = mp.get_context(start_method)
        self._conn, child = ctx.Pipe()
        # A forked child inherits our end of the pipe too; it closes that copy (a spawned
        # one never has it), else our death would not reach it as EOF.
        loop, args = self._child(plan, path, topics)
        self._proc = ctx.Process(target=child_main, name="openral-recorder", daemon=True,
                                 args=(child, self._conn if start_method == "fork" else None,
                                       os.getpid(), str(self._tmp), loop, args))
        self._proc.start()
        child.close()  # ours: the child's death is then our EOF

    def _child(self, plan: RuntimePlan, path: Path, topics: tuple[str, ...]
               ) -> tuple[Callable[..., None], tuple[Any, ...]]:
        """What the recorder process runs: here, bus messages in through the pipe."""
        return _sink_loop, (plan.model_dump_json(), str(self._tmp), str(path), tuple(topics))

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
        self._outbox.put(END)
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
        self._release()
        if status != "ok":
            raise RecordError(str(detail))
        return detail

    def abort(self) -> None:
        """Drop everything written so far (a failed run leaves no bag)."""
        if self._closed:
            return
        self._closed = True
        # Not queued behind the backlog (the child would encode every pending image
        # first): our own child is told at once, by its pid, and removes its folder on the
        # way out (child_main). The sender then stops, on the queue's end or a broken pipe.
        self._outbox.put(None)
        self._proc.terminate()
        self._proc.join(timeout=30)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join(timeout=10)
        self._sender.join(timeout=10)
        self._conn.close()
        self._release()

    def kill_now(self) -> None:
        """The last resort of a TERMed run whose cleanup is stuck (runner/terminate.py),
        from another thread: SIGKILL our child by its pid and remove the partial bag.
        Nothing here waits or takes a lock."""
        popen = getattr(self._proc, "_popen", None)
        # Not reaped yet (no returncode), so the pid is still our child's.
        if popen is not None and popen.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self._proc.pid, signal.SIGKILL)
        shutil.rmtree(self._tmp, ignore_errors=True)

    def _release(self) -> None:
        self._folder.release()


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
        out.append(_marker(header=h, ns="objects", id=o.track_id, type=CUBE,
                           pose=cv.pose_msg(o.xyz),
                           scale=vec(x=max(o.extent[0], 1e-3), y=max(o.extent[1], 1e-3),
                                     z=max(o.extent[2], 1e-3)),
                           color=_color(1.0, 0.2, 0.8, 0.5)))
        above = (o.xyz[0], o.xyz[1], o.xyz[2] + o.extent[2] / 2 + 0.05)
        out.append(_marker(header=h, ns="labels", id=o.track_id, type=TEXT_VIEW_FACING,
                           pose=cv.pose_msg(above), scale=vec(x=0.0, y=0.0, z=0.05),
                           color=_color(1, 1, 1), text=f"{o.label} ({o.confidence:.2f})"))
    return msgs.message_class(T.MARKER_ARRAY_MSG)(markers=out)
