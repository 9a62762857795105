"""The grab's search (issue 17, part 1): the label not in the world state after
look_after_s, the task moves the arm clear of the detection camera's view and looks again,
then slides the base sideways and looks from there. Scene copies move the mug
(kitchen_copy); the sim is MuJoCo, success MuJoCo's."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import kitchen_copy
from typer.testing import CliRunner

from openral_cfg.cli import app

ROOT = Path(__file__).resolve().parents[2]
ROBOTS = ROOT / "robots"
README_FLAGS = ["--enable-octomap", "--no-enable-octomap-kernel-check",
                "--enable-object-detector"]
MUG = r'<body name="obj_mug" pos="1.63 0.3 0.9005"'
runner = CliRunner()

pytestmark = pytest.mark.sim


def _run(scenes: Path, *flags: str) -> tuple[int, dict[str, Any], str]:
    result = runner.invoke(app, ["run", "--robot", "panda_mobile", "--robots-dir", str(ROBOTS),
                                 "--scenes-dir", str(scenes), *README_FLAGS, "--grab", "mug",
                                 *flags, "--format", "json"], catch_exceptions=False)
    return result.exit_code, json.loads(result.stdout), result.stderr


def test_a_mug_the_home_pose_hides_is_found_from_the_arm_view_and_lifted(tmp_path: Path) -> None:
    """The mug at (1.55, -0.15) on the back counter, which the arm's home pose hides from
    the detection camera: with the search off it is not found in 12 s; with it, the arm
    goes to the look posture at 2 s, the mug is in the world state within 2 s more, at
    its true place, and it is lifted (its measured box puts the fingers either side of
    it; the voxel box alone was 2 cm off across them)."""
    scenes = kitchen_copy(tmp_path, MUG, '<body name="obj_mug" pos="1.55 -0.15 0.9005"')
    code, report, _ = _run(scenes)
    g = report["grab"]
    assert code == 0, g["failures"]
    phases = [p["phase"] for p in g["phases"]]
    assert phases[:3] == ["recall", "search", "plan"], phases
    search = next(p for p in g["phases"] if p["phase"] == "search")
    assert search["start_s"] == pytest.approx(2.0, abs=0.1)  # look_after_s
    assert search["end_s"] < 4.0
    (view,) = g["views"]
    assert view["arm"] == "look" and view["seen"] and view["base_xy_yaw"][:2] == \
        pytest.approx([1.08, 0.0], abs=0.01)
    assert re.fullmatch(r"the hand at \(-?\d\.\d\d, -?\d\.\d\d, \d\.\d\d\) m, \d % of "
                        r"the views hidden", view["detail"]), view["detail"]
    found = next(p for p in g["phases"] if p["phase"] == "plan")["detail"]
    xyz = np.array([float(v) for v in found.split("(")[1].split(")")[0].split(",")])
    assert np.linalg.norm(xyz[:2] - [1.55, -0.15]) < 0.04, found
    assert g["success"] and g["min_height_last_1s_m"] - g["rest_height_m"] >= 0.05
    assert not report["kernel"]["estop"]["triggered"]
    assert all(c["allowed"] for c in g["contacts"]), g["contacts"]

    code, report, _ = _run(scenes, "--duration", "13", "--set", "task_controller.search=false")
    assert code == 4
    g = report["grab"]
    assert [p["phase"] for p in g["phases"]] == ["recall", "aborted"]
    assert "found nothing within 12.0 s" in g["outcome"] and g["views"] == []
    assert g["cause_kind"] == "not_found"


def test_a_mug_the_carry_posture_hides_too_is_found_from_the_look_posture(
        tmp_path: Path) -> None:
    """The mug deep on the back counter's right, (1.89, -0.26): 145 of its pixels show
    from home and 128 from the carry posture, short of the detector's 150, so the old
    search view never found it. The look posture (the least hidden of the cameras'
    views) shows it: it is in the world state within 2 s of the view, near its place."""
    scenes = kitchen_copy(tmp_path, MUG, '<body name="obj_mug" pos="1.89 -0.26 0.9005"')
    _, report, _ = _run(scenes, "--duration", "6")
    g = report["grab"]
    phases = [p["phase"] for p in g["phases"]]
    assert phases[:3] == ["recall", "search", "plan"], (phases, g["outcome"])
    search = next(p for p in g["phases"] if p["phase"] == "search")
    assert search["end_s"] < search["start_s"] + 2.5
    assert g["views"][0]["arm"] == "look" and g["views"][0]["seen"]
    found = next(p for p in g["phases"] if p["phase"] == "plan")["detail"]
    xyz = np.array([float(v) for v in found.split("(")[1].split(")")[0].split(",")])
    assert np.linalg.norm(xyz[:2] - [1.89, -0.26]) < 0.06, found
    assert all(c["allowed"] for c in g["contacts"]), g["contacts"]


def test_a_mug_no_view_shows_is_not_found_after_four_views_exit_4(tmp_path: Path) -> None:
    """The mug on the side counter (+y wall), which no view of the search shows (the
    look where the base stands, then the base 0.7 m to the left, 0.7 and 1.4 m to the
    right, all facing the back counter): the run says so in one sentence, exit 4.
    Turning the base is not built: a turn sweeps space behind the base no sensor has
    seen."""
    scenes = kitchen_copy(tmp_path, MUG, '<body name="obj_mug" pos="0.5 1.6 0.9005"')
    code, report, err = _run(scenes)
    assert code == 4
    g = report["grab"]
    assert [p["phase"] for p in g["phases"]] == ["recall", "search", "aborted"]
    assert g["outcome"].startswith(
        "not found after 4 views: the label 'mug' was never detected"), g["outcome"]
    assert err.count("not found after 4 views") == 1, err
    assert g["cause_kind"] == "not_found"
    assert [v["detail"] for v in g["views"][1:]] == [
        "the base 0.70 m to the left", "the base 0.70 m to the right",
        "the base 1.40 m to the right"]
    assert [v["base_xy_yaw"][1] for v in g["views"]] == pytest.approx(
        [0.0, 0.7, -0.7, -1.4], abs=0.02)
    assert not any(v["seen"] for v in g["views"])
    assert g["contacts"] == [] and not report["kernel"]["estop"]["triggered"]


def test_a_mug_at_the_far_end_of_the_back_counter_is_found_by_sliding_and_lifted(
        tmp_path: Path) -> None:
    """The mug past the sink, on the back counter's right end (1.61, -1.375): no view
    from the start shows it. The search looks where the base stands, slides 0.7 m left,
    back, and 0.7 m right, where the mug is seen; it is in the world state near its true
    place, and lifted."""
    scenes = kitchen_copy(tmp_path, MUG, '<body name="obj_mug" pos="1.61 -1.375 0.9005"')
    code, report, _ = _run(scenes)
    g = report["grab"]
    assert code == 0 and g["success"], g["failures"]
    assert [v["detail"] for v in g["views"][1:]] == ["the base 0.70 m to the left",
                                                     "the base 0.70 m to the right"]
    assert [v["seen"] for v in g["views"]] == [False, False, True]
    assert g["views"][2]["base_xy_yaw"] == pytest.approx([0.98, -0.7, 0.0], abs=0.02)
    found = next(p for p in g["phases"] if p["phase"] == "plan")["detail"]
    xyz = np.array([float(v) for v in found.split("(")[1].split(")")[0].split(",")])
    assert np.linalg.norm(xyz[:2] - [1.61, -1.375]) < 0.04, found
    assert g["min_height_last_1s_m"] - g["rest_height_m"] >= 0.05
    assert all(c["allowed"] for c in g["contacts"]) and not report["kernel"]["estop"]["triggered"]


SEEN = ["--set", "task_controller.seen_map=true"]


def test_on_the_map_of_seen_space_the_base_moves_only_over_seen_or_declared_floor(
        tmp_path: Path) -> None:
    """The README mug with the base planned on the projected map (issue 17, part 2):
    strictly (nothing declared) every standoff's footprint covers floor the forward
    camera never saw, beside or behind the base: no base pose, nothing moves but the
    arm, which takes one more look (the look posture, before the second plan: the same).
    With the floor within 30 cm of the start footprint declared clear (true at the
    kitchen's default start: the island is 42 cm behind it) the base backs out and slides
    to the standoff it always took, and the mug is lifted."""
    code, report, _ = _run(ROOT / "scenes", "--duration", "8", *SEEN)
    g = report["grab"]
    assert code == 4 and g["cause_kind"] == "no_base_pose", g["outcome"]
    assert [p["phase"] for p in g["phases"]] == ["recall", "plan", "search", "plan",
                                                 "aborted"]
    assert g["views"][0]["detail"].startswith("to plan again, the hand at")
    assert g["contacts"] == [] and not report["kernel"]["estop"]["triggered"]
    code, report, _ = _run(ROOT / "scenes", *SEEN, "--set", "task_controller.start_clear_m=0.3")
    g = report["grab"]
    assert code == 0 and g["success"], g["failures"]
    carry = next(p for p in g["phases"] if p["phase"] == "carry")
    assert "base pose (0.99, 0.30, 0 deg)" in carry["detail"], carry["detail"]
    assert all(c["allowed"] for c in g["contacts"]) and not report["kernel"]["estop"]["triggered"]


@pytest.mark.xfail(strict=True, reason=(
    "not built: a search view that turns the base (the search slides it sideways only, "
    "facing the back counter). On the map of seen space no "
    "turn is reachable from the kitchen's starts: the depth camera looks only ahead "
    "(floor from 0.27 m, +-37 deg), so the floor beside and behind the base is unknown; "
    "the grown footprint (0.75 x 1.06 m) needs 1.28 m at 45 deg, the back counter and the "
    "island are 1.05 m apart, and where there is room (y > 0.4) was never seen"))
@pytest.mark.parametrize("where", ["0.5 1.6", "-0.2 -0.8"], ids=["side_counter", "island"])
def test_a_mug_on_the_side_counter_or_the_island_is_found_and_lifted(tmp_path: Path,
                                                                     where: str) -> None:
    scenes = kitchen_copy(tmp_path, MUG, f'<body name="obj_mug" pos="{where} 0.9005"')
    code, report, _ = _run(scenes, *SEEN, "--set", "task_controller.start_clear_m=0.3")
    g = report["grab"]
    assert code == 0 and g["success"], g["outcome"]
    assert all(c["allowed"] for c in g["contacts"]) and not report["kernel"]["estop"]["triggered"]
