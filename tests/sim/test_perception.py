"""The cross-frame lift in the kitchen (ADR-0052), and its three failure modes.

Plan: panda_mobile, kitchen, --enable-octomap --no-enable-octomap-kernel-check
--enable-object-detector, compiled with compile_plan and run in-process from the start
pose with the arm at home: the map is built only by the body-mounted depth camera, the
detections come only from the agentview RGB camera, and the lift joins them across frames.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from pathlib import Path

import numpy as np
import pytest
from conftest import Harness, start_harness

from openral_cfg.bench.lift import _visible_fraction
from openral_cfg.compiler.compile import compile_plan
from openral_cfg.compiler.plan import RuntimePlan
from openral_cfg.components.world_state import WorldState
from openral_cfg.compose import compile_robot
from openral_cfg.contracts.messages import Detection2D, Detections
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.kinds.object_detector import ObjectDetectorParams
from openral_cfg.kinds.sim_sensor_bridge import SimSensorBridgeParams
from openral_cfg.kinds.world_state import LiftCamera, WorldStateParams
from openral_cfg.lint.pipeline import lint_file
from openral_cfg.perception.recall import recall_object

ROOT = Path(__file__).resolve().parents[2]
ROBOTS = ROOT / "robots"
SCENES = ROOT / "scenes"
VOXELS = "/openral/world_voxels"

pytestmark = pytest.mark.sim


def kitchen_plan(**flags: bool) -> RuntimePlan:
    compiled = compile_robot("panda_mobile", ROBOTS, LaunchOptions(scene="kitchen", **flags))
    assert compiled.plan is not None, compiled.diagnostics
    return compiled.plan


def lift_plan() -> RuntimePlan:
    return kitchen_plan(enable_octomap=True, enable_octomap_kernel_check=False,
                        enable_object_detector=True)


def with_params(plan: RuntimePlan, kind: str, **update) -> RuntimePlan:
    """The plan with one component's params changed (a broken launch, reintroduced)."""
    nodes = []
    for node in plan.components:
        if node.kind == kind:
            params = {**node.params, **update}
            node = node.model_copy(update={"params": params})
        nodes.append(node)
    return plan.model_copy(update={"components": tuple(nodes)})


def world_state(h: Harness) -> WorldState:
    ws = next(c for c in h.executor.components if c.kind == "world_state")
    assert isinstance(ws, WorldState)
    return ws


def run(h: Harness, seconds: float) -> None:
    result = h.executor.run(seconds)
    assert result.ok, result.fault


@pytest.fixture(scope="module")
def main_run() -> Harness:
    h = start_harness(lift_plan(), ROBOTS, SCENES)
    run(h, 3.0)
    return h


def detector_view(h: Harness) -> tuple[str, str]:
    det = h.plan.component("object_detector")
    assert det is not None
    p = det.typed(ObjectDetectorParams)
    bridge = h.plan.component("sim_sensor_bridge")
    assert bridge is not None
    cam = next(c for c in bridge.typed(SimSensorBridgeParams).cameras if c.sensor == p.sensor_id)
    return p.segmentation_topic, cam.mjcf_camera


def test_world_voxels_are_published_for_the_lift(main_run: Harness):
    assert main_run.ctx.bus.count(VOXELS) > 0
    grid = main_run.ctx.bus.latest(VOXELS)
    assert grid.status == "ok" and grid.frame_id == "base_link" and grid.occupancy.any()
    assert main_run.plan.kernel.world_voxel_enabled is False  # perception only


def test_every_half_visible_object_is_lifted_within_2cm(main_run: Harness):
    seg_topic, mjcf_cam = detector_view(main_run)
    seg = main_run.ctx.bus.latest(seg_topic)
    seen = _visible_fraction(main_run.world, seg, mjcf_cam)
    wanted = sorted(label for label, f in seen.items() if f >= 0.5)
    assert len(wanted) == 6  # every object in the kitchen is at least half visible
    truth = main_run.world.ground_truth()
    objects = {o.label: o for o in world_state(main_run).detected_objects}
    assert set(wanted) <= set(objects), (wanted, sorted(objects))
    errors = {lab: float(np.linalg.norm(np.array(objects[lab].xyz) - truth[lab]))
              for lab in wanted}
    assert np.median(list(errors.values())) <= 0.02, errors
    assert max(errors.values()) <= 0.05, errors
    assert all(objects[lab].frame_id == "map" for lab in wanted)


def test_recall_mug_resolves(main_run: Harness):
    res = recall_object(world_state(main_run).detected_objects, "mug")
    assert res.found and res.best is not None and res.best.match == "exact"
    truth = main_run.world.ground_truth()["mug"]
    assert np.linalg.norm(np.array(res.best.xyz) - truth) <= 0.03
    assert main_run.ctx.bus.latest("/openral/world_state/detected_objects").objects


# -- the three ADR-0052 causes, reintroduced one at a time ---------------------------

def test_without_the_voxel_map_nothing_lifts():
    # The compiler refuses this combination outright ...
    linted = lint_file(ROBOTS / "panda_mobile" / "robot.yaml", ROBOTS)
    refused = compile_plan(linted.description, linted.mjcf,
                           LaunchOptions(scene="kitchen", enable_object_detector=True),
                           "panda_mobile/robot.yaml")
    assert refused.plan is None and refused.diagnostics
    # ... so reintroduce it by hand: the lift plan without octomap_server/voxel_bridge.
    plan = lift_plan()
    plan = plan.model_copy(update={"components": tuple(
        n for n in plan.components if n.kind not in ("octomap_server", "voxel_bridge"))})
    h = start_harness(plan, ROBOTS, SCENES)
    run(h, 1.5)
    ws = world_state(h)
    assert ws.detected_objects == ()
    assert ws.skipped and {s.reason for s in ws.skipped} == {"no_voxels"}
    assert recall_object(ws.detected_objects, "mug").found is False


def test_rgb_camera_without_its_optical_tf_is_refused():
    plan = lift_plan()
    det = plan.component("object_detector")
    assert det is not None
    sensor = det.typed(ObjectDetectorParams).sensor_id
    bridge = plan.component("sim_sensor_bridge")
    assert bridge is not None
    kept = [tf for tf in bridge.typed(SimSensorBridgeParams).tf_broadcasts if tf.sensor != sensor]
    plan = with_params(plan, "sim_sensor_bridge",
                       tf_broadcasts=[tf.model_dump(mode="json") for tf in kept])
    h = start_harness(plan, ROBOTS, SCENES)
    run(h, 1.5)
    ws = world_state(h)
    assert ws.detected_objects == ()
    assert ws.skipped and {s.reason for s in ws.skipped} == {"tf_missing"}


def test_detection_stamped_with_the_depth_sensor_is_refused_or_wrong(main_run: Harness):
    # (a) The launch hard-codes sensor_id=front_depth while the detector reads the RGB
    # image: the detector refuses images of another sensor, so nothing is published.
    plan = with_params(lift_plan(), "object_detector", sensor_id="front_depth")
    h = start_harness(plan, ROBOTS, SCENES)
    run(h, 1.0)
    assert h.ctx.bus.count("/openral/perception/objects") == 0
    assert world_state(h).detected_objects == ()

    # (b) Such detections reaching the world state anyway: front_depth is not a lift
    # camera in the plan, so they are refused ...
    good: Detections = main_run.ctx.bus.latest("/openral/perception/objects")
    stamp = good.stamp
    bad = tuple(Detection2D(d.label, d.confidence, d.bbox_xyxy, "front_depth", stamp,
                            d.image_width, d.image_height) for d in good.detections)
    ws = world_state(main_run)
    skips = ws.process(Detections(stamp, "front_depth", bad))
    assert {s.reason for s in skips} == {"unknown_sensor_id"}

    # ... and if the plan had also listed the depth camera as a lift camera (the old
    # launch), the lift uses the wrong intrinsics and extrinsics: far off or refused.
    truth = main_run.world.ground_truth()
    p = ws.params
    k = next(s for s in lint_file(ROBOTS / "panda_mobile" / "robot.yaml", ROBOTS)
             .description.sensors if s.name == "front_depth").intrinsics
    wrong_cams = (*p.cameras, LiftCamera(sensor_id="front_depth",
                                         frame_id="front_depth_optical_frame", intrinsics=k))
    ws.cameras = {c.sensor_id: c for c in wrong_cams}
    # Every track, reported or not: a wrong lift opens a track seen once, which the
    # world state keeps but does not report yet (report_after_observations).
    before = set(ws.tracks)
    skips = ws.process(Detections(stamp, "front_depth", bad))
    new = [tr for tid, tr in ws.tracks.items() if tid not in before]
    errors = [float(np.linalg.norm(np.array(o.xyz) - truth[o.label])) for o in new]
    assert len(skips) + len(new) >= 1
    assert all(e > 0.05 for e in errors), errors
    assert WorldStateParams.model_fields["cameras"]  # the plan's field this relies on


def test_segmentation_follows_the_detector_not_the_camera(main_run: Harness):
    seg_topic, _ = detector_view(main_run)
    image_topic = main_run.plan.detection_camera.image_topic
    bus = main_run.ctx.bus
    # Ticks t = 0 .. 3.0 s inclusive: the 10 Hz camera renders 31 frames, the 5 Hz
    # detector's segmentation pass 16 (t = 0, 0.2, ...), one detection message each.
    assert bus.count(image_topic) == 31
    assert bus.count(seg_topic) == 16
    assert bus.count("/openral/perception/objects") == 16
