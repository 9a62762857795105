"""The report's ``grab.cause_kind`` (issue 17): one word for why a grab failed, set by the
task with its sentence where it aborts (task/grab.py) and by the referee and the kernel
(runner/report.grab_cause_kind), never parsed from the sentences. Each case is built to
end in exactly one kind; the precedence is E-stop, forbidden contact, the task's abort,
unfinished, not held."""

from __future__ import annotations

import dataclasses
import typing
from pathlib import Path

import numpy as np
import pytest

from openral_cfg.components.task_controller import grab_config
from openral_cfg.compose import compile_robot
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.contracts.report import GrabAbortKind, GrabCauseKind, GrabPhase
from openral_cfg.kinds.task_controller import TaskControllerParams
from openral_cfg.perception.recall import RecallMatch
from openral_cfg.runner.report import grab_report
from openral_cfg.sim.grab_monitor import MeasuredGrab
from openral_cfg.task.grab import GrabTask, Observation, VoxelView

ROBOTS = Path(__file__).resolve().parents[2] / "robots"
RES = 0.05
REST = 0.9005
LIFT = ({"phase": "lift", "start_s": 9.0, "end_s": 12.0, "planning_ms": 0.0},)


def _measured(lowest_dz: float, contacts: tuple[dict, ...] = ()) -> MeasuredGrab:
    return MeasuredGrab({"label": "mug", "rest": REST, "final": REST + lowest_dz,
                         "recent": [[13.0, REST + lowest_dz], [14.0, REST + lowest_dz]],
                         "contacts": list(contacts)})


def _task(phase: str, outcome: str = "", kind: str | None = None,
          phases: tuple[dict, ...] = LIFT) -> dict:
    return {"phase": phase, "outcome": outcome, "outcome_kind": kind,
            "phases": list(phases), "views": []}


FORBIDDEN = {"robot_geom": "mobilebase0_base/x", "other_geom": "world/counter_back_top",
             "first_s": 3.0, "allowed": False}
ALLOWED = {"robot_geom": "gripper0_leftfinger/pad", "other_geom": "obj_mug/obj_mug_body",
           "first_s": 9.0, "allowed": True}


@pytest.mark.parametrize(("monitor", "task", "kernel", "kind"), [
    (_measured(0.10, (ALLOWED,)), _task("done", "done"), {}, None),
    (_measured(0.01), _task("done", "done"), {}, "not_held"),
    (_measured(0.0), _task("aborted", "no grasp plan: the bowl is 13.9 cm across",
                           "too_wide"), {}, "too_wide"),
    (_measured(0.0), _task("aborted", "not found after 1 view: …", "not_found"), {},
     "not_found"),
    (_measured(0.0), _task("lift"), {}, "unfinished"),
    (_measured(0.0), None, {}, "unfinished"),
    # A forbidden contact outranks the task's own account; the E-stop outranks both.
    (_measured(0.0, (FORBIDDEN,)), _task("aborted", "the hand did not reach the grasp "
                                          "pose; holding", "not_reached"), {},
     "forbidden_contact"),
    (_measured(0.10, (FORBIDDEN,)), _task("done", "done"), {}, "forbidden_contact"),
    (_measured(0.0, (FORBIDDEN,)), _task("aborted", "…", "not_reached"),
     {"estop": {"kind": "world"}}, "estop"),
    (_measured(0.10), _task("done", "done"), {"estop": {"kind": "envelope"}}, "estop"),
    (MeasuredGrab({"label": "mug"}), _task("done", "done"), {}, "no_object"),
], ids=["success", "dropped", "refused", "not-found", "timed-out", "no-task",
        "contact-over-abort", "contact-over-lift", "estop-over-all", "estop-over-lift",
        "no-object"])
def test_the_cause_kind_of_each_ending(monitor, task, kernel, kind) -> None:
    g = grab_report(monitor, task, kernel)
    assert g.cause_kind == kind
    assert g.success == (kind is None)


def test_an_abort_without_a_known_kind_is_refused_loudly() -> None:
    with pytest.raises(ValueError, match="unknown kind 'oops'"):
        grab_report(_measured(0.0), _task("aborted", "…", "oops"), {})


def test_every_abort_kind_is_a_cause_kind() -> None:
    assert set(typing.get_args(GrabAbortKind)) < set(typing.get_args(GrabCauseKind))


# -- the task sets its kind where it aborts -----------------------------------------------
def _params(**kw: object) -> TaskControllerParams:
    options = LaunchOptions(enable_octomap=True, enable_object_detector=True, grab="mug")
    plan = compile_robot("panda_mobile", ROBOTS, options).plan
    assert plan is not None
    p = plan.component("task_controller").typed(TaskControllerParams)  # type: ignore[union-attr]
    return p.model_copy(update=kw)


def _home(cfg) -> np.ndarray:
    params = _params()
    return np.array([params.home_joint_positions.get(n, 0.0) for n in cfg.arm.tree.movable_names])


@pytest.mark.parametrize("search", [False, True])
def test_a_label_never_seen_aborts_not_found(search: bool) -> None:
    params = _params(search=search)
    assert params.grab is not None
    task = GrabTask(grab_config(params.grab, params))
    q = _home(task.cfg)
    t = 0.0
    while task.phase != "aborted" and t < 20.0:
        task.update(Observation(t, q, np.eye(4), None, "no object labelled like 'mug'", None))
        t += 0.1
    assert task.phase == "aborted" and task.outcome_kind == "not_found", task.outcome
    assert task.outcome.startswith("not found after 1 view" if search else "recall_object")


def _plan_kind(match: RecallMatch | None, vox: VoxelView | None,
               **cfg_changes: object) -> tuple[str, str]:
    params = _params()
    assert params.grab is not None
    cfg = dataclasses.replace(grab_config(params.grab, params), **cfg_changes)
    task = GrabTask(cfg)
    q = _home(cfg)
    task._hold = q.copy()
    task._map_from_origin = task._base_from_origin(q)
    found = task._make_plan(Observation(1.0, q, np.eye(4), match, "gone", vox))
    assert isinstance(found, str)
    return task._no_plan_kind, found


EMPTY = VoxelView(np.zeros((60, 60, 10), dtype=np.uint8), np.array([-1.5, -1.5, -0.1]), RES,
                  np.eye(4))
MUG = RecallMatch("mug", (0.8, 0.0, 0.95), (0.13, 0.13, 0.14), 0.9, 0.0, "exact", 3)


def test_each_plan_failure_has_its_kind() -> None:
    assert _plan_kind(None, EMPTY) == ("lost", "the mug is no longer in the world state (gone)")
    assert _plan_kind(MUG, None)[0] == "no_map"
    wide = dataclasses.replace(MUG, geometry_centre=MUG.xyz, geometry_size=(0.14, 0.14, 0.05),
                               geometry_yaw=0.0)
    kind, why = _plan_kind(wide, EMPTY)
    assert kind == "too_wide" and "across at its narrowest" in why
    high = dataclasses.replace(MUG, xyz=(0.8, 0.0, 1.6))
    kind, why = _plan_kind(high, EMPTY, standoff_distances=(0.6,), max_arm_attempts=4)
    assert kind == "out_of_reach" and "beyond the arm's reach" in why
    # The obstacle band full everywhere: no footprint is free.
    full = np.zeros((60, 60, 10), dtype=np.uint8)
    full[:, :, 3] = 1
    kind, why = _plan_kind(MUG, VoxelView(full, EMPTY.origin, RES, np.eye(4)))
    assert kind == "no_base_pose" and "every footprint collides" in why


def test_a_grasp_refusal_at_the_base_is_no_base_pose() -> None:
    from openral_cfg.task.grasp import GraspRefusal, GripperModel, grasp_options

    got = grasp_options(np.array([0.0, 0.0, 1.0]), np.array([0.1, 0.1, 0.1]), RES,
                        np.array([0.0, 0.0]), GripperModel(0.1, 0.027, 0.025),
                        overhead_free=True)
    assert isinstance(got, GraspRefusal) and got.kind == "no_base_pose"


def test_the_phases_of_a_report_are_kept() -> None:
    g = grab_report(_measured(0.10), _task("done", "done"), {})
    assert g.phases == (GrabPhase(phase="lift", start_s=9.0, end_s=12.0, planning_ms=0.0),)


@pytest.mark.parametrize(("why", "kind"), [("the mug moved 0.100 m", "moved"),
                                           ("the grasp is no longer clear", "no_arm_plan")])
def test_re_plans_spent_abort_with_the_kind_of_what_sent_them(why: str, kind: str) -> None:
    params = _params()
    assert params.grab is not None
    task = GrabTask(grab_config(params.grab, params))
    task.update(Observation(0.0, _home(task.cfg), np.eye(4), None, "", None))
    task.replans = task.cfg.max_replans
    task._replan(1.0, why, kind)  # type: ignore[arg-type]
    assert task.phase == "aborted" and task.outcome_kind == kind
    assert task.outcome == f"{why}, but {task.replans} re-plans are spent; holding"
