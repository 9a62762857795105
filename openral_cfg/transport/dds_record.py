"""Recording a graph on DDS into the rosbag2 bag ``--record`` writes (``wire/record.py``).

Two recorders, one bag writer (``wire.record.BagFile``), one way of reading the wire:

- ``DdsRecorder``: ``openral run --transport dds --record PATH``. The recorder process
  (forked by the run before any node starts, as the in-process recorder is, with the same
  lifetime rules: PR_SET_PDEATHSIG, EOF on the run's pipe, a locked temporary folder
  beside PATH) joins the run's domain as one more participant. It subscribes to every
  selected plan topic, /tf and /tf_static (for the voxel markers) and /clock, and feeds
  each CDR sample as it came off the wire to ``BagSink.process_cdr``: the plan topics are
  written as received, the derived topics (camera info, markers) are made by the same
  ``RosStream`` as in-process. It is not part of the lockstep: nobody waits for it.
- ``record_graph``: ``openral record --domain-id N PATH``, the way ``ros2 bag record``
  records a running graph. No plan: topics and their types come from DDS discovery
  (the built-in DCPSPublication topic: every writer's ``rt/`` topic and type name),
  because only discovery sees what a running graph actually publishes, whoever started
  it (the camera topics depend on the robot, a launch file may remap, a ROS 2 peer may
  add topics; a list from ``topics.py`` would miss those). Discovery alone has one gap: a
  sample written within milliseconds of its writer's creation (the kernel's status in its
  start()) can precede the two discovery hops (the writer announced to the recorder, the
  recorder's new reader announced back). So the project's fixed names (``FIXED``, from
  ``topics.py``) get their readers at once, before any node starts, and a writer created
  later matches them on creation; a fixed topic enters the bag only once a writer of it
  is discovered or a sample arrives. It writes the samples as they are (no derived
  topics: those need the plan).

Every reader (``dds.recorder_qos``) requests what the plan's writer offers (reliable
where it is reliable), keeps all samples until taken (keep-all history: the C receive
thread queues them however far the Python side lags) and is marked a recorder in its user
data: a writer does not count it as a subscriber, so recording never makes the sensor
bridge render a camera nobody reads (as an in-process tap). Log times are the samples'
source timestamps, which openral nodes set to the sim time of the tick that published
them (``dds_bus.DdsBus.clock``): the in-process recorder's log times, exactly.
"""

from __future__ import annotations

import fnmatch
import pickle
import shutil
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication
from cyclonedds.core import InstanceState, ReadCondition, SampleState, ViewState, WaitSet
from cyclonedds.util import duration

from openral_cfg import msgs
from openral_cfg import topics as T
from openral_cfg.compiler.plan import RuntimePlan
from openral_cfg.transport.dds import (
    DdsTransport,
    WireSample,
    recorder_qos,
    ros_topic_name,
    ros_type_name,
)
from openral_cfg.wire.record import (
    END,
    BagFile,
    BagFolder,
    BagSink,
    Recorder,
    RecordError,
    Recording,
    send_result,
)

EXPECT = "__expect__"  # the run tells its recorder how many samples each topic carried
# After the run's end: stop as soon as every expected sample is in, or once nothing has
# arrived for this long (a process killed mid-run never published what it would have).
QUIET_S = 2.0
_ANY = SampleState.Any | ViewState.Any | InstanceState.Any


def _take(reader: Any, n: int = 256) -> list[tuple[int, bytes]]:
    """Every valid sample waiting: (source timestamp ns, CDR bytes with its header)."""
    return [(int(s.sample_info.source_timestamp), s.data) for s in reader.take(N=n)
            if isinstance(s, WireSample)]


def run_topics(plan: RuntimePlan, topics: tuple[str, ...]) -> dict[str, str]:
    """What a run's recorder reads: topic -> type, TF first (the voxel markers need TF
    at a grid's stamp), then /clock, then the selected plan topics."""
    types = {t.name: t.msg_type for t in plan.topics}
    out = {t: types[t] for t in (T.TF_STATIC, T.TF) if t in types}
    out[T.CLOCK] = T.CLOCK_MSG
    out.update({t: types[t] for t in topics if t not in out})
    return out


def _dds_loop(conn: Any, plan_json: str, tmp: str, path: str, topics: tuple[str, ...],
              domain_id: int) -> None:
    """The run's recorder process (``wire.record.child_main`` runs it): DDS in, a bag out.
    Not niced, unlike the in-process recorder: a best-effort image the receive thread
    has no CPU for is lost, not late."""
    try:
        plan = RuntimePlan.model_validate_json(plan_json)
        sink = BagSink(plan, Path(tmp), Path(path), topics)
        sink.declare_all()
        store = msgs.typestore()
        for msg_type in {*sink.declared_types(), T.CLOCK_MSG, T.CAMERA_INFO_MSG,
                         T.MARKER_ARRAY_MSG, T.IMAGE_MARKER_ARRAY_MSG}:
            store.get_msgdef(msg_type)
        transport = DdsTransport.on_loopback_unless_configured(domain_id)
        readers = {topic: transport.subscriber(topic, msg_type, recorder_qos(topic, msg_type))
                   for topic, msg_type in run_topics(plan, topics).items()}
        waitset = WaitSet(transport.participant)
        for r in readers.values():
            waitset.attach(ReadCondition(r.reader, _ANY))
        conn.send(("ready", None))
    except Exception as exc:
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    received: Counter[str] = Counter()
    expected: dict[str, int] | None = None
    ended = False
    last_sample = time.monotonic()
    error: str | None = None
    while True:
        while conn.poll(0):
            try:
                item = pickle.loads(conn.recv_bytes())
            except EOFError:  # the run's process is gone: leave no half-written bag
                shutil.rmtree(tmp, ignore_errors=True)
                return
            if item == "abort":
                shutil.rmtree(tmp, ignore_errors=True)
                conn.send(("error", "aborted"))
                return
            if item == END:
                ended = True
            elif isinstance(item, tuple) and item and item[0] == EXPECT:
                expected = dict(item[1])
        batch = [(ns, i, topic, data) for i, (topic, r) in enumerate(readers.items())
                 for ns, data in _take(r.reader)]
        # Across topics in log-time order (within a topic the reader's order stands).
        batch.sort(key=lambda b: (b[0], b[1]))
        for ns, _, topic, data in batch:
            received[topic] += 1
            if error is None:
                try:
                    sink.process_cdr(topic, data, ns)
                except Exception as exc:  # reported at the end as OR509
                    error = f"{type(exc).__name__}: {exc}"
        now = time.monotonic()
        if batch:
            last_sample = now
        if ended:
            complete = expected is not None and all(
                received[t] >= n for t, n in expected.items() if t in readers)
            if complete or (not batch and now - last_sample > QUIET_S):
                break
        if not batch:
            waitset.wait(duration(milliseconds=20))
    send_result(conn, sink, tmp, error)


class DdsRecorder(Recorder):
    """``--record`` of a DDS run: the recorder process reads the run's domain itself (no
    bus tap); the run starts it before any node, waits until its readers exist
    (``wait_ready``), and at the end tells it what was published (``expect``)."""

    def __init__(self, plan: RuntimePlan, path: Path, topics: tuple[str, ...],
                 domain_id: int, start_method: str | None = None) -> None:
        self.domain_id = domain_id
        super().__init__(plan, path, topics, clock=lambda: 0.0, start_method=start_method)

    def _child(self, plan: RuntimePlan, path: Path, topics: tuple[str, ...]
               ) -> tuple[Callable[..., None], tuple[Any, ...]]:
        return _dds_loop, (plan.model_dump_json(), str(self._tmp), str(path), tuple(topics),
                           self.domain_id)

    def wait_ready(self, timeout_s: float) -> None:
        """Until the recorder's readers exist on the domain (bounded); RecordError if it
        failed to start or did not answer in time."""
        if not self._conn.poll(timeout_s):
            raise RecordError(f"the recorder did not join DDS domain {self.domain_id} "
                              f"within {timeout_s:g} s")
        status, detail = self._reply()
        if status != "ready":
            raise RecordError(str(detail))

    def expect(self, counts: dict[str, int]) -> None:
        """How many samples each topic carried in the run (the processes' own counts):
        the recorder finishes as soon as it has them all."""
        self._send((EXPECT, dict(counts), 0.0))


# -- openral record: a running graph, no plan ------------------------------------------

def selected(topic: str, patterns: tuple[str, ...]) -> bool:
    """Whether ``openral record`` records ``topic``: every topic but the lockstep's own
    acknowledgements without patterns; with patterns, those matching any of them."""
    if not patterns:
        return not topic.startswith(T.LOCKSTEP_PREFIX + "/")
    return any(fnmatch.fnmatchcase(topic, p) for p in patterns)


# The graph's topics whose name and type no plan changes (topics.py): read from the start.
FIXED: dict[str, str] = {
    T.CLOCK: T.CLOCK_MSG, T.TF: T.TF_MSG, T.TF_STATIC: T.TF_MSG,
    T.JOINT_STATES: T.JOINT_STATE_MSG, T.TASK_COMMAND: T.JOINT_TRAJECTORY_MSG,
    T.KERNEL_COMMAND: T.JOINT_TRAJECTORY_MSG, T.KERNEL_STATUS: T.DIAGNOSTIC_ARRAY_MSG,
    T.OCTREE: T.OCTOMAP_MSG, T.WORLD_VOXELS: T.VOXEL_GRID_MSG,
    T.PROJECTED_MAP: T.OCCUPANCY_GRID_MSG,
    T.DETECTIONS: T.DETECTION2D_ARRAY_MSG, T.WORLD_OBJECTS: T.WORLD_OBJECTS_MSG,
    T.GRASP: T.GRASP_DECLARATION_MSG, T.HELD: T.GRASP_DECLARATION_MSG,
}


class _Topic:
    def __init__(self, topic: str, msg_type: str, reader: Any) -> None:
        self.topic, self.msg_type, self.reader = topic, msg_type, reader
        self.profile = T.topic_qos(topic, msg_type)


def record_graph(domain_id: int, path: Path, patterns: tuple[str, ...],
                 stop: Callable[[], bool], note: Callable[[str], None] = lambda _: None,
                 on_ready: Callable[[BagFolder], None] = lambda _: None) -> Recording:
    """Record every (selected) topic published on ``domain_id`` into a bag at ``path``
    until ``stop()`` holds, then write the bag whole and return what it holds.

    RecordError (before anything is recorded) when PATH cannot take a bag. Whatever ends
    it otherwise (an error, a KeyboardInterrupt), the partial bag is removed; a process
    killed outright leaves its locked folder, which the next recording over PATH removes.
    """
    try:
        folder = BagFolder(path)
    except OSError as exc:  # not writable, or not a folder on the way
        raise RecordError(f"{exc.strerror or exc}: {exc.filename or path}") from None
    try:
        bag = BagFile(folder.tmp, path)
        transport = DdsTransport.on_loopback_unless_configured(domain_id)
        found = BuiltinDataReader(transport.participant, BuiltinTopicDcpsPublication)
        waitset = WaitSet(transport.participant)
        waitset.attach(ReadCondition(found, _ANY))
        store = msgs.typestore()
        topics: dict[str, _Topic] = {}
        skipped: set[str] = set()

        def subscribe(topic: str, msg_type: str) -> _Topic:
            entry = topics[topic] = _Topic(topic, msg_type, transport.subscriber(
                topic, msg_type, recorder_qos(topic, msg_type)).reader)
            waitset.attach(ReadCondition(entry.reader, _ANY))
            return entry

        for topic, msg_type in FIXED.items():
            if selected(topic, patterns):
                subscribe(topic, msg_type)
        on_ready(folder)
        while True:
            stopping = stop()
            for endpoint in found.take(N=64):
                topic = ros_topic_name(getattr(endpoint, "topic_name", "") or "")
                msg_type = ros_type_name(getattr(endpoint, "type_name", "") or "")
                if topic is None or topic in skipped or not selected(topic, patterns):
                    continue
                known = topics.get(topic)
                if known is None and (msg_type is None or msg_type not in store.fielddefs):
                    skipped.add(topic)
                    note(f"{topic}: its type {endpoint.type_name} is not a message type the "
                         "recorder knows; not recorded")
                    continue
                if known is not None and msg_type != known.msg_type:
                    skipped.add(topic)
                    note(f"{topic}: a writer of type {endpoint.type_name} (the recorder reads "
                         f"{known.msg_type} there); its samples are not recorded")
                    continue
                entry = known or subscribe(topic, msg_type)  # type: ignore[arg-type]
                bag.conn(topic, entry.msg_type, entry.profile)  # a channel from now on
            batch = [(ns, i, t, data) for i, t in enumerate(topics.values())
                     for ns, data in _take(t.reader)]
            batch.sort(key=lambda b: (b[0], b[1]))
            for ns, _, t, data in batch:
                bag.write_cdr(t.topic, t.msg_type, t.profile, data, ns)
            if stopping:  # asked to stop: what was waiting then is in; the bag ends here
                break
            if not batch:
                waitset.wait(duration(milliseconds=50))
        recording = bag.finish()
    except BaseException:
        folder.release()  # the partial bag goes
        raise
    folder.release()
    return recording
