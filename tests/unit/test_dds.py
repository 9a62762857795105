"""The DDS transport: ROS 2 names, wire bytes equal rosbags' CDR, QoS, loopback config,
domain ids, and samples crossing to a second process (loopback only, bounded waits).

No ``from __future__ import annotations``: the outside subscriber below defines its own
IdlStruct, and cyclonedds needs real annotation objects.
"""

import importlib.util
import json
import os
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from cyclonedds.core import Policy
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from openral_cfg import topics as T
from openral_cfg.transport.dds import (
    RELIABLE,
    SENSOR_DATA,
    STATE,
    TF_STATIC,
    IdlTypes,
    dds_topic_name,
    dds_type_name,
    effective_config,
    lease_domain_id,
    loopback_config,
    qos_for,
    wait_until,
)

PEER = Path(__file__).resolve().parents[1] / "fixtures" / "dds" / "peer.py"
TYPES = IdlTypes()
STORE = TYPES.store


def _stamp(sec: int, frame: str):
    T = STORE.types["builtin_interfaces/msg/Time"]
    return STORE.types["std_msgs/msg/Header"](stamp=T(sec=sec, nanosec=123), frame_id=frame)


def joint_state():
    return STORE.types["sensor_msgs/msg/JointState"](
        header=_stamp(7, "base_link"),
        name=["panda_joint1", "panda_joint2", "panda_finger_joint1"],
        position=np.array([0.1, -0.785, 0.04]),
        velocity=np.array([0.0, 0.5, -0.25]),
        effort=np.array([], dtype=np.float64),
    )


def image():
    rng = np.random.default_rng(13)
    return STORE.types["sensor_msgs/msg/Image"](
        header=_stamp(2, "agentview_left_optical_frame"), height=48, width=64, encoding="rgb8",
        is_bigendian=0, step=64 * 3, data=rng.integers(0, 256, 48 * 64 * 3, dtype=np.uint8),
    )


def tf_message():
    g = STORE.types
    transforms = [
        g["geometry_msgs/msg/TransformStamped"](
            header=_stamp(3, "base_link"), child_frame_id=child,
            transform=g["geometry_msgs/msg/Transform"](
                translation=g["geometry_msgs/msg/Vector3"](x=0.1 * i, y=-0.2, z=1.5),
                rotation=g["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.38268343,
                                                           w=0.92387953),
            ),
        )
        for i, child in enumerate(("agentview_left_optical_frame", "front_depth_optical_frame"))
    ]
    return g["tf2_msgs/msg/TFMessage"](transforms=transforms)


# --- names and bytes --------------------------------------------------------------------------


def test_ros2_names() -> None:
    assert dds_topic_name("/openral/joint_states") == "rt/openral/joint_states"
    assert dds_type_name("sensor_msgs/msg/JointState") == "sensor_msgs::msg::dds_::JointState_"
    header = TYPES.idl_type("std_msgs/msg/Header")
    assert header.__idl_typename__ == "std_msgs::msg::dds_::Header_"
    for bad in ("openral/x", "/a b", "/"):
        with pytest.raises(ValueError):
            dds_topic_name(bad)
    with pytest.raises(ValueError):
        dds_type_name("sensor_msgs::JointState")


@pytest.mark.parametrize(
    ("msgtype", "make"),
    [
        ("sensor_msgs/msg/JointState", joint_state),
        ("sensor_msgs/msg/Image", image),
        ("tf2_msgs/msg/TFMessage", tf_message),
    ],
)
def test_wire_bytes_equal_rosbags_cdr(msgtype: str, make) -> None:
    msg = make()
    wire = TYPES.cdr(msg, msgtype)
    assert wire[:4] == b"\x00\x01\x00\x00"  # XCDR1, little endian
    assert wire == bytes(STORE.serialize_cdr(msg, msgtype))
    # and back: what a reader gets decodes to the same message
    received = TYPES.idl_type(msgtype).deserialize(wire)  # what a DataReader hands over
    assert received.data == wire
    back = TYPES.from_wire(received, msgtype)
    assert bytes(STORE.serialize_cdr(back, msgtype)) == wire


# --- QoS and configuration ------------------------------------------------------------------


def test_qos_per_topic() -> None:
    assert qos_for("/tf_static", T.TF_MSG) is TF_STATIC
    assert qos_for("/openral/cameras/front_depth/points", T.POINT_CLOUD2_MSG) is SENSOR_DATA
    assert qos_for("/openral/joint_states", T.JOINT_STATE_MSG) is STATE
    assert qos_for("/tf", T.TF_MSG) is STATE and qos_for("/clock", T.CLOCK_MSG) is STATE
    assert qos_for("/openral/kernel/joint_command", T.JOINT_TRAJECTORY_MSG) is RELIABLE
    assert qos_for("/openral/kernel/status", T.DIAGNOSTIC_ARRAY_MSG) is RELIABLE
    # One rule for the plan, the bag and the wire (issue 19): the grid and the octree are
    # reliable, volatile streams, as the plan and the bag always said.
    assert qos_for("/openral/world_voxels", T.VOXEL_GRID_MSG) is RELIABLE
    assert qos_for("/openral/octomap/octree", T.OCTOMAP_MSG) is RELIABLE
    assert RELIABLE.writer[Policy.Durability] is None
    static = TF_STATIC.writer
    assert static[Policy.Durability] == Policy.Durability.TransientLocal
    assert static[Policy.History] == Policy.History.KeepLast(1)
    assert SENSOR_DATA.reader[Policy.Reliability] == Policy.Reliability.BestEffort
    assert STATE.reader[Policy.Reliability] == Policy.Reliability.BestEffort
    assert isinstance(STATE.writer[Policy.Reliability], Policy.Reliability.Reliable)
    for profile in (TF_STATIC, SENSOR_DATA, STATE, RELIABLE):
        for q in (profile.writer, profile.reader):
            assert q[Policy.DataRepresentation] == Policy.DataRepresentation(
                use_cdrv0_representation=True
            )


def test_loopback_config_and_user_override() -> None:
    root = ET.fromstring(loopback_config())
    ns = {"c": "https://cdds.io/config"}
    assert [e.get("name") for e in root.iterfind(".//c:NetworkInterface", ns)] == ["lo"]
    assert root.find(".//c:AllowMulticast", ns).text == "false"
    assert [e.get("address") for e in root.iterfind(".//c:Peer", ns)] == ["127.0.0.1"]
    assert effective_config({}) == loopback_config()
    assert effective_config({"CYCLONEDDS_URI": "file:///etc/mine.xml"}) is None


def test_domain_ids_are_not_shared() -> None:
    a = lease_domain_id()
    b = lease_domain_id()
    try:
        assert a.domain_id != b.domain_id
        # a second process sees both taken and gets a third
        code = (
            "from openral_cfg.transport.dds import lease_domain_id;"
            "print(lease_domain_id().domain_id)"
        )
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             timeout=60, check=True).stdout
        assert int(out) not in {a.domain_id, b.domain_id}
    finally:
        b.release()
        held = a.domain_id
        a.release()
    again = lease_domain_id(range(held, held + 1))
    assert again.domain_id == held
    again.release()


# --- across processes --------------------------------------------------------------------------


def _start(*args: str, env: dict[str, str] | None = None) -> subprocess.Popen[str]:
    proc = subprocess.Popen([sys.executable, str(PEER), *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    assert proc.stdout is not None
    assert proc.stdout.readline().strip() == "ready"
    return proc


def _end(proc: subprocess.Popen[str]) -> None:
    if proc.poll() is None:
        proc.kill()  # by its pid
    proc.wait(timeout=10)


def test_second_process_receives_joint_states() -> None:
    from openral_cfg.transport.dds import DdsTransport

    lease = lease_domain_id()
    proc = None
    try:
        proc = _start("listen", str(lease.domain_id), "5", "30")
        dds = DdsTransport(lease.domain_id, config=loopback_config())
        pub = dds.publisher("/openral/joint_states", "sensor_msgs/msg/JointState")
        # rosbags' bytes straight to the writer (the fast path every plan topic takes)
        assert pub._raw is True
        assert wait_until(lambda: pub.matched() > 0, 20), "no subscriber matched in 20 s"
        deadline = time.monotonic() + 20
        while proc.poll() is None and time.monotonic() < deadline:
            pub.publish(joint_state())
            time.sleep(0.02)
        out, err = proc.communicate(timeout=10)
        assert proc.returncode == 0, err
        received = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
        assert len(received) >= 5
        assert received[0] == {
            "sec": 7, "name": ["panda_joint1", "panda_joint2", "panda_finger_joint1"],
            "position": [0.1, -0.785, 0.04],
        }
    finally:
        if proc is not None:
            _end(proc)
        lease.release()


def _outside_listener():
    """The outside peer's hand-written types (tests/fixtures/dds/outside_listener.py, the
    same module the DDS run test starts as a process): one copy of the ROS 2 declaration."""
    path = Path(__file__).resolve().parents[1] / "fixtures" / "dds" / "outside_listener.py"
    spec = importlib.util.spec_from_file_location("outside_listener", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_outside_subscriber_with_its_own_type_receives_and_rosbags_decodes() -> None:
    lease = lease_domain_id()
    config = loopback_config()
    proc = None
    outside = _outside_listener()
    try:
        # The outside peer joins through CYCLONEDDS_URI, as a user would.
        proc = _start("talk", str(lease.domain_id), "30",
                      env={**os.environ, "CYCLONEDDS_URI": config})
        domain = Domain(lease.domain_id, config)
        participant = DomainParticipant(lease.domain_id)
        topic = Topic(participant, "rt/openral/joint_states", outside.JointState)
        reader = DataReader(participant, topic, qos=STATE.reader)
        got: list = []

        def received() -> bool:
            got.extend(reader.take(N=16))
            return len(got) >= 3

        assert wait_until(received, 20), "no JointState from the project's publisher in 20 s"
        assert got[0].name == ["panda_joint1", "panda_joint2"]
        decoded = STORE.deserialize_cdr(outside.RAW[0], "sensor_msgs/msg/JointState")
        assert decoded.header.frame_id == "base_link"
        assert decoded.position[1] == -0.785 and list(decoded.name) == got[0].name
        assert decoded.header.stamp.sec == got[0].header.stamp.sec
        del domain
    finally:
        if proc is not None:
            _end(proc)
        lease.release()


# --- QoS behaviour and other typestores ---------------------------------------------------------


def test_tf_static_reaches_a_late_subscriber() -> None:
    """/tf_static is transient local depth 1: a reader that joins after the only write
    still gets the last sample (what tf2's static listener relies on)."""
    from openral_cfg.transport.dds import DdsTransport

    lease = lease_domain_id()
    try:
        dds = DdsTransport(lease.domain_id, config=loopback_config())
        pub = dds.publisher("/tf_static", "tf2_msgs/msg/TFMessage")
        first, last = tf_message(), tf_message()
        last.transforms[0].child_frame_id = "last_frame"
        pub.publish(first)
        pub.publish(last)
        late = dds.subscriber("/tf_static", "tf2_msgs/msg/TFMessage")
        got: list = []
        assert wait_until(lambda: bool(got.extend(late.take()) or got), 10)
        assert [m.transforms[0].child_frame_id for m in got] == ["last_frame"]
        # a volatile topic gives a late reader nothing
        cmd = dds.publisher("/openral/kernel/status", "diagnostic_msgs/msg/DiagnosticArray")
        cmd.publish(STORE.types["diagnostic_msgs/msg/DiagnosticArray"](
            header=_stamp(1, "base_link"), status=[]))
        late_status = dds.subscriber("/openral/kernel/status",
                                     "diagnostic_msgs/msg/DiagnosticArray")
        assert not late_status.wait(0.5)
    finally:
        lease.release()


OCTOMAP_MSG = """\
std_msgs/Header header
bool binary
string id
float64 resolution
int8[] data
"""


def test_a_registered_message_type_travels_too() -> None:
    """Types outside the standard store (octomap_msgs, vision_msgs) are registered into a
    typestore from their .msg text; the transport takes any such store."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from openral_cfg.transport.dds import DdsTransport

    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg(OCTOMAP_MSG, "octomap_msgs/msg/Octomap"))
    types = IdlTypes(store)
    assert types.idl_type("octomap_msgs/msg/Octomap").__idl_typename__ == (
        "octomap_msgs::msg::dds_::Octomap_"
    )
    msg = store.types["octomap_msgs/msg/Octomap"](
        header=store.types["std_msgs/msg/Header"](
            stamp=store.types["builtin_interfaces/msg/Time"](sec=4, nanosec=0), frame_id="map"),
        binary=True, id="OcTree", resolution=0.05, data=np.array([1, -2, 3, -128], np.int8),
    )
    assert types.cdr(msg, "octomap_msgs/msg/Octomap") == bytes(
        store.serialize_cdr(msg, "octomap_msgs/msg/Octomap"))
    lease = lease_domain_id()
    try:
        dds = DdsTransport(lease.domain_id, config=loopback_config(), types=types)
        sub = dds.subscriber("/openral/octomap/octree", "octomap_msgs/msg/Octomap")
        pub = dds.publisher("/openral/octomap/octree", "octomap_msgs/msg/Octomap")
        assert wait_until(lambda: pub.matched() > 0 and sub.matched() > 0, 10)
        pub.publish(msg)
        assert sub.wait(5)
        (back,) = sub.take()
        assert back.data.tolist() == [1, -2, 3, -128] and back.resolution == 0.05
    finally:
        lease.release()


def test_a_participant_announces_itself_as_a_ros2_node() -> None:
    """`ros2 node list` reads ParticipantEntitiesInfo from ros_discovery_info (no rt/
    prefix); a late reader gets the latest one (transient local) with our GUIDs."""
    from openral_cfg.transport.dds import DdsTransport

    lease = lease_domain_id()
    try:
        dds = DdsTransport(lease.domain_id, config=loopback_config())
        pub = dds.publisher("/openral/joint_states", "sensor_msgs/msg/JointState")
        sub = dds.subscriber("/openral/kernel/joint_command", "sensor_msgs/msg/JointState")
        dds.announce("safety_kernel")
        msgtype = "rmw_dds_common/msg/ParticipantEntitiesInfo"
        topic = Topic(dds.participant, "ros_discovery_info", TYPES.idl_type(msgtype))
        reader = DataReader(dds.participant, topic, qos=TF_STATIC.reader)
        got: list = []
        assert wait_until(lambda: bool(got.extend(reader.take()) or got), 10)
        info = TYPES.from_wire(got[-1], msgtype)
        assert bytes(info.gid.data) == dds.participant.guid.bytes
        (node,) = info.node_entities_info_seq
        assert (node.node_namespace, node.node_name) == ("/", "safety_kernel")
        assert [bytes(g.data) for g in node.writer_gid_seq] == [pub.writer.guid.bytes]
        assert [bytes(g.data) for g in node.reader_gid_seq] == [sub.reader.guid.bytes]
    finally:
        lease.release()


def test_wait_matched_names_what_never_connected() -> None:
    from openral_cfg.transport.dds import DdsTransport, wait_matched

    lease = lease_domain_id()
    try:
        dds = DdsTransport(lease.domain_id, config=loopback_config())
        states = dds.subscriber("/openral/joint_states", "sensor_msgs/msg/JointState")
        voxels = dds.subscriber("/openral/world_voxels", "sensor_msgs/msg/JointState")
        start = time.monotonic()
        assert wait_matched([states, voxels], 0.3) == ["/openral/joint_states",
                                                        "/openral/world_voxels"]
        assert time.monotonic() - start < 5
        pub = dds.publisher("/openral/joint_states", "sensor_msgs/msg/JointState")
        assert wait_matched([states, voxels, pub], 0.5) == ["/openral/world_voxels"]
    finally:
        lease.release()
