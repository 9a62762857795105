"""`--record`: the README main run's bag read back with an independent reader.

Written with rosbags (recorder process), read here with `mcap` + `mcap-ros2-support`'s
decoder: per-topic counts, schema texts, an image's pixels, TF at a detection's stamp,
/tf_static's QoS, and a replay of the world state's lift from the recorded inputs.
"""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from conftest import ROBOTS, SCENES
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from openral_cfg import msgs
from openral_cfg.components.world_state import WorldState
from openral_cfg.compose import compile_robot
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.geometry import make_transform, quat_to_matrix
from openral_cfg.runner.inprocess import RunOutcome, RunSettings, run_plan
from openral_cfg.runtime.bus import Bus
from openral_cfg.runtime.component import RuntimeContext
from openral_cfg.runtime.tf import TfBuffer
from openral_cfg.wire import convert as wire

pytestmark = pytest.mark.sim

DURATION = 2.5


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, RunOutcome, Path]:
    options = LaunchOptions(enable_octomap=True, enable_octomap_kernel_check=False,
                            enable_object_detector=True)
    plan = compile_robot("panda_mobile", ROBOTS, options).plan
    assert plan is not None
    bag = tmp_path_factory.mktemp("rec") / "run"
    out = run_plan(plan, RunSettings(robots_dir=ROBOTS, scenes_dir=SCENES,
                                     duration_s=DURATION, recall="mug", record=bag))
    assert out.exit_code == 0, out.diagnostics
    return plan, out, bag


def _mcap(bag: Path) -> Path:
    files = sorted(bag.glob("*.mcap"))
    assert [f.name for f in files] == ["run.mcap"]
    return files[0]


def _decoded(bag: Path, topics: list[str] | None = None) -> list[tuple[str, int, Any]]:
    with _mcap(bag).open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        return [(ch.topic, msg.log_time, dec)
                for _, ch, msg, dec in reader.iter_decoded_messages(topics=topics,
                                                                   log_time_order=False)]


def test_recording_does_not_change_the_run(recorded) -> None:
    """The recorder only observes: a run without --record gives the same objects, kernel
    decisions and topic counts (OctoMap's writeBinary once turned the live tree into its
    maximum-likelihood form, moving a lifted bowl by 9 mm)."""
    plan, out, _ = recorded
    plain = run_plan(plan, RunSettings(robots_dir=ROBOTS, scenes_dir=SCENES,
                                       duration_s=DURATION, recall="mug"))
    assert plain.report is not None and out.report is not None
    assert plain.report.detected_objects == out.report.detected_objects
    assert plain.report.topics == out.report.topics
    a, b = plain.report.kernel, out.report.kernel
    assert (a.accepted_commands, a.rejected_commands, a.estop) == (
        b.accepted_commands, b.rejected_commands, b.estop)


def test_bag_layout_counts_and_schemas(recorded) -> None:
    plan, out, bag = recorded
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "run.mcap"]
    rec = out.report.recording
    assert rec is not None and rec.path == str(bag) and rec.size_bytes > 1_000_000
    with _mcap(bag).open("rb") as fh:
        reader = make_reader(fh)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None
        counts: Counter[str] = Counter()
        for _, ch, _ in reader.iter_messages():
            counts[ch.topic] += 1
        channels = {c.topic: c for c in summary.channels.values()}
        for topic, ch in channels.items():
            schema = summary.schemas[ch.schema_id]
            assert ch.message_encoding == "cdr" and schema.encoding == "ros2msg"
            # The schema is the full definition text, dependencies included.
            assert schema.data.decode() == msgs.msgdef(schema.name), topic
    # Every plan topic has a channel; counts equal the report's and, for plan topics,
    # the bus's own publish counts.
    assert {t.name for t in plan.topics} <= set(channels)
    assert dict(counts) == {t: n for t, n in rec.messages.items() if n}
    for t in plan.topics:
        assert rec.messages[t.name] == out.report.topics[t.name], t.name
    assert rec.messages["/clock"] == round(DURATION * 50) + 1  # every base tick
    assert rec.messages["/openral/viz/voxels"] == math.floor(DURATION) + 1  # 1 Hz
    assert rec.messages["/openral/viz/objects"] == rec.messages[
        "/openral/world_state/detected_objects"]
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap"
    assert meta["message_count"] == sum(counts.values())


def test_tf_static_is_transient_local(recorded) -> None:
    _, _, bag = recorded
    with _mcap(bag).open("rb") as fh:
        summary = make_reader(fh).get_summary()
    by_topic = {c.topic: c for c in summary.channels.values()}
    static = yaml.safe_load(by_topic["/tf_static"].metadata["offered_qos_profiles"])
    assert static[0]["durability"] == "transient_local" and static[0]["depth"] == 1
    image = yaml.safe_load(by_topic["/openral/cameras/agentview_left/image"]
                           .metadata["offered_qos_profiles"])
    assert image[0]["reliability"] == "best_effort"


def test_image_decodes_to_the_rendered_pixels(recorded) -> None:
    plan, out, bag = recorded
    topic = plan.detection_camera.image_topic
    images = _decoded(bag, [topic])
    last = images[-1][2]
    assert last.encoding == "rgb8" and last.step == last.width * 3
    pixels = np.frombuffer(last.data, np.uint8).reshape(last.height, last.width, 3)
    np.testing.assert_array_equal(pixels, out.detection_image.data)
    info = _decoded(bag, [topic.rsplit("/", 1)[0] + "/camera_info"])[-1][2]
    assert (info.k[0], info.k[2]) == (out.detection_image.fx, out.detection_image.cx)


def _bag_tf(bag: Path) -> TfBuffer:
    buf = TfBuffer(history_s=60.0)
    from openral_cfg.contracts.messages import TransformStamped

    for topic, _, dec in _decoded(bag, ["/tf", "/tf_static"]):
        for ts in dec.transforms:
            r, t = ts.transform.rotation, ts.transform.translation
            mat = make_transform(quat_to_matrix(np.array([r.w, r.x, r.y, r.z])), (t.x, t.y, t.z))
            stamp = ts.header.stamp.sec + ts.header.stamp.nanosec * 1e-9
            buf.set_transform(TransformStamped(stamp, ts.header.frame_id, ts.child_frame_id,
                                               mat), static=topic == "/tf_static")
    return buf


def test_tf_from_the_bag_at_a_detection_stamp_equals_the_runs(recorded) -> None:
    plan, out, bag = recorded
    dets = _decoded(bag, ["/openral/perception/objects"])
    stamps = {d.header.stamp.sec + d.header.stamp.nanosec * 1e-9 for _, _, d in dets}
    assert out.detections.stamp in stamps  # the run's last detections are in the bag
    # The run's own TF (T_optical_from_map at the detection camera's last exposure, as
    # the overlay used it) against TF rebuilt from the bag's /tf and /tf_static.
    buf = _bag_tf(bag)
    t_opt_from_map = buf.lookup(out.detection_image.frame_id, plan.robot.map_frame,
                                out.detection_image.stamp)
    np.testing.assert_allclose(t_opt_from_map, out.image_from_map, atol=1e-9)
    # And at every detection stamp the bag can place the camera (no gap in TF).
    assert all(buf.can_transform(plan.robot.map_frame, out.detection_image.frame_id, s)
               for s in stamps)


def test_replaying_the_bag_reproduces_the_world_states_objects(recorded) -> None:
    """Lift the recorded detections against the recorded voxels with the recorded TF:
    the objects equal what world_state recorded, step by step, within 1 mm."""
    plan, _, bag = recorded
    node = plan.component("world_state")
    assert node is not None
    topics = {"/tf", "/tf_static", "/openral/world_voxels", "/openral/perception/objects",
              "/openral/world_state/detected_objects"}
    ctx_wire = wire.wire_context(plan)
    types = {t.name: t.msg_type for t in plan.topics}
    bus = Bus()
    ctx = RuntimeContext(bus=bus, seed=0, robots_dir=ROBOTS, scenes_dir=SCENES,
                         plan_hash=plan.plan_hash)
    ws = WorldState(node, ctx)
    ws.start()
    out_sub = bus.subscribe(node.publishes[0], "replay")
    compared = 0
    with _mcap(bag).open("rb") as fh:
        for _, ch, msg in make_reader(fh).iter_messages(topics=sorted(topics),
                                                        log_time_order=False):
            decoded = wire.decode(types[ch.topic], msgs.deserialize(msg.data, types[ch.topic]),
                                  ctx_wire.of(ch.topic))
            if ch.topic != "/openral/world_state/detected_objects":
                bus.publish(ch.topic, decoded)
                continue
            ws.step(decoded.stamp)
            (mine,) = out_sub.drain()
            assert [o.label for o in mine.objects] == [o.label for o in decoded.objects]
            for a, b in zip(mine.objects, decoded.objects, strict=True):
                assert np.abs(np.subtract(a.xyz, b.xyz)).max() <= 1e-3
                assert np.abs(np.subtract(a.extent, b.extent)).max() <= 1e-3
            compared += 1
    assert compared == round(DURATION * ws.params.rate_hz) + 1
    assert len(mine.objects) >= 4  # the kitchen objects were lifted, not an empty replay


def test_an_occupied_target_is_or509_and_nothing_runs(tmp_path: Path) -> None:
    plan = compile_robot("panda_mobile", ROBOTS, LaunchOptions()).plan
    assert plan is not None
    target = tmp_path / "run"
    target.mkdir()
    (target / "notes.txt").write_text("mine")
    out = run_plan(plan, RunSettings(robots_dir=ROBOTS, scenes_dir=SCENES, duration_s=0.2,
                                     record=target))
    assert out.exit_code == 1 and out.report is None
    assert [d.code for d in out.diagnostics] == ["OR509"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no temp folder left
    assert [p.name for p in target.iterdir()] == ["notes.txt"]


def test_record_topics_selects_by_glob(tmp_path: Path) -> None:
    plan = compile_robot("panda_mobile", ROBOTS, LaunchOptions()).plan
    assert plan is not None
    out = run_plan(plan, RunSettings(robots_dir=ROBOTS, scenes_dir=SCENES, duration_s=0.2,
                                     record=tmp_path / "b", record_topics=("/tf*",)))
    assert out.exit_code == 0
    assert set(out.report.recording.messages) == {"/tf", "/tf_static", "/clock"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b"]
