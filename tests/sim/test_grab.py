"""`openral run --grab`: the task from perception only, judged by MuJoCo.

The "Done when" runs are here, and three more kitchen objects (none of these tests is
marked slow: they all run by default; the 10-seed noise sweep is `openral bench grab`).
A grab's contacts are judged here against the scene's own names (panda_mobile's finger
bodies, the object's body, its base and kitchen.xml's floor plane), not only by the
referee's ``allowed`` flag, whose rule is under test too."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import json
from pathlib import Path
from typing import Any

import pytest
from conftest import kitchen_copy
from typer.testing import CliRunner

from openral_cfg.cli import app
from openral_cfg.compiler.plan import RuntimePlan, seal
from openral_cfg.compose import compile_robot
from openral_cfg.contracts.options import LaunchOptions, Override
from openral_cfg.kinds.object_detector import ObjectDetectorParams
from openral_cfg.runner.inprocess import RunSettings, run_plan

ROOT = Path(__file__).resolve().parents[2]
ROBOTS = ROOT / "robots"
SCENES = ROOT / "scenes"
README_FLAGS = ["--enable-octomap", "--no-enable-octomap-kernel-check",
                "--enable-object-detector"]
runner = CliRunner()
# The scene's own geometry (panda_mobile.xml in kitchen.xml): the only robot bodies that
# may touch anything, and what they may touch.
FINGER_BODIES = {"gripper0_leftfinger", "gripper0_rightfinger"}
BASE_BODY = "mobilebase0_base"

pytestmark = pytest.mark.sim


def _grab(*flags: str, scenes: Path | None = None, out: Path | None = None,
          exit_code: int = 0) -> dict[str, Any]:
    """A grab run's JSON report; ``exit_code`` 0 for a grab that must succeed, 4 (completed
    but not done) for one that must not."""
    args = ["run", "--robot", "panda_mobile", "--robots-dir", str(ROBOTS), *flags,
            "--format", "json"]
    if scenes is not None:
        args += ["--scenes-dir", str(scenes)]
    if out is not None:
        args += ["--out", str(out)]
    result = runner.invoke(app, args, catch_exceptions=False)
    assert result.exit_code == exit_code, result.output
    return json.loads(result.stdout)


def _assert_success(report: dict[str, Any], body: str = "obj_mug") -> None:
    g = report["grab"]
    assert g["success"], g["failures"]
    assert g["cause_kind"] is None
    assert g["final_height_m"] - g["rest_height_m"] >= 0.05
    assert g["min_height_last_1s_m"] - g["rest_height_m"] >= 0.05
    assert not report["kernel"]["estop"]["triggered"]
    for c in g["contacts"]:
        robot, other = c["robot_geom"].split("/")[0], c["other_geom"].split("/")[0]
        scene_allows = (robot in FINGER_BODIES and other == body) or (
            robot == BASE_BODY and c["other_geom"] == "world/floor")
        assert scene_allows, c  # a robot body touched something it must not
        assert c["allowed"] == scene_allows, c  # and the referee agrees
    # The fingers really held it: MuJoCo saw finger-object contacts (both pads).
    assert {c["robot_geom"].split("/")[0] for c in g["contacts"]
            if c["other_geom"].split("/")[0] == body} == FINGER_BODIES
    phases = [p["phase"] for p in g["phases"]]
    for a, b in [("recall", "plan"), ("navigate", "pregrasp"), ("approach", "close"),
                 ("lift", "hold")]:
        assert phases.index(a) < phases.index(b)
    assert phases[-1] == "done"


def test_grab_mug_with_the_readme_flags(tmp_path: Path) -> None:
    report = _grab(*README_FLAGS, "--grab", "mug", out=tmp_path)
    _assert_success(report)
    assert report["recall"]["found"]  # --grab implies --recall
    assert report["kernel"]["checks"] == ["envelope", "self_collision"]
    assert report["grab"]["grasp_exclusion_ticks"] == 0  # the baseline has none
    assert report["grab"]["grasp_events"] == []  # ... and reads no declaration
    assert {p.name for p in tmp_path.iterdir()} == {"plan.json", "report.json",
                                                    "detection.png", "grab.png"}
    # Issue 17 part 4: the final list holds each kitchen object once (the banana was
    # there twice, 17 cm apart), and the mug is the one the hand holds.
    labels = [o["label"] for o in report["detected_objects"]]
    assert sorted(labels) == sorted({"mug", "bowl", "apple", "bottle", "can", "banana"})
    assert [o["label"] for o in report["detected_objects"] if o["held"]] == ["mug"]
    truth = {g["label"]: g["lift_error_m"] for g in report["ground_truth"]}
    assert truth["banana"] < 0.06  # the one banana track is the banana, not a drift


def test_grab_mug_with_the_voxel_check_on_from_the_clear_start(tmp_path: Path) -> None:
    """Also recorded: the bag holds the whole task, the grasp declaration and the kernel's
    grant (the camera streams are left out here only to keep the test short)."""
    bag = tmp_path / "bag"
    report = _grab("--enable-octomap", "--enable-object-detector", "--grab", "mug",
                   "--start", "clear", "--record", str(bag),
                   "--record-topics", "/openral/task/*", "--record-topics", "/openral/kernel/*",
                   "--record-topics", "/openral/joint_states")
    _assert_success(report)
    assert "world_voxel" in report["kernel"]["checks"]
    assert report["grab"]["grasp_exclusion_ticks"] > 0  # the hand used the exclusion
    phases = {p["phase"]: p["start_s"] for p in report["grab"]["phases"]}
    assert report["recording"]["messages"]["/openral/task/grasp"] == 1
    seen = _bag(bag)
    # The whole task: from the first tick to the tick the task finished.
    clock = [t for topic, t, _ in seen if topic == "/clock"]
    assert clock[0] == 0.0 and clock[-1] == pytest.approx(phases["done"], abs=1e-6)
    states = [t for topic, t, _ in seen if topic == "/openral/joint_states"]
    assert states[-1] == pytest.approx(phases["done"], abs=0.021)
    # The declaration (from the pre-grasp on) and the kernel's grant, in the same tick.
    [(_, t_decl, decl)] = [s for s in seen if s[0] == "/openral/task/grasp"]
    assert (decl.label, decl.active) == ("mug", True)
    assert t_decl == pytest.approx(phases["pregrasp"], abs=1e-6)
    grants = [(t, {kv.key: kv.value for kv in d.status[0].values}) for topic, t, d in seen
              if topic == "/openral/kernel/status"]
    assert [(t, v["state"]) for t, v in grants if v["reason"] == "grasp_accepted"] == [
        (t_decl, "ok")]
    assert [(e["t_s"], e["reason"], e["track_id"]) for e in report["grab"]["grasp_events"]] == [
        (pytest.approx(t_decl, abs=1e-4), "grasp_accepted", decl.track_id)]


def _bag(bag: Path) -> list[tuple[str, float, Any]]:
    """(topic, log time in s, decoded message) of every message in the bag, read with
    mcap + mcap-ros2-support (not the writer's library)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    [mcap] = sorted(bag.glob("*.mcap"))
    with mcap.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        return [(ch.topic, msg.log_time / 1e9, dec)
                for _, ch, msg, dec in reader.iter_decoded_messages()]


def test_default_start_with_the_check_on_is_still_the_seed_repro() -> None:
    report = _grab("--enable-octomap", "--enable-object-detector", "--grab", "mug",
                   "--duration", "1", exit_code=4)
    estop = report["kernel"]["estop"]
    assert estop["triggered"] and estop["step"] == 1 and estop["kind"] == "world"
    assert not report["grab"]["success"]


def test_grab_still_succeeds_with_the_mug_moved_10_cm(tmp_path: Path) -> None:
    scenes = kitchen_copy(tmp_path, r'<body name="obj_mug" pos="1\.63 0\.3 ',
                          '<body name="obj_mug" pos="1.63 0.2 ')
    report = _grab(*README_FLAGS, "--grab", "mug", scenes=scenes)
    _assert_success(report)
    truth = next(g for g in report["ground_truth"] if g["label"] == "mug")
    assert truth["xyz"][1] == pytest.approx(0.2, abs=0.02)  # it really was elsewhere


def _wrong_camera_plan() -> RuntimePlan:
    """The seed's third failure: detections stamped with the depth sensor's id while the
    detector runs on the RGB camera. The plan is edited and resealed (the compiler never
    produces it); recall gets 3 s to find something."""
    opts = LaunchOptions(enable_octomap=True, enable_octomap_kernel_check=False,
                         enable_object_detector=True, grab="mug",
                         overrides=(Override(component="task_controller",
                                             param="recall_timeout_s", value="3"),
                                    # No search: the point is the refusal, not the views.
                                    Override(component="task_controller",
                                             param="search", value="false")))
    plan = compile_robot("panda_mobile", ROBOTS, opts).plan
    assert plan is not None
    comps = []
    for c in plan.components:
        if c.kind == "object_detector":
            p = c.typed(ObjectDetectorParams).model_copy(update={"sensor_id": "front_depth"})
            c = c.model_copy(update={"params": p.model_dump(mode="json")})
        comps.append(c)
    return seal(plan.model_copy(update={"components": tuple(comps)}))


def test_wrong_camera_stamp_makes_the_grab_refuse(monkeypatch: pytest.MonkeyPatch) -> None:
    from openral_cfg.runner import inprocess
    from openral_cfg.safety.verification import issue

    plan = _wrong_camera_plan()
    # run_plan refuses this plan now (OR530: not what the compiler derives from the
    # description, issue 18); the test is about the grab, so it issues the kernel's
    # token itself, by name, as only a test may (tests/sim/conftest.py does the same).
    refused = inprocess.verify_for_run(plan, ROBOTS)
    assert isinstance(refused, list) and [d.code for d in refused] == ["OR530"]
    monkeypatch.setattr(inprocess, "verify_for_run", lambda p, *a, **k: issue(p.plan_hash))
    outcome = run_plan(plan, RunSettings(robots_dir=ROBOTS, scenes_dir=SCENES,
                                         duration_s=10.0, recall="mug"))
    assert outcome.exit_code == 0 and outcome.report is not None
    g = outcome.report.grab
    assert g is not None and not g.success
    assert "found nothing" in g.outcome
    assert [p.phase for p in g.phases] == ["recall", "aborted"]  # nothing moved toward air
    assert g.contacts == () and abs(g.final_height_m - g.rest_height_m) < 1e-3
    assert not outcome.report.recall.found  # type: ignore[union-attr]


# A grab scenario each (the apple's plan search with the hand in the kernel's model takes
# over a minute): run by `.ci/run` after the suite, with `pytest -m scenario`.
@pytest.mark.scenario
@pytest.mark.parametrize(("label", "body", "kind"), [
    ("apple", "obj_apple", "top_down"), ("can", "obj_can", "top_down"),
    ("bottle", "obj_bottle", "side")])
def test_other_objects_are_grabbed_the_same_way(label: str, body: str, kind: str) -> None:
    """Four of the six kitchen objects with the same code: the apple and the can from
    above, the bottle (46 cm deep on the counter, beyond a top-down reach) from the side,
    pitched down so the forearm stays clear of the counter's edge."""
    report = _grab(*README_FLAGS, "--grab", label)
    _assert_success(report, body)
    chosen = next(p["detail"] for p in reversed(report["grab"]["phases"])
                  if p["phase"] == "carry")
    assert chosen.startswith(f"{kind} grasp"), chosen


@pytest.mark.scenario
def test_the_apple_whose_recheck_failed_by_the_sphere_rule_passes_it_by_the_cubes() -> None:
    """The apple with detector noise, seed 2 (issue 18): seen from the standoff, the
    refined box left a counter cell just outside the grasp exclusion, and by the kernel's
    rule (to the cell's bounding sphere) the kept grasp was short of the recheck's 2.3 cm;
    it went on only because it was clear of contact ("keep the plan under way", whose
    rule tests/unit/test_grab_keep.py holds). With the kernel's voxel check off the plan
    now measures to the cells' cubes: the recheck passes, nothing is re-planned, and
    the apple is lifted."""
    report = _grab(*README_FLAGS, "--grab", "apple", "--seed", "2",
                   "--set", "object_detector.box_jitter_px=2.0",
                   "--set", "object_detector.drop_probability=0.1")
    _assert_success(report, "obj_apple")
    details = [(p["phase"], p["detail"]) for p in report["grab"]["phases"]]
    assert not any(d.startswith("the grasp is no longer clear") for _, d in details), details
    assert not any(d.startswith("keep the plan under way") for _, d in details), details
    assert [ph for ph, _ in details].count("pregrasp") == 1, details


def test_mug_moved_during_the_drive_is_re_recalled_and_handled_safely() -> None:
    """The test (not the task) slides the mug 10 cm along the counter while the robot
    drives; the task must notice it from perception before the pre-grasp and re-plan on
    the new position. It then either lifts the mug, or (when the track's new position is
    off by more than the pads' ~1 cm of slack and a finger lands on the rim, or, with the
    fingers a quarter turn round because the cells where the mug stood are still in the
    map, on its handle) aborts at the approach without closing. The kernel may stop a
    finger that the rim forced past its limit (as it must); nothing else may trip it."""
    from openral_cfg.runtime import executor as executor_mod
    from openral_cfg.runtime.bus import Bus
    from openral_cfg.runtime.component import RuntimeContext
    from openral_cfg.safety.verification import PlanVerification
    from openral_cfg.trust import verify_for_run

    opts = LaunchOptions(enable_octomap=True, enable_octomap_kernel_check=False,
                         enable_object_detector=True, grab="mug")
    plan = compile_robot("panda_mobile", ROBOTS, opts).plan
    assert plan is not None
    token = verify_for_run(plan, ROBOTS)
    assert isinstance(token, PlanVerification), token
    ctx = RuntimeContext(bus=Bus(), seed=0, robots_dir=ROBOTS, scenes_dir=SCENES,
                         plan_hash=plan.plan_hash, verification=token)
    ex = executor_mod.build(plan, ctx)
    with ex:
        assert ex.start() is None
        world = ctx.sim.world
        assert world is not None
        task = ex.component("task_controller").task
        kernel = ex.component("safety_kernel")
        body = world.objects["mug"]
        adr = int(world.model.jnt_qposadr[world.model.body_jntadr[body]])
        rest_z = float(world.data.xpos[body][2])
        moved = []

        def tick(t: float) -> bool:
            if not moved and task.phase == "navigate":
                world.data.qpos[adr + 1] -= 0.10  # freejoint y
                moved.append(t)
            return task.phase in ("done", "aborted")

        result = ex.run(45.0, tick)
        assert result.fault is None
        assert moved, "the drive never started"
        details = [r.detail for r in task.records if r.phase == "plan"]
        assert any("moved" in d for d in details), details
        assert task._plan is not None  # re-planned on the new position (perception only)
        assert abs(task._plan.target.xyz[1] - 0.2) < 0.02
        e = kernel.estop
        assert e is None or (e.kind == "envelope" and "finger" in e.links[0]), e
        lifted = float(world.data.xpos[body][2]) - rest_z >= 0.05
        assert (task.phase == "done" and lifted) or (
            task.phase == "aborted" and "did not reach the grasp pose" in task.outcome
            and task.outcome_kind == "not_reached")
