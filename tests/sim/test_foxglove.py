"""`openral run --foxglove`: a live run read by a WebSocket client of our own.

The client speaks the Foxglove WebSocket protocol v1 over `websockets` (not the SDK's
code): it reads serverInfo and advertise, subscribes by channel id, and decodes the binary
Message Data (opcode 1: subscription id, receive time, CDR payload) and Time (opcode 2)
frames itself; payloads go through rosbags' typestore (openral_cfg.msgs). All on a free
loopback port with bounded waits. foxglove-sdk 0.30 accepts the protocol under the name
`foxglove.sdk.v1` only (the protocol of `foxglove.websocket.v1` under its new name); the
client offers both names, as Foxglove does.
"""

from __future__ import annotations

import asyncio
import json
import socket
import struct
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import websockets
from conftest import ROBOTS, SCENES
from mcap.reader import make_reader
from typer.testing import CliRunner

from openral_cfg import msgs
from openral_cfg import topics as T
from openral_cfg.cli import app
from openral_cfg.compose import compile_robot
from openral_cfg.contracts import messages as m
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.kinds.mujoco_sim import MujocoSimParams
from openral_cfg.kinds.sim_sensor_bridge import SimSensorBridgeParams
from openral_cfg.live.address import AddressError, parse_address
from openral_cfg.msgs import convert as cv
from openral_cfg.runner.inprocess import RunOutcome, RunSettings, run_plan

pytestmark = pytest.mark.sim

DURATION = 2.0  # sim s: 100 base ticks, 20 detection-camera frames
SUBPROTOCOLS = ["foxglove.websocket.v1", "foxglove.sdk.v1"]
JOINTS = "/openral/joint_states"
runner = CliRunner()


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Client(threading.Thread):
    """Connects (retrying until ``connect_s``), subscribes to ``topics`` (None: every
    channel) as soon as they are advertised, and keeps every frame until the server
    closes or ``total_s`` ends."""

    def __init__(self, port: int, topics: tuple[str, ...] | None, connect_s: float = 30.0,
                 total_s: float = 120.0) -> None:
        super().__init__(daemon=True)
        self.url = f"ws://127.0.0.1:{port}"
        self.topics = topics
        self.connect_s, self.total_s = connect_s, total_s
        self.subprotocol: str | None = None
        self.server_info: dict[str, Any] = {}
        self.channels: dict[int, dict[str, Any]] = {}  # channel id -> advertised channel
        self.subs: dict[int, int] = {}  # subscription id -> channel id
        self.data: list[tuple[str, int, bytes]] = []  # (topic, receive time ns, payload)
        self.times: list[int] = []
        self.statuses: list[dict[str, Any]] = []
        self.error: BaseException | None = None

    def run(self) -> None:
        try:
            asyncio.run(self._main())
        except BaseException as exc:
            self.error = exc

    async def _connect(self) -> Any:
        end = time.monotonic() + self.connect_s
        while True:
            try:
                # proxy=None: a loopback test never goes through an environment's proxy.
                return await websockets.connect(self.url, subprotocols=SUBPROTOCOLS,
                                                proxy=None, open_timeout=2, max_size=None)
            except (OSError, websockets.InvalidHandshake, TimeoutError):
                if time.monotonic() > end:
                    raise
                await asyncio.sleep(0.02)

    async def _main(self) -> None:
        ws = await self._connect()
        self.subprotocol = ws.subprotocol
        end = time.monotonic() + self.total_s
        try:
            while (left := end - time.monotonic()) > 0:
                try:
                    frame = await asyncio.wait_for(ws.recv(), timeout=left)
                except (websockets.ConnectionClosed, TimeoutError):
                    return
                if isinstance(frame, str):
                    await self._text(ws, json.loads(frame))
                elif frame[0] == 0x01:
                    sub_id, t_ns = struct.unpack_from("<IQ", frame, 1)
                    topic = self.channels[self.subs[sub_id]]["topic"]
                    self.data.append((topic, t_ns, bytes(frame[13:])))
                elif frame[0] == 0x02:
                    self.times.append(struct.unpack_from("<Q", frame, 1)[0])
        finally:
            await ws.close()

    async def _text(self, ws: Any, msg: dict[str, Any]) -> None:
        if msg["op"] == "serverInfo":
            self.server_info = msg
        elif msg["op"] == "status":
            self.statuses.append(msg)
        elif msg["op"] == "advertise":
            new = []
            for ch in msg["channels"]:
                self.channels[ch["id"]] = ch
                if self.topics is None or ch["topic"] in self.topics:
                    sub_id = len(self.subs) + 1
                    self.subs[sub_id] = ch["id"]
                    new.append({"id": sub_id, "channelId": ch["id"]})
            if new:
                await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))

    def decoded(self, topic: str) -> list[tuple[int, Any]]:
        ch = next(c for c in self.channels.values() if c["topic"] == topic)
        return [(t, msgs.deserialize(p, ch["schemaName"])) for tp, t, p in self.data
                if tp == topic]


@pytest.fixture(scope="module")
def plan() -> Any:
    options = LaunchOptions(enable_octomap=True, enable_octomap_kernel_check=False,
                            enable_object_detector=True)
    compiled = compile_robot("panda_mobile", ROBOTS, options)
    assert compiled.plan is not None, compiled.diagnostics
    return compiled.plan


def _settings(**kw: Any) -> RunSettings:
    return RunSettings(**{"robots_dir": ROBOTS, "scenes_dir": SCENES, "duration_s": DURATION,
                          "seed": 3, "recall": "mug", **kw})


@pytest.fixture(scope="module")
def live(plan: Any) -> tuple[Client, RunOutcome]:
    """A short run with our client attached from the first tick: it connects while the
    run builds (the run does not wait for it) and subscribes to every channel as it
    appears (the octree too, whose live tree the view snapshots in the run's thread)."""
    port = free_port()
    client = Client(port, None)
    client.start()
    outcome = run_plan(plan, _settings(foxglove=("127.0.0.1", port)))
    client.join(timeout=30)
    assert not client.is_alive(), "the client did not see the server close"
    assert client.error is None, client.error
    return client, outcome


WALL_CLOCK: Any = {"timing": {"wall_s", "build_s", "rtf", "components"},
                   "kernel": {"check_ms_mean", "check_ms_max"}}


def _comparable(outcome: RunOutcome) -> dict[str, Any]:
    assert outcome.exit_code == 0 and outcome.report is not None, outcome.diagnostics
    report = outcome.report
    calls = {k: v.calls for k, v in report.timing.components.items()}
    return {**report.model_dump(mode="json", exclude=WALL_CLOCK), "calls": calls}


def test_a_connected_viewer_does_not_change_the_run(plan: Any, live: Any) -> None:
    """Same seed with and without --foxglove (and a client reading it): the same report,
    apart from wall-clock fields; component call counts and sim time included."""
    client, outcome = live
    received = {tp for tp, _, _ in client.data}
    # What the run publishes reached the viewer, so the comparison covers every path.
    assert {JOINTS, plan.detection_camera.image_topic, "/openral/octomap/octree",
            "/openral/world_voxels", "/openral/viz/voxels", "/openral/viz/objects",
            "/openral/viz/detections", "/tf", "/tf_static", "/clock"} <= received
    plain = run_plan(plan, _settings())
    a, b = _comparable(plain), _comparable(outcome)
    assert a == b
    assert a["detected_objects"], "the run found no objects: a weak comparison"
    # What --out draws into detection.png: the last detections and image, identical too.
    assert plain.detections == outcome.detections and plain.detections.detections
    assert np.array_equal(plain.detection_image.data, outcome.detection_image.data)
    assert outcome.live_summary is not None and "message" in outcome.live_summary
    assert plain.live_summary is None


def test_handshake_server_info_and_schemas(plan: Any, live: Any) -> None:
    client, _ = live
    assert client.subprotocol == "foxglove.sdk.v1"
    assert client.server_info["name"] == "openral run: panda_mobile"
    assert client.server_info["capabilities"] == ["time"]
    by_topic = {c["topic"]: c for c in client.channels.values()}
    # Every plan topic, /clock, the CameraInfo of each camera stream and the markers.
    expected = {t.name for t in plan.topics} | {
        "/clock", "/openral/viz/voxels", "/openral/viz/objects", "/openral/viz/detections",
        *(t.name.rsplit("/", 1)[0] + "/camera_info" for t in plan.topics
          if t.msg_type == T.IMAGE_MSG)}
    assert set(by_topic) == expected
    types = {t.name: t.msg_type for t in plan.topics}
    for topic, ch in by_topic.items():
        assert (ch["encoding"], ch["schemaEncoding"]) == ("cdr", "ros2msg"), topic
        if topic in types:
            assert ch["schemaName"] == types[topic]
        assert ch["schema"] == msgs.msgdef(ch["schemaName"])  # full text, with dependencies
    assert by_topic["/openral/viz/detections"]["schemaName"] == \
        "foxglove_msgs/msg/ImageMarkerArray"


def test_joint_states_decode_with_the_plan_joint_names(plan: Any, live: Any) -> None:
    client, _ = live
    states = client.decoded(JOINTS)
    assert len(states) >= 10, f"only {len(states)} joint states of {int(DURATION * 50)}"
    names = [j.name for j in plan.component("mujoco_sim").typed(MujocoSimParams).joints]
    stamps = []
    for t_ns, js in states:
        assert list(js.name) == names
        assert len(js.position) == len(js.velocity) == len(names)
        stamp = cv.time_ns(cv.from_time(js.header.stamp))
        assert t_ns == stamp  # log time = the publishing tick's sim time = the stamp
        stamps.append(stamp)
    assert stamps == sorted(set(stamps))  # each tick once, in order
    assert stamps[0] >= 0 and stamps[-1] <= int(DURATION * 1e9)


def test_detection_image_decodes_with_the_plan_intrinsics(plan: Any, live: Any) -> None:
    client, _ = live
    cam = plan.detection_camera
    bridge = plan.component("sim_sensor_bridge").typed(SimSensorBridgeParams)
    scale = bridge.render_scale
    width, height = round(cam.intrinsics.width * scale), round(cam.intrinsics.height * scale)
    images = client.decoded(cam.image_topic)
    assert len(images) >= 3, f"only {len(images)} images of {int(DURATION * 10)}"
    for t_ns, img in images:
        assert (img.width, img.height, img.encoding) == (width, height, "rgb8")
        assert img.step == 3 * width and len(img.data) == 3 * width * height
        assert img.header.frame_id == cam.frame_id
        assert t_ns == cv.time_ns(cv.from_time(img.header.stamp))
    pixels = np.asarray(images[-1][1].data).reshape(height, width, 3)
    assert pixels.std() > 5.0  # a rendered kitchen, not a blank frame


def test_sim_time_goes_out_as_time_messages(live: Any) -> None:
    client, _ = live
    assert len(client.times) >= 10
    assert client.times == sorted(client.times)
    assert client.times[-1] <= int(DURATION * 1e9)
    # /clock carries the same clock; the kernel status, decoded, is the kernel's.
    clocks = [cv.time_ns(cv.from_time(c.clock)) for _, c in client.decoded("/clock")]
    assert clocks and set(clocks) <= set(client.times)
    status = client.decoded("/openral/kernel/status")
    assert status and status[-1][1].status[0].name == "safety_kernel"
    assert status[-1][1].status[0].level == 0  # ok: the voxel check is off, no E-stop


def test_an_estop_reaches_the_viewer_as_an_error_status() -> None:
    """With the voxel check on the kernel E-stops at step 1 in the kitchen (README); the
    viewer gets it as the protocol's status message (level 2, error) and in the kernel
    status topic (DiagnosticStatus level 2), with the kernel's figures."""
    options = LaunchOptions(enable_octomap=True, enable_object_detector=True)
    compiled = compile_robot("panda_mobile", ROBOTS, options)
    assert compiled.plan is not None
    port = free_port()
    client = Client(port, ("/openral/kernel/status",))
    client.start()
    outcome = run_plan(compiled.plan, _settings(foxglove=("127.0.0.1", port), duration_s=0.5))
    client.join(timeout=30)
    assert client.error is None, client.error
    assert outcome.report is not None and outcome.report.kernel.estop.triggered
    estop = outcome.report.kernel.estop
    # Sent when it happened, and again to each client that subscribes later (a client
    # subscribing just as it happens may get both): always the same words.
    assert client.statuses and all(st == client.statuses[0] for st in client.statuses)
    status = client.statuses[0]
    assert status["level"] == 2 and status["id"] == "openral-kernel"
    assert status["message"].startswith(f"safety kernel estop at step {estop.step} ")
    assert "world" in status["message"]
    levels = [s.status[0].level for _, s in client.decoded("/openral/kernel/status")]
    assert levels and levels[-1] == 2


def test_the_live_view_sends_the_bytes_the_bag_holds(plan: Any, tmp_path: Path) -> None:
    """One conversion for both: with --record and --foxglove together, every message the
    viewer got is, byte for byte, the one the bag holds for that topic at that time."""
    port = free_port()
    client = Client(port, None)
    client.start()
    bag = tmp_path / "run"
    outcome = run_plan(plan, _settings(foxglove=("127.0.0.1", port), record=bag))
    client.join(timeout=30)
    assert client.error is None, client.error
    assert outcome.exit_code == 0 and outcome.report is not None, outcome.diagnostics
    recorded: dict[tuple[str, int], list[bytes]] = {}
    with (bag / "run.mcap").open("rb") as fh:
        for _, ch, msg in make_reader(fh).iter_messages(log_time_order=False):
            recorded.setdefault((ch.topic, msg.log_time), []).append(bytes(msg.data))
    live: dict[tuple[str, int], list[bytes]] = {}
    for topic, t_ns, payload in client.data:
        live.setdefault((topic, t_ns), []).append(payload)
    # Every message the viewer got is one the bag holds, to the byte (a repeat of
    # /tf_static to a new subscriber is the same bytes again).
    for key, payloads in live.items():
        assert key in recorded, key
        assert all(p in recorded[key] for p in payloads), key
    # And from the tick the client was subscribed on (it subscribes to every channel
    # at once, while the run builds), the viewer got everything the bag has, except
    # voxel markers: drawn once per sim second from the first grid each one saw.
    t0 = min(t for (topic, t) in live if topic == JOINTS)
    missing = [k for k in recorded if k[1] >= t0 + 20_000_000 and k not in live
               and k[0] != "/openral/viz/voxels"]
    assert not missing, missing[:5]
    assert {t for t, _ in live} >= {JOINTS, plan.detection_camera.image_topic, "/tf",
                                    "/openral/viz/detections", "/openral/octomap/octree",
                                    "/openral/viz/voxels", "/clock"}


def test_a_late_viewer_gets_the_static_transforms(plan: Any) -> None:
    """/tf_static is published once; a client subscribing afterwards still gets it. And
    nothing is converted for a topic nobody subscribed to."""
    from openral_cfg.live.foxglove import LiveView

    port = free_port()
    view = LiveView(plan, "127.0.0.1", port, clock=lambda: 0.5)
    try:
        mat = np.eye(4)
        mat[:3, 3] = (0.1, 0.2, 0.3)
        view("/tf_static", m.TFMessage(stamp=0.0, transforms=(
            m.TransformStamped(0.0, "base_link", "cam_optical", mat),)))
        client = Client(port, ("/tf_static",), total_s=5.0)
        client.start()
        deadline = time.monotonic() + 10
        while not client.data and time.monotonic() < deadline:
            time.sleep(0.02)
        view(JOINTS, m.JointState(stamp=0.5, names=("a",), positions=np.zeros(1),
                                  velocities=np.zeros(1)))
        view.tick(0.5)  # a subscription exists: the time goes out
        while not client.times and time.monotonic() < deadline:
            time.sleep(0.02)
    finally:
        stats = view.close()
    client.join(timeout=10)
    assert client.error is None, client.error
    (_, tf), *_ = client.decoded("/tf_static")
    (ts,) = tf.transforms
    assert (ts.header.frame_id, ts.child_frame_id) == ("base_link", "cam_optical")
    assert (ts.transform.translation.x, ts.transform.translation.z) == (0.1, 0.3)
    assert set(stats.sent) == {"/tf_static"}  # no joint state built, no /clock
    assert client.times == [500_000_000]


def test_a_taken_port_is_or511_before_anything_runs(plan: Any) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        t0 = time.perf_counter()
        outcome = run_plan(plan, _settings(foxglove=("127.0.0.1", port)))
    assert outcome.exit_code == 1 and outcome.report is None
    (d,) = outcome.diagnostics
    assert d.code == "OR511" and f"ws://127.0.0.1:{port}" in d.message
    assert "in use" in d.message
    assert time.perf_counter() - t0 < 5.0  # refused at once, nothing was built


@pytest.mark.parametrize(("text", "parsed"), [
    ("8765", ("127.0.0.1", 8765)),
    ("127.0.0.1:9000", ("127.0.0.1", 9000)),
    ("localhost:8765", ("localhost", 8765)),
    ("0.0.0.0:8765", ("0.0.0.0", 8765)),
    ("[::1]:8765", ("::1", 8765)),
    ("robot-7.lab.example:1", ("robot-7.lab.example", 1)),
])
def test_address_forms(text: str, parsed: tuple[str, int]) -> None:
    assert parse_address(text) == parsed


@pytest.mark.parametrize(("text", "why"), [
    ("", "empty"), ("0", "outside 1-65535"), ("65536", "outside 1-65535"),
    ("http", "not a number"), (":8765", "no host"), ("host:", "not a number"),
    ("::1:8765", "IPv6"), ("[::1]8765", "IPv6"), ("[1.2.3.4]:80", "not an IPv6"),
    ("256.1.1.1:80", "neither"), ("bad_host:80", "neither"), ("-a.b:80", "neither"),
])
def test_bad_addresses(text: str, why: str) -> None:
    with pytest.raises(AddressError, match=why):
        parse_address(text)


@pytest.mark.parametrize(("args", "why"), [
    (["--foxglove", "70000"], "outside 1-65535"),
    (["--foxglove", "my host:80"], "neither an IP address nor a host name"),
    (["--foxglove", "8765", "--transport", "dds"], "in-process runs"),
])
def test_cli_usage_errors_exit_2(args: list[str], why: str, tmp_path: Path) -> None:
    result = runner.invoke(app, ["run", "--robot", "panda_mobile", "--robots-dir", str(ROBOTS),
                                 "--duration", "0.1", *args])
    assert result.exit_code == 2, result.output
    text = " ".join(result.output.replace("│", " ").split())  # unwrap the error panel
    assert "--foxglove" in text and why in text
