"""`openral plan`: the predicted step-1 E-stop (OR455), --start/--grab, and --strict."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from openral_cfg.cli import app

ROOT = Path(__file__).resolve().parents[2]
CHECK_ON = ["--robot", "panda_mobile", "--robots-dir", str(ROOT / "robots"),
            "--scenes-dir", str(ROOT / "scenes"), "--enable-octomap", "--enable-object-detector"]
runner = CliRunner()


def plan(*args: str) -> tuple[int, str, str]:
    result = runner.invoke(app, ["plan", *CHECK_ON, *args])
    return result.exit_code, result.stdout, result.stderr


def warnings_section(summary: str) -> list[str]:
    lines = summary.splitlines()
    start = lines.index("warnings:") + 1
    return [ln.strip() for ln in lines[start:lines.index("", start)]]


def test_check_on_at_the_default_start_warns_in_the_summary_and_on_stderr() -> None:
    code, out, err = plan()
    assert code == 0
    (shown,) = warnings_section(out)
    # The open fingers hang symmetrically over the counter (equal to ~1e-12 m): a tie to
    # the micrometre goes by link name, so the left finger is named first on any machine.
    assert shown.startswith(
        "OR455 at the kitchen scene's default start pose (x 1.08 m, y 0.00 m, yaw 0 deg) in "
        "its home configuration, panda_leftfinger is 1.0 cm from counter_back_top (also "
        "panda_rightfinger 1.0 cm, panda_link7 3.0 cm, panda_hand 5.9 cm); the kernel's "
        "voxel check stops within 6.3 cm (margin 2.0 cm + half a 5.0 cm voxel's "
        "diagonal)"), shown
    assert "panda_mobile/robot.yaml: OR455 warning:" in err
    assert "hint: start where the arm is clear: `--start clear`; or keep the map without " \
           "the kernel's voxel check: `--enable-octomap --no-enable-octomap-kernel-check`" in err


def test_the_warning_travels_in_the_plan() -> None:
    code, out, _ = plan("--format", "json")
    assert code == 0
    found = [d for d in json.loads(out)["diagnostics"] if d["code"] == "OR455"]
    assert len(found) == 1 and found[0]["severity"] == "warning"


@pytest.mark.parametrize("extra", [["--start", "clear"], ["--no-enable-octomap-kernel-check"],
                                   ["--start", "clear", "--grab", "mug"]])
def test_no_warning_from_the_clear_start_or_with_the_check_off(extra: list[str]) -> None:
    code, out, err = plan(*extra)
    assert code == 0, err
    assert warnings_section(out) == ["none"] and "OR455" not in err


def test_a_tighter_margin_is_read_from_the_plan() -> None:
    """--set raises the margin to 0.2 m: at `clear` the arm is inside it now (reach =
    0.2 + 0.0433 m), and the message quotes the plan's own numbers."""
    code, out, err = plan("--start", "clear", "--set", "safety_kernel.world_voxel_margin_m=0.2")
    assert code == 0
    (shown,) = warnings_section(out)
    assert "start pose 'clear' (x 0.80 m" in shown
    assert ("panda_link7 is 14.2 cm from counter_back_top (also panda_hand 17.4 cm, "
            "panda_leftfinger 17.9 cm, panda_rightfinger 17.9 cm, panda_link6 23.8 cm)"
            in shown)
    assert "stops within 24.3 cm (margin 20.0 cm + half a 5.0 cm voxel's diagonal)" in shown
    # No start pose of the scene is clear of that: the hint offers only the flags.
    assert "hint: keep the map without the kernel's voxel check: `--enable-octomap " \
           "--no-enable-octomap-kernel-check`" in err and "--start" not in err.split("hint:")[1]


def test_strict_makes_the_warning_an_error_and_writes_nothing(tmp_path: Path) -> None:
    target = tmp_path / "plan.json"
    code, out, err = plan("--strict", "--format", "json", "-o", str(target))
    assert code == 1 and out == "" and not target.exists()
    assert "OR318 error: warning OR455 is an error under --strict" in err
    code, _, err = plan("--strict", "--start", "clear", "-o", str(target))
    assert code == 0 and target.exists(), err


@pytest.mark.parametrize("flag", ["--grab", "--start"])
def test_plan_takes_grab_and_start_names_like_run(flag: str) -> None:
    code, _, err = plan(flag, "mug;rm")
    assert code == 2 and "is not a name" in err


def test_plan_start_unknown_is_OR452() -> None:
    code, _, err = plan("--start", "sofa")
    assert code == 1 and "OR452 error: scene kitchen has no start pose 'sofa'" in err


def test_grab_label_no_detector_class_matches_is_OR454_with_the_labels() -> None:
    code, out, err = plan("--grab", "spoon", "--start", "clear")
    assert code == 1 and out == ""
    assert ("panda_mobile/robot.yaml: OR454 error: --grab spoon: no object of scene "
            "kitchen is labelled like 'spoon', so the detector can never report it") in err
    assert "labels the detector knows in kitchen: apple, banana, bottle, bowl, can, mug" in err


def test_a_label_matching_part_of_a_class_is_accepted() -> None:
    """recall_object's rule: "ban" is inside "banana" (and case does not matter)."""
    code, _, err = plan("--grab", "BAN", "--start", "clear")
    assert code == 0, err
