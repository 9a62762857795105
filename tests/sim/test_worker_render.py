"""The depth camera rendered in the pipeline's worker (runtime/render_offload.py): its frames
are byte for byte the frames the main loop renders, and where it renders is decided once.

- the plan names the cameras only the stage reads (``pipeline.worker_cameras``); a
  reader on the main loop keeps a camera there;
- a pipelined run without a recorder renders front_depth in its worker, on one llvmpipe
  thread, from the shipped kinematic state: every depth image and cloud equals the serial
  run's (rendered on the main loop, on two llvmpipe threads), on a moving arm, so the
  state at the last substep's kinematics (not the final qpos) is what is shipped;
- with a recorder the camera renders on the main loop, as in the serial run;
- a fault in the worker's render is exit 3 naming sim_sensor_bridge, nothing left
  (test_pipeline.py's worker fault test, for the bridge).
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import ROBOTS, SCENES
from test_pipeline import children, main_plan, pipeline_threads, raw_messages, run

from openral_cfg.compiler.pipeline import stage_nodes, worker_cameras
from openral_cfg.compiler.plan import RuntimePlan
from openral_cfg.contracts.messages import DepthImage, PointCloud
from openral_cfg.runner.inprocess import task_script_plan

pytestmark = pytest.mark.sim

DURATION = 2.0
DEPTH = "/openral/cameras/front_depth/depth"
POINTS = "/openral/cameras/front_depth/points"
# The arm sweeps through the depth camera's view while the frames are taken: a frame
# rendered from the final qpos of a tick instead of the last substep's would differ.
# (From home at t = 0, linearly; clear of the base, so the kernel accepts every command.)
SCRIPT = [{"t": 2.0, "positions": {"panda_joint4": -1.6, "panda_joint1": 0.4}}]

Frame = tuple[str, float, bytes]  # (topic, stamp, the data's bytes)


def moving(plan: RuntimePlan) -> RuntimePlan:
    return task_script_plan(plan, SCRIPT)


def frame_bytes(topic: str, msg: Any) -> Frame:
    if isinstance(msg, DepthImage):
        return topic, msg.stamp, np.ascontiguousarray(msg.data).tobytes()
    assert isinstance(msg, PointCloud)
    return topic, msg.stamp, np.ascontiguousarray(msg.points).tobytes()


def serial_frames_child() -> None:
    """In a fresh interpreter (its llvmpipe thread count is its own): the serial run's
    depth-camera frames, read off its bus, pickled to argv[1]."""
    from openral_cfg.runtime import executor
    from openral_cfg.runtime.bus import Bus
    from openral_cfg.runtime.component import RuntimeContext
    from openral_cfg.trust import verify_for_run

    plan = RuntimePlan.model_validate_json(Path(sys.argv[2]).read_text())
    token = verify_for_run(plan, ROBOTS, None, "<plan>")
    bus = Bus()
    frames: list[Frame] = []
    bus.add_tap(lambda topic, msg: frames.append(frame_bytes(topic, msg))
                if topic in (DEPTH, POINTS) else None)
    ctx = RuntimeContext(bus=bus, seed=0, robots_dir=ROBOTS, scenes_dir=SCENES,
                         plan_hash=plan.plan_hash, verification=token)
    with executor.build(plan, ctx) as ex:
        result = ex.run(DURATION)
        assert result.fault is None, result.fault
    Path(sys.argv[1]).write_bytes(pickle.dumps(frames))


def serial_frames(tmp: Path, threads: str) -> list[Frame]:
    plan_file, out = tmp / f"serial-{threads}.json", tmp / f"serial-{threads}.pickle"
    plan_file.write_text(moving(main_plan(False)).model_dump_json())
    here = str(Path(__file__).parent)
    env = dict(os.environ, LP_NUM_THREADS=threads, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    subprocess.run([sys.executable, "-c", f"import sys; sys.path.insert(0, {here!r}); "
                    "from test_worker_render import serial_frames_child; serial_frames_child()",
                    str(out), str(plan_file)], check=True, env=env, cwd=here, timeout=300)
    frames = pickle.loads(out.read_bytes())
    assert isinstance(frames, list)
    return frames


def worker_frames(log: Path) -> list[Frame]:
    frames = []
    with log.open("rb") as fh:
        while True:
            try:
                frames.append(frame_bytes(*pickle.load(fh)))
            except EOFError:
                return frames


@pytest.fixture(scope="module")
def serial(tmp_path_factory: pytest.TempPathFactory) -> list[Frame]:
    return serial_frames(tmp_path_factory.mktemp("serial"), threads="2")


def test_the_plan_names_the_cameras_only_the_stage_reads() -> None:
    plan = main_plan(True)
    assert plan.pipeline is not None and plan.pipeline.worker_cameras == ("front_depth",)
    assert main_plan(False).pipeline is None
    # A main-loop component reading the cloud keeps the camera on the main loop.
    nodes = [n.model_copy(update={"subscribes": (*n.subscribes, POINTS)})
             if n.kind == "task_controller" else n for n in plan.components]
    assert worker_cameras(nodes, stage_nodes(nodes)) == ()
    assert worker_cameras(list(plan.components), stage_nodes(plan.components)) == \
        ("front_depth",)


def test_worker_frames_are_the_serial_frames_byte_for_byte(
        serial: list[Frame], tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # The worker renders on one llvmpipe thread (runtime/pipeline.py), the serial
    # reference on two: the thread count must not change a pixel.
    monkeypatch.delenv("LP_NUM_THREADS", raising=False)
    log = tmp_path / "frames.pickle"
    outcome = run(moving(main_plan(True)), duration=DURATION, pipeline_render_log=log)
    assert outcome.exit_code == 0, outcome.diagnostics
    report = outcome.report
    assert report is not None and report.pipeline is not None
    assert report.pipeline.worker_cameras == ("front_depth",)
    assert report.kernel.accepted_commands == 101  # the arm moved, all the way
    # 5 Hz over 0..2 s: 11 frames, a depth image and a cloud each.
    assert [(topic, stamp) for topic, stamp, _ in serial] == \
        [(topic, i / 5) for i in range(11) for topic in (DEPTH, POINTS)]
    got = worker_frames(log)
    assert len(got) >= 20  # the last job's frame may be cut off by the run's end
    assert got == serial[:len(got)]
    depths = [data for topic, _, data in serial if topic == DEPTH]
    assert len(set(depths)) == len(depths)  # every frame differs: the arm is in view
    # The report counts the frames as the serial run's does; the worker timed them.
    assert report.topics[DEPTH] == report.topics[POINTS] == 11
    timing = report.timing.worker_render
    assert timing is not None and timing.calls == report.pipeline.delivered
    assert children() == [] and pipeline_threads() == []


def test_with_a_recorder_the_camera_renders_on_the_main_loop(
        serial: list[Frame], tmp_path: Path) -> None:
    bag = tmp_path / "run"
    outcome = run(moving(main_plan(True)), bag=bag, duration=DURATION)
    assert outcome.exit_code == 0, outcome.diagnostics
    assert outcome.report is not None and outcome.report.pipeline is not None
    assert outcome.report.pipeline.worker_cameras == ()
    assert outcome.report.timing.worker_render is None
    recorded = raw_messages(bag)
    for topic in (DEPTH, POINTS):
        want = [data for t, _, data in serial if t == topic]
        assert len(recorded[topic]) == len(want) == 11
        if topic == POINTS:  # the cloud's float32 xyz travel as they are
            assert all(w in raw for w, (_, raw) in zip(want, recorded[topic], strict=True))


def test_a_worker_whose_model_differs_from_the_main_loops_refuses_to_render() -> None:
    from openral_cfg.components.worker_render import RenderSetupMismatch, WorkerRender
    from openral_cfg.runtime.bus import Bus
    from openral_cfg.runtime.render_offload import KinematicState, RenderJob, RenderSetup

    render = WorkerRender(main_plan(True), ("front_depth",), Bus(), ROBOTS, SCENES)
    try:
        job = RenderJob("front_depth", 0.0, KinematicState.of(render.world.data))
        with pytest.raises(RuntimeError, match="before the main loop's model was checked"):
            render.render(job)
        with pytest.raises(RenderSetupMismatch, match="differs from the main loop's"):
            render.check(RenderSetup("0" * 64))
    finally:
        render.close()
