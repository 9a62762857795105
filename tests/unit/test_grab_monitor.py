"""The grab's referee (runtime/grab_monitor.py), itself refereed (issue 22).

Constructed grabs in the real kitchen scene: MuJoCo computes the contacts (``mj_forward``
after the test teleports an object onto a robot geom), and the object's height is set
tick by tick. Each failing grab (a forbidden contact, a drop before the hold ends, a lift
under 5 cm, an E-stop, an unfinished task) must be judged a failure with exactly its
reason; the contacts are judged against the scene's own names (the finger bodies, the
object's body, the base and the floor plane of panda_mobile in kitchen.xml), not against
the referee's own sets."""

from __future__ import annotations

import functools
from pathlib import Path

import mujoco
import numpy as np
import pytest

from openral_cfg.compose import compile_robot
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.contracts.report import GrabPhase
from openral_cfg.description.scene import scene_path
from openral_cfg.kinds.mujoco_sim import MujocoSimParams
from openral_cfg.sim.grab_monitor import HOLD_S, MIN_LIFT_M, GrabMonitor
from openral_cfg.sim.world import SimWorld, compose

ROOT = Path(__file__).resolve().parents[2]
# The scene's own geometry (kitchen.xml + panda_mobile.xml): whose contacts are allowed.
FINGER_BODIES = {"gripper0_leftfinger", "gripper0_rightfinger"}
BASE_BODY = "mobilebase0_base"
MUG_BODY = "obj_mug"
# obj_mug's centre of mass at rest, from kitchen.xml: its body at z 0.9005, and its geoms'
# masses at their heights in the body (the cup 0.25 kg at 0.045, three handle boxes of
# 0.01 kg at 0.075, 0.025 and 0.05). The referee measures the centre, not the body origin.
REST_Z = 0.9005 + (0.25 * 0.045 + 0.01 * (0.075 + 0.025 + 0.05)) / 0.28
DONE = (GrabPhase(phase="lift", start_s=1.0, end_s=2.0, planning_ms=0.0),)


@functools.cache
def _sim() -> MujocoSimParams:
    opts = LaunchOptions(enable_octomap=True, enable_object_detector=True, grab="mug")
    plan = compile_robot("panda_mobile", ROOT / "robots", opts).plan
    assert plan is not None
    node = plan.component("mujoco_sim")
    assert node is not None
    return node.typed(MujocoSimParams)


def _world() -> SimWorld:
    sim = _sim()
    assert sim.scene is not None
    return compose(scene_path(ROOT / "scenes", sim.scene), ROOT / "robots" / sim.robot_mjcf,
                   "panda_mobile", physics_dt=sim.physics_dt, start_name=sim.start)


class Grab:
    """A referee on a fresh kitchen; the test moves the scene and ticks it."""

    def __init__(self, label: str = "mug") -> None:
        self.world = _world()
        self.m, self.d = self.world.model, self.world.data
        self.monitor = GrabMonitor(self.world, _sim(), label)

    def body(self, name: str) -> int:
        return int(mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_BODY, name))

    def _adr(self, body: str) -> int:
        return int(self.m.jnt_qposadr[self.m.body_jntadr[self.body(body)]])

    def lift(self, dz: float, body: str = MUG_BODY) -> None:
        """The object back at its rest pose, raised by dz (no physics step: exact
        heights)."""
        adr = self._adr(body)
        self.d.qpos[adr:adr + 7] = self.m.qpos0[adr:adr + 7]
        self.d.qpos[adr + 2] += dz
        mujoco.mj_forward(self.m, self.d)

    def reach_out(self) -> None:
        """The arm stretched over the counter, fingers at 30 mm: the hand clear of the
        other links (at home it is folded beside links 4 and 5)."""
        for name, q in (("robot0_joint2", 0.3), ("robot0_joint4", -1.2), ("robot0_joint6", 1.5),
                        ("gripper0_right_finger_joint1", 0.03),
                        ("gripper0_right_finger_joint2", 0.03)):
            j = int(mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_JOINT, name))
            self.d.qpos[self.m.jnt_qposadr[j]] = q
        mujoco.mj_forward(self.m, self.d)

    def between_the_fingers(self) -> None:
        """The mug centred between the finger pads, 2 cm low (clear of the palm)."""
        left, right = (int(self.m.body_geomadr[self.body(b)]) for b in sorted(FINGER_BODIES))
        mid = (self.d.geom_xpos[left] + self.d.geom_xpos[right]) / 2
        adr = self._adr(MUG_BODY)
        self.d.qpos[adr:adr + 3] = mid - (0.0, 0.0, 0.045 + 0.02)
        self.d.qpos[adr + 3:adr + 7] = (1.0, 0.0, 0.0, 0.0)
        mujoco.mj_forward(self.m, self.d)

    def onto(self, robot_body: str, body: str = MUG_BODY) -> None:
        """Teleport the object's first geom onto a robot body's first geom."""
        adr = self._adr(body)
        g = int(self.m.body_geomadr[self.body(robot_body)])
        self.d.qpos[adr:adr + 3] = self.d.geom_xpos[g] - (0.0, 0.0, 0.045)
        self.d.qpos[adr + 3:adr + 7] = (1.0, 0.0, 0.0, 0.0)
        mujoco.mj_forward(self.m, self.d)

    def hold(self, dz: float, t0: float, t1: float, dt: float = 0.02) -> float:
        """Tick from t0 to t1 (inclusive) with the object at rest + dz; returns t1."""
        self.lift(dz)
        for t in np.arange(t0, t1 + dt / 2, dt):
            self.monitor.tick(float(t))
        return t1

    def report(self, outcome: str = "done", estop: bool = False):
        return self.monitor.report(outcome, DONE, estop, accepted=10, rejected={},
                                   exclusion_ticks=0)

    def contacts(self) -> list[tuple[str, str]]:
        """(robot body, other "body/geom") of each contact MuJoCo has now."""
        out = []
        for i in range(self.d.ncon):
            c = self.d.contact[i]
            pair = []
            for g in (int(c.geom1), int(c.geom2)):
                b = int(self.m.geom_bodyid[g])
                body = mujoco.mj_id2name(self.m, mujoco.mjtObj.mjOBJ_BODY, b) or "world"
                geom = mujoco.mj_id2name(self.m, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
                pair.append((bool(self.world.robot_body_mask[b]), body, f"{body}/{geom}"))
            if pair[0][0] or pair[1][0]:
                robot, other = (pair[0], pair[1]) if pair[0][0] else (pair[1], pair[0])
                out.append((robot[1], other[2]))
        return out


def _allowed_by_the_scene(robot_body: str, other: str) -> bool:
    """The rule, in the scene's names: a finger with any geom of the mug's body, or the
    base with the floor plane (kitchen.xml's "floor"; the counters are world geoms too)."""
    return (robot_body in FINGER_BODIES and other.split("/")[0] == MUG_BODY) or (
        robot_body == BASE_BODY and other == "world/floor")


def test_the_scene_is_what_this_test_assumes() -> None:
    g = Grab()
    assert g.monitor.rest == pytest.approx(REST_Z, abs=1e-9)
    assert (MIN_LIFT_M, HOLD_S) == (0.05, 1.0)
    names = {g.monitor._name(x).split("/")[0] for x in g.monitor.finger_geoms}
    assert names == FINGER_BODIES
    assert {g.monitor._name(x) for x in g.monitor.floor_geoms} == {"world/floor"}


def test_a_clean_grab_succeeds() -> None:
    g = Grab()
    g.hold(0.0, 0.0, 1.0)
    g.reach_out()
    g.between_the_fingers()
    g.monitor.tick(1.02)
    seen = g.contacts()
    assert {r for r, _ in seen} == FINGER_BODIES, seen  # both pads, nothing else
    assert all(_allowed_by_the_scene(r, o) for r, o in seen), seen
    g.hold(0.10, 1.04, 3.0)
    r = g.report()
    assert r.success and r.failures == (), r.failures
    assert r.contacts and all(c.allowed for c in r.contacts)
    assert r.final_height_m == pytest.approx(REST_Z + 0.10, abs=1e-5)
    assert r.min_height_last_1s_m == pytest.approx(REST_Z + 0.10, abs=1e-5)
    assert r.time_to_grasp_s == 1.0


@pytest.mark.parametrize("robot_body", ["robot0_link5", "robot0_link7", "robot0_hand"])
def test_a_forbidden_contact_fails_the_grab(robot_body: str) -> None:
    """The object against the forearm, the wrist or the palm: MuJoCo's contacts say so,
    and the referee agrees with the scene on every one of them."""
    g = Grab()
    g.hold(0.0, 0.0, 1.0)
    g.onto(robot_body)
    seen = g.contacts()
    assert any(r == robot_body and o.startswith(MUG_BODY + "/") for r, o in seen), seen
    g.monitor.tick(1.5)
    g.hold(0.10, 1.52, 3.0)
    r = g.report()
    assert not r.success
    judged = {(c.robot_geom.split("/")[0], c.other_geom): c.allowed for c in r.contacts}
    assert judged == {k: _allowed_by_the_scene(*k) for k in judged}
    bad = [c for c in r.contacts if not c.allowed]
    assert bad and bad[0].first_s == 1.5
    assert r.failures == (f"{len(bad)} forbidden contact(s), first {bad[0].robot_geom} with "
                          f"{bad[0].other_geom} at 1.50 s",)


def test_a_finger_on_another_object_is_forbidden() -> None:
    g = Grab()
    g.onto("gripper0_leftfinger", body="obj_bowl")
    g.monitor.tick(0.5)
    g.hold(0.10, 0.52, 2.0)
    r = g.report()
    assert not r.success and len(r.failures) == 1 and "forbidden contact" in r.failures[0]
    assert all(not c.allowed for c in r.contacts if "obj_bowl" in c.other_geom)


def test_a_drop_before_the_hold_ends_fails() -> None:
    g = Grab()
    g.hold(0.10, 0.0, 2.0)
    g.hold(0.0, 2.02, 2.5)  # dropped back onto the counter half a second before the end
    r = g.report()
    assert not r.success
    assert r.failures == ("the object was not held 5 cm above rest for the last 1 s "
                          "(lowest +0.0 cm)",)


@pytest.mark.parametrize(("dz", "ok"), [(MIN_LIFT_M - 0.001, False), (MIN_LIFT_M + 0.001, True)])
def test_the_lift_must_be_at_least_5_cm(dz: float, ok: bool) -> None:
    g = Grab()
    g.hold(dz, 0.0, 2.0)
    r = g.report()
    assert r.success is ok
    if not ok:
        assert r.failures == ("the object was not held 5 cm above rest for the last 1 s "
                              "(lowest +4.9 cm)",)


@pytest.mark.parametrize(("dip_before_end", "ok"), [(HOLD_S + 0.04, True),
                                                     (HOLD_S - 0.04, False)])
def test_the_hold_is_judged_over_the_last_second(dip_before_end: float, ok: bool) -> None:
    """A dip to rest just before the last second does not count; just inside it does."""
    g = Grab()
    end = 3.0
    g.hold(0.10, 0.0, end - dip_before_end - 0.02)
    g.hold(0.0, end - dip_before_end, end - dip_before_end)
    g.hold(0.10, end - dip_before_end + 0.02, end)
    r = g.report()
    assert r.success is ok, r.failures


def test_an_estop_fails_an_otherwise_clean_grab() -> None:
    g = Grab()
    g.hold(0.10, 0.0, 2.0)
    r = g.report(estop=True)
    assert not r.success and r.failures == ("the kernel E-stopped",) and r.kernel_estop


@pytest.mark.parametrize(("outcome", "text"), [
    ("aborted: no grasp pose", "the task did not finish: aborted: no grasp pose"),
    ("", "the task did not finish: still running")])
def test_an_unfinished_task_fails(outcome: str, text: str) -> None:
    g = Grab()
    g.hold(0.10, 0.0, 2.0)
    r = g.report(outcome)
    assert not r.success and r.failures == (text,)
    assert r.outcome == (outcome or "still running")


def test_every_failure_is_listed_together() -> None:
    g = Grab()
    g.onto("robot0_link5")
    g.monitor.tick(0.0)
    g.hold(0.0, 0.02, 1.0)  # put back: the contact stays recorded; never lifted
    r = g.report("aborted: x", estop=True)
    assert not r.success
    assert len(r.failures) == 4
    assert r.failures[0] == "the task did not finish: aborted: x"
    assert r.failures[1].startswith("the object was not held 5 cm above rest")
    assert " forbidden contact(s), first robot0_link" in r.failures[2]
    assert r.failures[3] == "the kernel E-stopped"


def test_no_such_object_is_a_failure() -> None:
    g = Grab("spoon")
    g.monitor.tick(0.0)
    r = g.report()
    assert not r.success and r.failures == ("no scene object labelled 'spoon' to measure",)


def test_the_base_touching_the_mug_is_forbidden() -> None:
    """Only the floor plane is the base's to touch."""
    g = Grab()
    g.onto(BASE_BODY)
    assert any(r == BASE_BODY and o.startswith(MUG_BODY + "/") for r, o in g.contacts())
    g.monitor.tick(0.0)
    g.hold(0.10, 0.02, 2.0)
    r = g.report()
    assert not r.success and "forbidden contact" in r.failures[0]
    assert all(not c.allowed for c in r.contacts)


def test_the_first_forbidden_contact_is_named_with_its_time() -> None:
    g = Grab()
    g.onto("robot0_link5")
    g.monitor.tick(1.23456)  # recorded to 0.1 ms
    g.reach_out()
    g.onto("robot0_hand")
    g.monitor.tick(2.0)
    g.hold(0.10, 2.02, 4.0)
    r = g.report()
    first = r.contacts[0]
    assert first.first_s == 1.2346 and first.robot_geom.startswith("robot0_link")
    assert r.contacts[-1].first_s == 2.0
    assert r.failures[0].endswith(f"first {first.robot_geom} with {first.other_geom} at 1.23 s")


def test_exactly_5_cm_is_enough_and_a_fall_is_reported_below_rest() -> None:
    g = Grab()
    g.hold(MIN_LIFT_M, 0.0, 2.0)
    assert g.report().success
    g = Grab()
    g.hold(-0.10, 0.0, 2.0)  # knocked off the counter
    assert g.report().failures == ("the object was not held 5 cm above rest for the last 1 s "
                                   "(lowest -10.0 cm)",)


def test_an_object_turned_in_the_hand_keeps_its_height() -> None:
    """The apple (a sphere, its body origin at its bottom in kitchen.xml) lifted 10 cm and
    then rolled half a turn between the pads about its own centre: its origin goes 8 cm
    down, its centre stays; the lift is judged by the centre."""
    g = Grab("apple")
    adr = g._adr("obj_apple")
    g.lift(0.10, "obj_apple")
    for t in np.arange(0.0, 1.0, 0.02):
        g.monitor.tick(float(t))
    centre = g.d.xipos[g.body("obj_apple")].copy()
    g.d.qpos[adr + 3:adr + 7] = (0.0, 1.0, 0.0, 0.0)  # half a turn about x
    ipos = g.m.body_ipos[g.body("obj_apple")]  # the centre in the body (4 cm up, a stem)
    assert ipos[2] > 0.04
    g.d.qpos[adr:adr + 3] = centre - ipos * (1.0, -1.0, -1.0)  # the origin now above it
    mujoco.mj_forward(g.m, g.d)
    assert g.d.xpos[g.body("obj_apple")][2] == pytest.approx(centre[2] + ipos[2], abs=1e-9)
    assert g.d.xipos[g.body("obj_apple")] == pytest.approx(centre, abs=1e-9)
    for t in np.arange(1.0, 2.5, 0.02):
        g.monitor.tick(float(t))
    r = g.report()
    assert r.min_height_last_1s_m - r.rest_height_m == pytest.approx(0.10, abs=1e-5)
    assert not any("not held" in f for f in r.failures), r.failures


def test_never_ticked_is_a_failure_and_no_lift_phase_is_none() -> None:
    g = Grab()
    r = g.monitor.report("done", (), False, accepted=0, rejected={}, exclusion_ticks=0)
    assert not r.success and r.failures == ("no scene object labelled 'mug' to measure",)
    assert r.time_to_grasp_s is None and r.min_height_last_1s_m is None


def test_the_report_carries_every_figure_as_given() -> None:
    from openral_cfg.contracts.report import GrabGraspEvent

    g = Grab()
    g.lift(0.0000013)  # a rest height with a 6th decimal, before the referee starts
    monitor = GrabMonitor(g.world, _sim(), "mug")
    g.lift(0.123456)
    for t in (0.0, 0.5, 1.0):
        monitor.tick(t)
    events = (GrabGraspEvent(t_s=0.5, reason="grasp_accepted", track_id=3),)
    r = monitor.report("done", DONE, False, accepted=41, rejected={"envelope": 2},
                       exclusion_ticks=17, grasp_events=events)
    assert r.success and r.phases == DONE and r.time_to_grasp_s == 1.0
    assert r.rest_height_m == round(REST_Z + 0.0000013, 5) == 0.94604
    assert r.final_height_m == round(REST_Z + 0.123456, 5) == 1.06949
    assert r.min_height_last_1s_m == 1.06949
    assert (r.kernel_accepted, r.kernel_rejected, r.grasp_exclusion_ticks, r.grasp_events) == (
        41, {"envelope": 2}, 17, events)
    assert r.label == "mug" and r.outcome == "done" and not r.kernel_estop


@pytest.mark.parametrize("scene", ["clean", "forbidden_and_dropped", "never_ticked"])
def test_a_measurement_carried_as_json_is_judged_the_same(scene: str) -> None:
    """A DDS run's referee ticks in the simulator's process and its result file carries
    ``measured()``: the report made from that JSON (MeasuredGrab) is the monitor's own,
    for a clean grab, a failing one (a forbidden contact, then a drop) and one never
    ticked."""
    import json

    from openral_cfg.sim.grab_monitor import MeasuredGrab

    g = Grab()
    if scene == "clean":
        g.reach_out()
        g.between_the_fingers()
        for t in np.arange(0.0, 1.0, 0.02):
            g.monitor.tick(float(t))
        g.hold(0.08, 1.0, 3.0)
    elif scene == "forbidden_and_dropped":
        g.onto("mobilebase0_base")
        g.monitor.tick(0.5)
        g.hold(0.08, 0.52, 2.0)
        g.hold(0.01, 2.02, 2.5)
    measured = MeasuredGrab(json.loads(json.dumps(g.monitor.measured())))
    for outcome, estop in (("done", False), ("done", True), ("still running", False)):
        expected = g.monitor.report(outcome, DONE, estop, accepted=7, rejected={"stale": 1},
                                    exclusion_ticks=3)
        assert measured.report(outcome, DONE, estop, accepted=7, rejected={"stale": 1},
                               exclusion_ticks=3) == expected
    assert (scene == "clean") == g.report().success
    with pytest.raises(RuntimeError):
        measured.tick(0.0)
