"""The README grab plan's task_controller parameters, with the kernel's voxel check off or
on: what the grab task's unit tests build their GrabTask from."""

from __future__ import annotations

from pathlib import Path

from openral_cfg.compose import compile_robot
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.kinds.task_controller import TaskControllerParams

ROBOTS = Path(__file__).resolve().parent.parent / "robots"


def task_params(check_on: bool) -> TaskControllerParams:
    options = LaunchOptions(enable_octomap=True, enable_octomap_kernel_check=check_on,
                            enable_object_detector=True, grab="mug")
    plan = compile_robot("panda_mobile", ROBOTS, options).plan
    assert plan is not None
    return plan.component("task_controller").typed(TaskControllerParams)  # type: ignore[union-attr]
