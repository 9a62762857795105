"""The one sentence of cause behind exit 4 (issue 17), for a grab the task finished but
the referee failed, and for one the task aborted."""

from __future__ import annotations

from types import SimpleNamespace

from openral_cfg.contracts.report import GrabReport
from openral_cfg.runner.report import unmet_goal


def _report(grab: GrabReport) -> SimpleNamespace:
    # unmet_goal reads only these three parts of a RunReport
    return SimpleNamespace(kernel=SimpleNamespace(estop=SimpleNamespace(triggered=False)),
                           grab=grab, recall=None)


def test_a_finished_grab_that_slipped_names_the_referees_failure() -> None:
    slipped = "the object was not held 5 cm above rest for the last 1 s (lowest -0.9 cm)"
    grab = GrabReport(label="apple", success=False, outcome="done",
                      failures=(slipped, "a second failure"))
    assert unmet_goal(_report(grab)) == f"the grab of 'apple' failed: {slipped}"  # type: ignore[arg-type]


def test_an_aborted_grab_names_why_the_task_aborted() -> None:
    grab = GrabReport(label="bowl", success=False, outcome="no grasp plan: too wide",
                      failures=("not held 5 cm above rest",))
    assert unmet_goal(_report(grab)) == "the grab of 'bowl' failed: no grasp plan: too wide"  # type: ignore[arg-type]


def test_a_successful_grab_is_no_unmet_goal() -> None:
    grab = GrabReport(label="mug", success=True, outcome="done")
    assert unmet_goal(_report(grab)) is None  # type: ignore[arg-type]
