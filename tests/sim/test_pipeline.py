"""The pipelined in-process run (issue 20 part 1): perception in a worker process, its
results delivered exactly ``latency`` later in sim time.

- two pipelined runs with one seed give the same report and the same bag, one of them
  while two busy processes load the machine;
- the pipelined run's detections are the serial run's, each delivered L ticks later
  (log time = stamp + latency), the last L ticks' never; the mug is found where the
  serial run finds it;
- a worker that raises or dies is exit 3 naming its component, and leaves no process
  and no thread behind.

The kernel's staleness under the pipeline is in test_run_repro.py (the kitchen E-stop
and a perception stage gone quiet, both parametrized over the two modes).
"""

from __future__ import annotations

import contextlib
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import ROBOTS, SCENES
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from openral_cfg.compiler.plan import RuntimePlan
from openral_cfg.compose import compile_robot
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.runner.inprocess import RunOutcome, RunSettings, run_plan

pytestmark = pytest.mark.sim

DURATION = 2.0
DETECTIONS = "/openral/perception/objects"
# Wall-clock fields: the only ones two runs may differ in.
STRIP: Any = {"timing": True, "kernel": {"check_ms_mean", "check_ms_max"},
              "recording": {"path"}}


def main_plan(pipeline: bool, **more: Any) -> RuntimePlan:
    options = LaunchOptions(enable_octomap=True, enable_octomap_kernel_check=False,
                            enable_object_detector=True, pipeline=pipeline, **more)
    plan = compile_robot("panda_mobile", ROBOTS, options).plan
    assert plan is not None
    assert (plan.pipeline is not None) == pipeline
    return plan


def run(plan: RuntimePlan, bag: Path | None = None, **more: Any) -> RunOutcome:
    outcome = run_plan(plan, RunSettings(robots_dir=ROBOTS, scenes_dir=SCENES,
                                         duration_s=more.pop("duration", DURATION),
                                         recall="mug", record=bag, **more))
    return outcome


def children() -> list[int]:
    """Live (not zombie) child processes of this test process."""
    kids: list[int] = []
    for task in Path("/proc/self/task").glob("*"):
        with contextlib.suppress(OSError):
            kids += [int(k) for k in (task / "children").read_text().split()]
    alive = []
    for pid in kids:
        with contextlib.suppress(OSError):
            if Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z":
                alive.append(pid)
    return alive


def pipeline_threads() -> list[str]:
    return [t.name for t in threading.enumerate() if t.name.startswith("openral-pipeline")]


def raw_messages(bag: Path) -> dict[str, list[tuple[int, bytes]]]:
    """Per topic, (log time, serialized message) in the bag's order."""
    (mcap,) = sorted(bag.glob("*.mcap"))
    out: dict[str, list[tuple[int, bytes]]] = {}
    with mcap.open("rb") as fh:
        for _, channel, message in make_reader(fh).iter_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append((message.log_time, bytes(message.data)))
    return out


def detections(bag: Path) -> list[tuple[int, int, tuple[Any, ...]]]:
    """(log time ns, stamp ns, ((label, box), ...)) of every detections message."""
    (mcap,) = sorted(bag.glob("*.mcap"))
    out = []
    with mcap.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for _, _, msg, dec in reader.iter_decoded_messages(topics=[DETECTIONS],
                                                           log_time_order=False):
            stamp = dec.header.stamp.sec * 10**9 + dec.header.stamp.nanosec
            boxes = tuple((d.results[0].hypothesis.class_id, round(d.bbox.center.position.x, 6),
                           round(d.bbox.center.position.y, 6), round(d.bbox.size_x, 6),
                           round(d.bbox.size_y, 6)) for d in dec.detections)
            out.append((msg.log_time, stamp, boxes))
    return out


@contextlib.contextmanager
def busy_machine(n: int = 2) -> Any:
    """``n`` processes spinning at full speed: the pipelined run's worker and main loop
    then race each other differently from an idle run."""
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]
    try:
        yield
    finally:
        for h in hogs:
            h.kill()
            h.wait(5)


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[RunOutcome, Path]]:
    root = tmp_path_factory.mktemp("pipeline")
    out: dict[str, tuple[RunOutcome, Path]] = {}
    for name, plan, loaded in (("serial", main_plan(False), False),
                               ("pipelined", main_plan(True), False),
                               ("pipelined_loaded", main_plan(True), True)):
        bag = root / name / "run"  # one bag name: the bag records its own file name
        with busy_machine() if loaded else contextlib.nullcontext():
            outcome = run(plan, bag)
        assert outcome.exit_code == 0, outcome.diagnostics
        out[name] = (outcome, bag)
    return out


def test_two_pipelined_runs_give_identical_reports_and_bags(runs) -> None:
    (a, bag_a), (b, bag_b) = runs["pipelined"], runs["pipelined_loaded"]
    assert a.report is not None and b.report is not None
    assert a.report.pipeline is not None and a.report.pipeline.mode == "pipelined"
    assert a.report.model_dump(exclude=STRIP) == b.report.model_dump(exclude=STRIP)
    (file_a,), (file_b,) = sorted(bag_a.glob("*.mcap")), sorted(bag_b.glob("*.mcap"))
    assert file_a.read_bytes() == file_b.read_bytes()  # byte-identical MCAP
    msgs_a, msgs_b = raw_messages(bag_a), raw_messages(bag_b)
    assert sorted(msgs_a) == sorted(msgs_b)
    for topic in msgs_a:
        assert msgs_a[topic] == msgs_b[topic], topic
    assert children() == [] and pipeline_threads() == []


def test_the_report_says_which_mode_ran(runs) -> None:
    serial, _ = runs["serial"]
    piped, _ = runs["pipelined"]
    assert serial.report is not None and piped.report is not None
    assert serial.report.pipeline is not None and serial.report.pipeline.mode == "serial"
    assert serial.report.timing.pipeline_main_ms is None
    p = piped.report.pipeline
    assert p is not None
    assert (p.latency_s, p.latency_ticks) == (0.2, 10)
    assert p.components == ("octomap_server", "voxel_bridge", "object_detector",
                            "world_state")
    # 5 Hz over 0..2 s: 11 jobs; the one of t = 2.0 would be delivered at 2.2: never.
    assert (p.jobs, p.delivered) == (11, 10)
    assert piped.report.timing.pipeline_main_ms is not None
    assert set(piped.report.timing.components) == set(serial.report.timing.components)


def test_pipelined_detections_are_the_serial_ones_a_latency_later(runs) -> None:
    serial, serial_bag = runs["serial"]
    piped, piped_bag = runs["pipelined"]
    latency_ns = 200_000_000
    want = detections(serial_bag)
    got = detections(piped_bag)
    assert len(want) == 11 and len(got) == 10  # the last frame's are still in flight
    for (log_s, stamp_s, boxes_s), (log_p, stamp_p, boxes_p) in zip(want, got, strict=False):
        assert log_s == stamp_s  # serial: published on the tick of its frame
        assert stamp_p == stamp_s  # the sensor's stamp, never the delivery time
        assert log_p == stamp_p + latency_ns  # delivered exactly L later in sim time
        assert boxes_p == boxes_s
    # Everything the stage publishes is the serial stream, shifted by L.
    for topic in ("/openral/world_voxels", "/openral/octomap/octree"):
        s_msgs, p_msgs = raw_messages(serial_bag)[topic], raw_messages(piped_bag)[topic]
        assert [d for _, d in p_msgs] == [d for _, d in s_msgs][:len(p_msgs)]
        assert [t for t, _ in p_msgs] == [t + latency_ns for t, _ in s_msgs][:len(p_msgs)]
    # The mug: found by both, the pipelined track one frame older (t = 1.8 s vs 2.0 s).
    assert serial.report is not None and piped.report is not None
    assert serial.report.recall is not None and serial.report.recall.found
    assert piped.report.recall is not None and piped.report.recall.found
    a = np.array(serial.report.recall.matches[0].xyz)
    b = np.array(piped.report.recall.matches[0].xyz)
    truth = {g.label: np.array(g.xyz) for g in piped.report.ground_truth}
    assert np.linalg.norm(a - b) < 0.005
    assert np.linalg.norm(b - truth["mug"]) < 0.03
    assert {o.label for o in piped.report.detected_objects} == \
        {o.label for o in serial.report.detected_objects}


@pytest.mark.parametrize("how", ["raise", "exit"])
@pytest.mark.parametrize("component", ["world_state", "sim_sensor_bridge"])
def test_a_worker_fault_is_exit_3_naming_its_component(component: str, how: str) -> None:
    """A perception component, or the depth camera's render in the worker (the bridge's,
    runtime/render_offload.py), that raises or takes the worker down."""
    started = time.monotonic()
    outcome = run(main_plan(True), duration=30.0,
                  pipeline_fault_at=(component, 0.4, how))
    assert time.monotonic() - started < 60
    assert outcome.exit_code == 3
    assert [d.code for d in outcome.diagnostics] == ["OR504"]
    report = outcome.report
    assert report is not None and report.fault is not None and not report.completed
    assert report.fault.component == component
    assert report.fault.phase == "step"
    if how == "raise":
        # The exception itself, as a serial run reports it; it happened at 0.4 s and
        # was found when its result was due, at 0.6 s: late in sim time too.
        assert report.fault.message == \
            f"RuntimeError: injected pipeline fault in {component} at t=0.400 s"
        assert report.fault.sim_time == pytest.approx(0.4)
        assert report.timing.sim_s == pytest.approx(0.6)
    else:
        assert "PipelineWorkerError" in report.fault.message
        assert "exited with code 70" in report.fault.message
    assert children() == [] and pipeline_threads() == []


def test_openral_run_pipeline_on_from_the_command_line(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from openral_cfg.cli import app

    result = CliRunner().invoke(app, [
        "run", "--robot", "panda_mobile", "--robots-dir", str(ROBOTS), "--enable-octomap",
        "--no-enable-octomap-kernel-check", "--enable-object-detector", "--pipeline", "on",
        "--perception-latency", "0.4", "--duration", "1", "--format", "json"],
        catch_exceptions=False)
    assert result.exit_code == 0, result.output
    import json

    report = json.loads(result.stdout)
    assert report["pipeline"]["mode"] == "pipelined"
    assert report["pipeline"]["latency_ticks"] == 20
    # 0..1 s at 5 Hz: 6 jobs, those of 0.8 s and 1.0 s still in flight at the end.
    assert (report["pipeline"]["jobs"], report["pipeline"]["delivered"]) == (6, 4)
    assert report["topics"]["/openral/world_voxels"] == 4
    assert children() == []
