"""The kernel posture decision and its baseline check (DESIGN §3, ADR-0052 decision 4)."""

from __future__ import annotations

import itertools
import re
import subprocess
import sys
from pathlib import Path

import pytest
from robot_fixtures import fixture_robot

from openral_cfg.compiler.compile import compile_plan
from openral_cfg.contracts.options import LaunchOptions, Override
from openral_cfg.description.models import SafetySpec
from openral_cfg.safety.params import BASELINE_CHECKS, KernelPosture
from openral_cfg.safety.posture import baseline_violations, decide_posture, is_baseline

SAFETY = SafetySpec()



def test_kernel_check_off_is_exactly_the_no_octomap_posture() -> None:
    """The decision's safety test: --no-enable-octomap-kernel-check never makes the kernel
    less conservative than --no-enable-octomap. Exact equality, for every input."""
    for has_capsules in (True, False):
        off = decide_posture(True, False, has_capsules, SAFETY)
        no_octomap = decide_posture(False, True, has_capsules, SAFETY)
        assert off.world_voxel_enabled is False
        assert off == no_octomap
        assert off.checks == BASELINE_CHECKS


@pytest.mark.parametrize("name", ["twocam", "bare_arm", "hw_rover"])
def test_kernel_check_off_compiles_the_identical_kernel_node(name: str) -> None:
    """Same for the whole compiled safety_kernel node: params, topics, everything."""
    description, mjcf = fixture_robot(name)
    scene = "kitchen" if description.sim else None
    path = f"{name}/robot.yaml"
    off = compile_plan(
        description,
        mjcf,
        LaunchOptions(enable_octomap=True, enable_octomap_kernel_check=False, scene=scene),
        path,
    ).plan
    baseline = compile_plan(description, mjcf, LaunchOptions(scene=scene), path).plan
    assert off is not None and baseline is not None
    assert off.kernel == baseline.kernel
    assert off.kernel.world_voxel_enabled is False
    assert off.component("safety_kernel") == baseline.component("safety_kernel")


def test_default_kernel_check_keeps_the_voxel_check() -> None:
    assert LaunchOptions().enable_octomap_kernel_check is True
    posture = decide_posture(True, LaunchOptions().enable_octomap_kernel_check, True, SAFETY)
    assert posture.world_voxel_enabled is True
    assert posture.checks == (*BASELINE_CHECKS, "world_voxel")


@pytest.mark.parametrize("octomap,check,capsules", list(itertools.product((False, True), repeat=3)))
def test_world_voxel_iff_all_three(octomap: bool, check: bool, capsules: bool) -> None:
    posture = decide_posture(octomap, check, capsules, SAFETY)
    assert set(BASELINE_CHECKS) <= set(posture.checks)
    assert posture.world_voxel_enabled == (octomap and check and capsules)
    assert ("world_voxel" in posture.checks) == posture.world_voxel_enabled
    assert baseline_violations(posture, SAFETY) == []
    assert is_baseline(posture) == (not posture.world_voxel_enabled)


def test_knobs_come_from_the_safety_block() -> None:
    safety = SafetySpec(
        max_joint_speed_factor=0.3,
        world_voxel_margin_m=0.05,
        world_voxel_max_cells=1000,
        world_voxel_deadline_s=0.5,
    )
    posture = decide_posture(True, True, True, safety)
    assert posture.max_joint_speed_factor == 0.3
    assert posture.world_voxel_margin_m == 0.05
    assert posture.world_voxel_max_cells == 1000
    assert posture.world_voxel_deadline_s == 0.5


def _posture(**update: object) -> KernelPosture:
    # model_construct: the runtime may be handed any plan file, valid-looking or not.
    return KernelPosture.model_construct(
        **{**decide_posture(True, True, True, SAFETY).model_dump(), **update}
    )


@pytest.mark.parametrize(
    "update,needle",
    [
        ({"checks": ("self_collision", "world_voxel")}, "envelope"),
        ({"checks": ("envelope", "world_voxel")}, "self_collision"),
        ({"checks": ("envelope", "self_collision")}, "disagrees"),
        ({"max_joint_speed_factor": 0.9}, "max_joint_speed_factor"),
        ({"world_voxel_margin_m": 0.0}, "world_voxel_margin_m"),
        ({"world_voxel_deadline_s": 2.0}, "world_voxel_deadline_s"),
        ({"world_voxel_max_cells": 0}, "world_voxel_max_cells"),
        ({"world_voxel_margin_m": float("nan")}, "world_voxel_margin_m"),
        ({"max_joint_speed_factor": float("nan")}, "max_joint_speed_factor"),
    ],
)
def test_baseline_violations_catch_every_weakening(update: dict[str, object], needle: str) -> None:
    problems = baseline_violations(_posture(**update), SAFETY)
    assert any(needle in p for p in problems), problems


def test_tightening_is_not_a_violation() -> None:
    tighter = _posture(
        max_joint_speed_factor=0.1,
        world_voxel_margin_m=0.1,
        world_voxel_deadline_s=0.2,
        world_voxel_max_cells=10,
    )
    assert baseline_violations(tighter, SAFETY) == []


@pytest.mark.parametrize(
    "param,value,accepted",
    [
        ("max_joint_speed_factor", "0.25", True),
        ("max_joint_speed_factor", "0.75", False),
        ("world_voxel_margin_m", "0.05", True),
        ("world_voxel_margin_m", "0.0", False),
        ("world_voxel_deadline_s", "0.5", True),
        ("world_voxel_deadline_s", "2", False),
        ("world_voxel_max_cells", "1000000", True),
    ],
)
def test_kernel_overrides_may_only_tighten(param: str, value: str, accepted: bool) -> None:
    description, mjcf = fixture_robot("twocam")
    options = LaunchOptions(
        enable_octomap=True,
        overrides=(Override(component="safety_kernel", param=param, value=value),),
    )
    result = compile_plan(description, mjcf, options, "twocam/robot.yaml")
    if accepted:
        assert result.plan is not None
        assert getattr(result.plan.kernel, param) == pytest.approx(float(value))
    else:
        assert result.plan is None
        assert [d.code for d in result.diagnostics] == ["OR404"]
        assert "weaker than the baseline" in result.diagnostics[0].message


@pytest.mark.parametrize("param", ["checks", "world_voxel_enabled", "posture", "voxels_topic"])
def test_no_override_reaches_the_checks(param: str) -> None:
    description, mjcf = fixture_robot("twocam")
    options = LaunchOptions(
        enable_octomap=True,
        overrides=(Override(component="safety_kernel", param=param, value='["envelope"]'),),
    )
    result = compile_plan(description, mjcf, options, "twocam/robot.yaml")
    assert result.plan is None
    assert [d.code for d in result.diagnostics] == ["OR407"]


def test_posture_module_imports_without_mujoco() -> None:
    """The runtime re-checks the posture before starting the kernel; that check must not
    drag in MuJoCo (or the rest of the compiler)."""
    code = (
        "import sys; import openral_cfg.safety.posture as p; "
        "assert 'mujoco' not in sys.modules, 'mujoco imported'; "
        "assert 'openral_cfg.compiler.compile' not in sys.modules; print(p.baseline_violations)"
    )
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)


def test_hazard_log_names_existing_tests() -> None:
    """docs/safety/hazard-log.md cites these tests as the safety argument; each must exist."""
    root = Path(__file__).resolve().parents[2]
    log = (root / "docs" / "safety" / "hazard-log.md").read_text(encoding="utf-8")
    cited = re.findall(r"(tests/unit/\w+\.py)::(\w+)", log)
    assert len(cited) >= 10
    for file, name in cited:
        assert f"def {name}(" in (root / file).read_text(encoding="utf-8"), (file, name)
