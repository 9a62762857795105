"""Plan snapshots: every shipped robot x the 8 combinations of the three perception flags,
plus panda_mobile's `--grab mug` plans with the kernel check on (the grasp exclusion) and
off (the README's grab).

A compiled plan is stored as its canonical JSON; a rejected combination as a small JSON
with its error codes. A change to the compiler then shows up as a reviewable diff.

Regenerate (after checking the change is intended):

    OPENRAL_UPDATE_SNAPSHOTS=1 pytest tests/unit/test_plan_snapshots.py
"""

from __future__ import annotations

import itertools
import json
import os
from pathlib import Path

import pytest

from openral_cfg.compiler.compile import CompileResult, compile_plan
from openral_cfg.compiler.plan import canonical_json, plan_to_json
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.lint.pipeline import lint_file

ROOT = Path(__file__).resolve().parents[2]
ROBOTS_DIR = ROOT / "robots"
SNAPSHOTS = ROOT / "tests" / "snapshots" / "plans"
UPDATE = os.environ.get("OPENRAL_UPDATE_SNAPSHOTS") == "1"

ROBOTS = sorted(p.parent.name for p in ROBOTS_DIR.glob("*/robot.yaml"))
# (octomap, kernel_check, detector). kernel_check=True is the default, not typed, which
# is what a user gets without the flag.
COMBOS = list(itertools.product((False, True), repeat=3))


def combo_name(octomap: bool, check: bool, detector: bool) -> str:
    def part(name: str, on: bool) -> str:
        return f"{name}-{'on' if on else 'off'}"

    return "__".join(
        (part("octomap", octomap), part("kernel-check", check), part("detector", detector))
    )


# (robot, combo) of the `--grab mug` snapshots.
GRAB_CASES = [("panda_mobile", (True, True, True)), ("panda_mobile", (True, False, True))]


def snapshot_path(robot: str, combo: tuple[bool, bool, bool], grab: str | None = None) -> Path:
    return SNAPSHOTS / f"{robot}__{combo_name(*combo)}{f'__grab-{grab}' if grab else ''}.json"


def compile_robot(robot: str, combo: tuple[bool, bool, bool],
                  grab: str | None = None) -> CompileResult:
    linted = lint_file(ROBOTS_DIR / robot / "robot.yaml", ROBOTS_DIR)
    assert linted.description is not None
    assert not [d for d in linted.diagnostics if d.is_error], linted.diagnostics
    octomap, check, detector = combo
    options = LaunchOptions(
        enable_octomap=octomap,
        enable_octomap_kernel_check=check,
        enable_object_detector=detector,
        scene="kitchen" if linted.description.sim else None,
        grab=grab,
    )
    return compile_plan(linted.description, linted.mjcf, options, f"{robot}/robot.yaml",
                        description_hash=linted.digest)


def snapshot_text(robot: str, combo: tuple[bool, bool, bool], grab: str | None = None) -> str:
    result = compile_robot(robot, combo, grab)
    if result.plan is not None:
        return plan_to_json(result.plan)
    octomap, check, detector = combo
    return canonical_json(
        {
            "robot": robot,
            "flags": {
                "enable_octomap": octomap,
                "enable_octomap_kernel_check": check,
                "enable_object_detector": detector,
            },
            "rejected": sorted({d.code for d in result.diagnostics if d.is_error}),
        }
    )


def test_shipped_robots_exist() -> None:
    assert {"panda_mobile", "franka_panda"} <= set(ROBOTS)


CASES = [(r, c, None) for r in ROBOTS for c in COMBOS] + [(r, c, "mug") for r, c in GRAB_CASES]


@pytest.mark.parametrize(("robot", "combo", "grab"), CASES,
                         ids=[f"{r}-{combo_name(*c)}{'-grab' if g else ''}" for r, c, g in CASES])
def test_plan_matches_snapshot(robot: str, combo: tuple[bool, bool, bool],
                               grab: str | None) -> None:
    path = snapshot_path(robot, combo, grab)
    text = snapshot_text(robot, combo, grab)
    if UPDATE:
        SNAPSHOTS.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    assert path.exists(), f"missing {path.name}; run OPENRAL_UPDATE_SNAPSHOTS=1 pytest {__file__}"
    assert path.read_text(encoding="utf-8") == text, (
        f"{path.name} differs from the compiled plan; review, then regenerate with "
        "OPENRAL_UPDATE_SNAPSHOTS=1 pytest tests/unit/test_plan_snapshots.py"
    )


def test_no_stale_snapshots() -> None:
    expected = {snapshot_path(r, c, g).name for r, c, g in CASES}
    found = {p.name for p in SNAPSHOTS.glob("*.json")}
    assert found == expected


def test_panda_mobile_object_lift_decision() -> None:
    """The done-when check: detector + octomap with the kernel check off."""
    result = compile_robot("panda_mobile", (True, False, True))
    plan = result.plan
    assert plan is not None
    assert plan.detection_camera is not None
    assert plan.detection_camera.sensor_id == "agentview_left"
    assert plan.detection_camera.image_topic == "/openral/cameras/agentview_left/image"
    children = {t.child for t in plan.tf_broadcasts}
    assert {"agentview_left_optical_frame", "agentview_right_optical_frame"} <= children
    assert "panda_hand" not in children
    baseline = compile_robot("panda_mobile", (False, True, False)).plan
    assert baseline is not None
    assert plan.kernel == baseline.kernel
    assert plan.kernel.world_voxel_enabled is False
    with_check = compile_robot("panda_mobile", (True, True, False)).plan
    assert with_check is not None and with_check.kernel.world_voxel_enabled is True


def test_rejected_snapshots_name_their_codes() -> None:
    for path in sorted(SNAPSHOTS.glob("*.json")):
        data = json.loads(path.read_text(encoding="utf-8"))
        if "rejected" in data:
            assert data["rejected"] and all(c.startswith("OR4") for c in data["rejected"])
