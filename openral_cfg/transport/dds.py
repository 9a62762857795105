"""A Cyclone DDS transport that ROS 2 peers (rmw_cyclonedds) can talk to.

What makes it ROS 2 on the wire (docs/ros2.md, "DDS transport"):

- names: ROS topic ``/a/b`` is DDS topic ``rt/a/b``; type ``pkg/msg/T`` is DDS type
  ``pkg::msg::dds_::T_`` (nested types likewise). Peers match by these names only.
- types: one IdlStruct per message type, generated from the rosbags typestore's field
  definitions (the standard ROS 2 Jazzy messages), so the project never hand-writes a
  second copy of a message layout that could drift from the standard one;
- encoding: XCDR1 pinned on every reader and writer (rmw_cyclonedds speaks only XCDR1);
- QoS per topic as ROS 2 peers offer and request it (``qos_for``).

Messages in and out are rosbags message objects, so the bytes a subscriber gets are
decoded by the one CDR implementation the project uses elsewhere (rosbags').

Loopback by default: unless ``CYCLONEDDS_URI`` is set, the domain is created with a
generated configuration bound to ``lo``, multicast off, 127.0.0.1 as the only peer. A
user joins a real network by setting ``CYCLONEDDS_URI`` to their own configuration.

No ``from __future__ import annotations`` here: cyclonedds resolves IdlStruct field types
from real annotation objects, and stringified annotations break that.
"""

import contextlib
import fcntl
import os
import re
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

from cyclonedds.core import (
    DDSException,
    InstanceState,
    Listener,
    Policy,
    Qos,
    ReadCondition,
    SampleState,
    ViewState,
    WaitSet,
)
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.idl import IdlStruct, make_idl_struct
from cyclonedds.idl import types as t
from cyclonedds.idl._machinery import BytesMachine
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration
from rosbags.typesys.store import Typestore

from openral_cfg import topics as T

try:  # what DataWriter.write calls once it has the bytes (cyclonedds' C layer)
    from cyclonedds._clayer import ddspy_write as _write
    from cyclonedds._clayer import ddspy_write_ts as _write_ts
except ImportError:  # pragma: no cover - a cyclonedds without them: DataWriter.write
    _write = _write_ts = None

TOPIC = re.compile(r"^(/[A-Za-z][A-Za-z0-9_]*)+$")
MSGTYPE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*/msg/[A-Za-z][A-Za-z0-9_]*$")
# ROS 2 on Linux keeps domain ids within 0..101 (ports below the ephemeral range); 0 is
# every ROS user's default, so automatic choice starts well above it.
AUTO_DOMAIN_IDS = range(40, 102)

# --- names --------------------------------------------------------------------------------


def dds_topic_name(topic: str) -> str:
    """``/openral/joint_states`` -> ``rt/openral/joint_states`` (rmw's topic prefix)."""
    if not TOPIC.match(topic):
        raise ValueError(f"{topic!r} is not an absolute ROS topic name")
    return "rt" + topic


def ros_topic_name(dds_topic: str) -> str | None:
    """``rt/openral/joint_states`` -> ``/openral/joint_states``; None for a DDS topic that
    is no ROS topic (no ``rt/`` prefix: ``ros_discovery_info``, services)."""
    if not dds_topic.startswith("rt/"):
        return None
    topic = dds_topic[2:]
    return topic if TOPIC.match(topic) else None


def ros_type_name(dds_type: str) -> str | None:
    """``sensor_msgs::msg::dds_::JointState_`` -> ``sensor_msgs/msg/JointState``."""
    parts = dds_type.split("::")
    if len(parts) != 4 or parts[1] != "msg" or parts[2] != "dds_" or not parts[3].endswith("_"):
        return None
    msgtype = f"{parts[0]}/msg/{parts[3][:-1]}"
    return msgtype if MSGTYPE.match(msgtype) else None


def dds_type_name(msgtype: str) -> str:
    """``sensor_msgs/msg/JointState`` -> ``sensor_msgs::msg::dds_::JointState_``."""
    if not MSGTYPE.match(msgtype):
        raise ValueError(f"{msgtype!r} is not a ROS message type name pkg/msg/Type")
    pkg, _, name = msgtype.split("/")
    return f"{pkg}::msg::dds_::{name}_"


# --- types --------------------------------------------------------------------------------

_BASE: dict[str, Any] = {
    "bool": bool,
    "byte": t.uint8,
    "char": t.uint8,
    "int8": t.int8,
    "uint8": t.uint8,
    "int16": t.int16,
    "uint16": t.uint16,
    "int32": t.int32,
    "uint32": t.uint32,
    "int64": t.int64,
    "uint64": t.uint64,
    "float32": t.float32,
    "float64": t.float64,
    "string": str,
}
_BYTES = frozenset({"uint8", "byte", "char"})
# rmw gives a ROS message with no fields one placeholder member (rosidl does the same).
_EMPTY_MEMBER = "structure_needs_at_least_one_member"


def _fast_byte_fields(cls: type[IdlStruct], names: list[str]) -> None:
    """Serialise the uint8[] members of ``cls`` as one block of bytes.

    Declared as sequence<uint8> (so the type information a peer sees is the standard
    one), cyclonedds would pack such a member element by element: ~30 ms for one 640x480
    rgb8 image. Its BytesMachine writes the identical wire form (uint32 length, then the
    bytes) in one copy. The swap reaches into cyclonedds' built machines; if a release
    lays them out differently, the slow, equally correct path stays.
    """
    if not names:
        return
    idl = cls.__idl__
    idl.populate()
    for machine in (getattr(idl, "v1_machine", None), getattr(idl, "v2_machine", None)):
        members = getattr(machine, "members_machines", None)
        if isinstance(members, dict):
            for name in names:
                if name in members:
                    members[name] = BytesMachine()


@dataclass
class WireSample:
    """What a reader of our types gets: the sample's bytes exactly as they came off the
    wire (XCDR1, with the encapsulation header). Decoding is rosbags' job (``from_idl``),
    which avoids building an IdlStruct only to serialise it again."""

    data: bytes


def _wire_deserialize(cls: type, data: bytes, has_header: bool = True,
                      use_version_2: bool | None = None) -> WireSample:
    # cyclonedds' DataReader hands each received buffer to the topic type's deserialize;
    # set on each generated class (not a base class: XTypes would see the base).
    if not has_header or use_version_2:
        raise ValueError("openral DDS types carry XCDR1 with its header only")
    return WireSample(bytes(data))


@cache
def default_typestore() -> Typestore:
    # Jazzy's standard messages plus the ones a plan's topics also use (vision_msgs,
    # octomap_msgs, openral_msgs): every topic of every plan can travel.
    from openral_cfg.msgs import typestore

    return typestore()


class IdlTypes:
    """IdlStruct classes for a typestore's messages, built on first use and cached."""

    def __init__(self, store: Typestore | None = None) -> None:
        self.store = store or default_typestore()
        self._classes: dict[str, type[IdlStruct]] = {}

    def _field_type(self, desc: tuple[Any, Any]) -> Any:
        kind, spec = desc
        kind = int(kind)
        if kind == 1:  # BASE
            name, bound = spec
            if name == "string":
                return t.bounded_str[bound] if bound else str
            return _BASE[name]
        if kind == 2:  # NAME
            return self.idl_type(spec)
        (sub_kind, sub_spec), length = spec
        is_bytes = int(sub_kind) == 1 and sub_spec[0] in _BYTES
        if kind == 3:  # ARRAY
            return t.array[self._field_type((sub_kind, sub_spec)), length]
        if kind == 4:  # SEQUENCE
            del is_bytes  # uint8[] is declared as sequence<uint8>; see _fast_byte_fields
            inner = self._field_type((sub_kind, sub_spec))
            return t.sequence[inner, length] if length else t.sequence[inner]
        raise ValueError(f"unknown rosbags node type {kind}")

    def idl_type(self, msgtype: str) -> type[IdlStruct]:
        cls = self._classes.get(msgtype)
        if cls is None:
            _, fields = self.store.fielddefs[msgtype]
            members = {name: self._field_type(desc) for name, desc in fields}
            if not members:
                members = {_EMPTY_MEMBER: t.uint8}
            cls = make_idl_struct(
                msgtype.replace("/", "_"), dds_type_name(msgtype), members
            )
            cls.deserialize = classmethod(_wire_deserialize)  # type: ignore[method-assign]
            _fast_byte_fields(cls, [
                name for name, (kind, spec) in fields
                if int(kind) == 4 and not spec[1] and int(spec[0][0]) == 1
                and spec[0][1][0] in _BYTES
            ])
            self._classes[msgtype] = cls
        return cls

    def to_idl(self, msg: Any, msgtype: str) -> IdlStruct:
        """A rosbags message as a sample of ``idl_type(msgtype)``."""
        _, fields = self.store.fielddefs[msgtype]
        if not fields:
            return self.idl_type(msgtype)(**{_EMPTY_MEMBER: 0})
        values = {name: self._value(getattr(msg, name), desc) for name, desc in fields}
        return self.idl_type(msgtype)(**values)

    def _value(self, value: Any, desc: tuple[Any, Any]) -> Any:
        kind, spec = desc
        kind = int(kind)
        if kind == 1:
            name = spec[0]
            if name == "bool":
                return bool(value)
            if name == "string":
                return str(value)
            return float(value) if name.startswith("float") else int(value)
        if kind == 2:
            return self.to_idl(value, spec)
        (sub_kind, sub_spec), _ = spec
        if int(sub_kind) == 2:
            return [self.to_idl(v, sub_spec) for v in value]
        if int(sub_kind) == 1 and sub_spec[0] in _BYTES:  # uint8[] and uint8[N]: bytes
            return value if isinstance(value, bytes) else bytes(memoryview(value).cast("B"))
        if hasattr(value, "tolist"):
            return value.tolist()
        return [self._value(v, (sub_kind, sub_spec)) for v in value]

    def cdr(self, msg: Any, msgtype: str) -> bytes:
        """The XCDR1 bytes a ROS 2 peer puts on the wire for ``msg``."""
        return self.to_idl(msg, msgtype).serialize(use_version_2=False)

    def from_wire(self, sample: WireSample | bytes, msgtype: str) -> Any:
        """A received sample as a rosbags message: one decoder for every message."""
        data = sample.data if isinstance(sample, WireSample) else sample
        return self.store.deserialize_cdr(data, msgtype)


# --- QoS ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TopicQos:
    """What this transport offers as a writer and requests as a reader on one topic."""

    name: str
    writer: Qos
    reader: Qos


_XCDR1 = Policy.DataRepresentation(use_cdrv0_representation=True)


def xcdr1_qos(*policies: Any) -> Qos:
    return Qos(_XCDR1, *policies)


SENSOR_DATA = TopicQos(  # rclcpp SensorDataQoS: best effort, volatile, keep last 5
    "sensor_data",
    writer=xcdr1_qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(5)),
    reader=xcdr1_qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(5)),
)
TF_STATIC = TopicQos(  # tf2_ros StaticBroadcasterQoS / StaticListenerQoS
    "tf_static",
    writer=xcdr1_qos(Policy.Reliability.Reliable(duration(seconds=1)),
                     Policy.Durability.TransientLocal, Policy.History.KeepLast(1)),
    reader=xcdr1_qos(Policy.Reliability.Reliable(duration(seconds=1)),
                     Policy.Durability.TransientLocal, Policy.History.KeepLast(1)),
)
# A reliable writer matches both reliable readers (tf2 listeners on /tf, ros2 topic echo)
# and best-effort ones (robot_state_publisher on joint_states, rclcpp's /clock reader);
# our own readers of state take the latest and judge staleness, so best effort suffices.
STATE = TopicQos(
    "state",
    writer=xcdr1_qos(Policy.Reliability.Reliable(duration(seconds=1)),
                     Policy.History.KeepLast(10)),
    reader=xcdr1_qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(10)),
)
# Commands, the kernel's status, the maps: never dropped silently, reliable on both sides.
RELIABLE = TopicQos(
    "reliable",
    writer=xcdr1_qos(Policy.Reliability.Reliable(duration(seconds=1)),
                     Policy.History.KeepLast(10)),
    reader=xcdr1_qos(Policy.Reliability.Reliable(duration(seconds=1)),
                     Policy.History.KeepLast(10)),
)
_PROFILES = {"sensor_data": SENSOR_DATA, "transient_local": TF_STATIC, "reliable": RELIABLE}


# A recorder's readers say what they are in their user data, so a writer can tell a
# recorder (which observes) from a consumer (which makes the sensor bridge render).
RECORDER_USERDATA = b"openral-recorder"


def recorder_qos(topic: str, msg_type: str) -> Qos:
    """What a recorder requests on one topic: what the plan's writer offers there
    (``topics.topic_qos``; reliable where it is reliable, even on topics whose own readers
    take best effort), history keep-all (nothing is overwritten before the recorder takes
    it), marked as a recorder."""
    offered = _PROFILES[T.topic_qos(topic, msg_type)].writer
    policies = [p for p in offered if not isinstance(p, Policy.History.KeepLast)]
    return Qos(*policies, Policy.History.KeepAll, Policy.Userdata(data=RECORDER_USERDATA))


def reader_depth(topic: str, msg_type: str) -> int | None:
    """How many samples of ``topic`` our reader keeps (its KeepLast depth); None for
    /tf_static, whose every sample carries the writer's whole set (nothing is lost when
    one replaces another)."""
    if topic == T.TF_STATIC:
        return None
    for policy in qos_for(topic, msg_type).reader:
        if isinstance(policy, Policy.History.KeepLast):
            return int(policy.depth)
    return None


def qos_for(topic: str, msg_type: str) -> TopicQos:
    """The QoS of one ROS topic on the wire: the writer offers the plan's profile
    (``topics.topic_qos``, the one rule the plan, the bag and the wire share); readers of
    state request best effort (``topics.BEST_EFFORT_READERS``)."""
    if topic in T.BEST_EFFORT_READERS:
        return STATE
    return _PROFILES[T.topic_qos(topic, msg_type)]


# --- configuration and domain ids --------------------------------------------------------------


def loopback_config(max_participants: int = 32) -> str:
    """A Cyclone configuration that never leaves this machine: ``lo`` only, no multicast,
    discovery by unicast to 127.0.0.1 over ``max_participants`` participant ports."""
    return (
        '<CycloneDDS xmlns="https://cdds.io/config"><Domain Id="any">'
        "<General><Interfaces><NetworkInterface name=\"lo\"/></Interfaces>"
        "<AllowMulticast>false</AllowMulticast>"
        # lo's MTU is 64 KiB: big datagrams cut a 640x480 image into ~15 pieces, not ~700.
        "<MaxMessageSize>65000B</MaxMessageSize><FragmentSize>62000B</FragmentSize>"
        "</General>"
        '<Internal><SocketReceiveBufferSize min="default" max="8MB"/></Internal>'
        "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
        f"<MaxAutoParticipantIndex>{int(max_participants)}</MaxAutoParticipantIndex>"
        '<Peers><Peer address="127.0.0.1"/></Peers></Discovery>'
        "</Domain></CycloneDDS>"
    )


def effective_config(environ: dict[str, str] | None = None) -> str | None:
    """None when the user's CYCLONEDDS_URI applies (Cyclone reads it itself), else ours."""
    env = os.environ if environ is None else environ
    return None if env.get("CYCLONEDDS_URI") else loopback_config()


@dataclass
class DomainLease:
    """A domain id held for as long as this object's lock file stays locked."""

    domain_id: int
    _fd: int

    def release(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)  # closing drops the flock
            self._fd = -1


def _lock_dir() -> Path:
    base = os.environ.get("XDG_RUNTIME_DIR") or tempfile.gettempdir()
    path = Path(base) / f"openral-dds-{os.getuid()}"
    path.mkdir(mode=0o700, exist_ok=True)
    return path


def lease_domain_id(candidates: range = AUTO_DOMAIN_IDS) -> DomainLease:
    """The first domain id in ``candidates`` that no other openral run on this machine
    holds. The hold is an flock on a per-id file, so it ends with the process however
    the process ends (no stale claim after a crash)."""
    folder = _lock_dir()
    for domain_id in candidates:
        fd = os.open(folder / f"domain-{domain_id}.lock", os.O_CREAT | os.O_RDWR | os.O_CLOEXEC,
                     0o600)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        return DomainLease(domain_id, fd)
    raise RuntimeError(f"every DDS domain id in {candidates} is in use on this machine")


# --- the transport --------------------------------------------------------------------------


class DdsPublisher:
    def __init__(self, transport: "DdsTransport", topic: str, msgtype: str,
                 qos: Qos | None = None) -> None:
        self.topic, self.msgtype = topic, msgtype
        self._types = transport.types
        dds_topic = transport.topic(topic, msgtype)
        self._recorders: dict[int, bool] = {}  # matched reader handle -> is a recorder
        self.writer = DataWriter(transport.participant, dds_topic,
                                 qos=qos if qos is not None else qos_for(topic, msgtype).writer)
        transport.writer_gids.append(self.writer.guid.bytes)
        # Raw bytes straight to the writer where this cyclonedds has the entry points
        # DataWriter.write itself calls, and the writer speaks XCDR1 (every QoS here asks
        # for it); otherwise the slower, equally correct DataWriter.write.
        self._ref = getattr(self.writer, "_ref", None)
        self._raw = (_write is not None and self._ref is not None
                     and getattr(self.writer, "_use_version_2", True) is False)

    def publish(self, msg: Any, stamp_ns: int | None = None) -> None:
        """Write ``msg``; ``stamp_ns``: its source timestamp (an openral node gives the
        sim time of the tick that published it, which a recorder takes as log time)."""
        if self._raw:
            # rosbags' generated serialiser writes the same XCDR1 bytes as cyclonedds'
            # (tests/unit/test_dds.py), 2-6x faster than building an IdlStruct and
            # packing it member by member in Python; padded to 4 as DataWriter.write pads.
            data = bytes(self._types.store.serialize_cdr(msg, self.msgtype))
            data = data.ljust((len(data) + 3) & ~3, b"\0")
            ret = (_write(self._ref, data) if stamp_ns is None
                   else _write_ts(self._ref, data, stamp_ns))
            if ret < 0:
                raise DDSException(ret, f"writing a sample on {self.topic}")
            return
        self.writer.write(self._types.to_idl(msg, self.msgtype), timestamp=stamp_ns)

    def matched(self) -> int:
        return len(self.writer.get_matched_subscriptions())

    def consumers(self) -> int:
        """Matched readers that are not recorders (``RECORDER_USERDATA``): a recorder
        observes, as an in-process tap does, and never makes a publisher render."""
        count = 0
        for handle in self.writer.get_matched_subscriptions():
            tap = self._recorders.get(handle)
            if tap is None:
                try:
                    data = self.writer.get_matched_subscription_data(handle)
                except Exception:  # unmatched meanwhile: not counted
                    continue
                if data is None:
                    continue
                qos = data.qos
                user = qos[Policy.Userdata] if qos is not None and Policy.Userdata in qos \
                    else None
                tap = self._recorders[handle] = (
                    user is not None and bytes(user.data) == RECORDER_USERDATA)
            count += not tap
        return count


_HANDLE = (1 << 64) - 1  # instance handles are uint64 in SampleInfo, int64 in statuses


class DdsSubscriber:
    def __init__(self, transport: "DdsTransport", topic: str, msgtype: str,
                 qos: Qos | None = None, track_writers: bool = False) -> None:
        self.topic, self.msgtype = topic, msgtype
        self._types = transport.types
        # publication handle -> writer GUID, in the order the writers matched this reader
        # (``track_writers``). Recorded by a listener at the moment of the match, so even
        # a writer that matched, wrote and left before the next take is known by GUID.
        self.writers: dict[int, str] = {}
        listener = Listener(on_subscription_matched=self._on_matched) if track_writers else None
        dds_topic = transport.topic(topic, msgtype)
        self.reader = DataReader(transport.participant, dds_topic,
                                 qos=qos if qos is not None else qos_for(topic, msgtype).reader,
                                 listener=listener)
        transport.reader_gids.append(self.reader.guid.bytes)
        # A wait set wakes the caller when data arrives, instead of a polling sleep that
        # would add its period to every latency.
        self._waitset = WaitSet(transport.participant)
        self._waitset.attach(ReadCondition(self.reader, SampleState.Any | ViewState.Any
                                           | InstanceState.Any))

    def wait(self, timeout_s: float) -> bool:
        """Block until a sample is waiting or ``timeout_s`` passes; True if one is."""
        return self._waitset.wait(duration(seconds=max(0.0, timeout_s))) > 0

    def take(self, n: int = 64) -> list[Any]:
        """Every sample waiting (up to ``n``), oldest first, as rosbags messages."""
        # A writer that goes away (its process ended) leaves an invalid sample: no data.
        return [self._types.from_wire(s, self.msgtype) for s in self.reader.take(N=n)
                if isinstance(s, WireSample)]

    def take_with_writers(self, n: int = 64, stamps: bool = False) -> list[Any]:
        """Every valid sample waiting (up to ``n``), oldest first, undecoded, each with
        the publication handle of the writer that wrote it (from its SampleInfo): the
        caller judges the writer before it decodes a byte (``decode``). ``stamps``: each
        as (sample, handle, source timestamp ns)."""
        if stamps:
            return [(s, s.sample_info.publication_handle & _HANDLE,
                     int(s.sample_info.source_timestamp))
                    for s in self.reader.take(N=n) if isinstance(s, WireSample)]
        return [(s, s.sample_info.publication_handle & _HANDLE)
                for s in self.reader.take(N=n) if isinstance(s, WireSample)]

    def decode(self, sample: WireSample) -> Any:
        return self._types.from_wire(sample, self.msgtype)

    def writer_guid(self, handle: int) -> str:
        """The GUID of writer ``handle``: recorded at its match, else asked now (it may be
        gone by then; "" if nobody knows it any more)."""
        guid = self.writers.get(handle)
        if guid:
            return guid
        try:
            data = self.reader.get_matched_publication_data(handle)
        except Exception:  # an unknown handle is reported as such, never raised
            data = None
        return str(data.key) if data is not None else ""

    def _on_matched(self, reader: DataReader, status: Any) -> None:
        # On Cyclone's thread or the caller's: only dict updates (atomic under the GIL).
        handles = [status.last_publication_handle & _HANDLE]
        with contextlib.suppress(Exception):  # else the last handle alone still counts
            handles += [h & _HANDLE for h in reader.get_matched_publications()]
        for handle in handles:
            if handle in self.writers or handle == 0:
                continue
            try:
                data = reader.get_matched_publication_data(handle)
            except Exception:  # unmatched again already: GUID unknown
                data = None
            if data is not None:
                self.writers[handle] = str(data.key)
            elif status.current_count_change > 0 and handle == handles[0]:
                self.writers[handle] = ""

    def matched(self) -> int:
        return len(self.reader.get_matched_publications())

    def matched_handles(self) -> list[int]:
        return [h & _HANDLE for h in self.reader.get_matched_publications()]


class DdsTransport:
    """One participant on one domain; publishers and subscribers by ROS topic and type."""

    def __init__(self, domain_id: int, *, config: str | None = None,
                 types: IdlTypes | None = None) -> None:
        if not 0 <= domain_id <= 232:
            raise ValueError(f"DDS domain id {domain_id} outside 0..232")
        self.domain_id = domain_id
        # Creating the Domain with a config string applies it to this process's domain;
        # without one, Cyclone reads CYCLONEDDS_URI (the user's network) itself.
        self._domain = Domain(domain_id, config) if config is not None else None
        self.participant = DomainParticipant(domain_id)
        self.types = types or IdlTypes()
        self._topics: dict[str, Topic] = {}
        self.reader_gids: list[bytes] = []
        self.writer_gids: list[bytes] = []
        self._discovery: DataWriter | None = None

    @classmethod
    def on_loopback_unless_configured(cls, domain_id: int) -> "DdsTransport":
        return cls(domain_id, config=effective_config())

    def topic(self, topic: str, msgtype: str) -> Topic:
        existing = self._topics.get(topic)
        if existing is None:
            existing = Topic(self.participant, dds_topic_name(topic), self.types.idl_type(msgtype))
            self._topics[topic] = existing
        return existing

    def announce(self, node_name: str, namespace: str = "/") -> None:
        """Tell ROS 2 tools that this participant is node ``namespace/node_name`` with the
        readers and writers made so far, as rmw_cyclonedds does: a ParticipantEntitiesInfo
        on the DDS topic ``ros_discovery_info`` (no ``rt/`` prefix), reliable, transient
        local, depth 1; gids are the 16-byte DDS GUIDs. Call again after adding endpoints
        (the latest announcement replaces the previous one)."""
        msgtype = "rmw_dds_common/msg/ParticipantEntitiesInfo"
        if self._discovery is None:
            topic = Topic(self.participant, "ros_discovery_info", self.types.idl_type(msgtype))
            self._discovery = DataWriter(self.participant, topic, qos=xcdr1_qos(
                Policy.Reliability.Reliable(duration(seconds=1)),
                Policy.Durability.TransientLocal, Policy.History.KeepLast(1)))
        g = self.types.store.types
        gid = g["rmw_dds_common/msg/Gid"]
        info = g[msgtype](
            gid=gid(data=self.participant.guid.bytes),
            node_entities_info_seq=[g["rmw_dds_common/msg/NodeEntitiesInfo"](
                node_namespace=namespace, node_name=node_name,
                reader_gid_seq=[gid(data=b) for b in self.reader_gids],
                writer_gid_seq=[gid(data=b) for b in self.writer_gids],
            )],
        )
        self._discovery.write(self.types.to_idl(info, msgtype))

    def publisher(self, topic: str, msgtype: str, qos: Qos | None = None) -> DdsPublisher:
        return DdsPublisher(self, topic, msgtype, qos)

    def subscriber(self, topic: str, msgtype: str, qos: Qos | None = None,
                   track_writers: bool = False) -> DdsSubscriber:
        return DdsSubscriber(self, topic, msgtype, qos, track_writers)


def wait_until(condition: Callable[[], bool], timeout_s: float, poll_s: float = 0.005) -> bool:
    """Poll ``condition`` until it holds or ``timeout_s`` passes; every wait is bounded."""
    deadline = time.monotonic() + timeout_s
    while True:
        if condition():
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(poll_s)


def wait_matched(endpoints: "list[DdsPublisher | DdsSubscriber]", timeout_s: float) -> list[str]:
    """Wait, bounded, until every endpoint has matched at least one peer. Returns the
    topics still unmatched when the time is up (empty: all matched), so a run can say
    which connection never came up instead of hanging."""
    wait_until(lambda: all(e.matched() > 0 for e in endpoints), timeout_s)
    return [e.topic for e in endpoints if e.matched() == 0]


@contextmanager
def leased_transport(candidates: range = AUTO_DOMAIN_IDS) -> Iterator[DdsTransport]:
    lease = lease_domain_id(candidates)
    try:
        yield DdsTransport.on_loopback_unless_configured(lease.domain_id)
    finally:
        lease.release()
