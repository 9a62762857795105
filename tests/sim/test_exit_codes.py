"""`openral run` exit codes (issue 17): 0 only when every goal was met, 4 when the run
completed but did not do what it was asked, with one sentence of cause on stderr, once."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from conftest import kitchen_copy
from typer.testing import CliRunner

from openral_cfg.cli import app

REPO = Path(__file__).resolve().parents[2]
ROBOTS, SCENES = REPO / "robots", REPO / "scenes"
MAP_ONLY = ("--enable-octomap", "--no-enable-octomap-kernel-check", "--enable-object-detector")
runner = CliRunner()

pytestmark = pytest.mark.sim


def _run(*flags: str) -> tuple[int, str, str]:
    result = runner.invoke(app, ["run", "--robot", "panda_mobile", "--robots-dir", str(ROBOTS),
                                 *flags], catch_exceptions=False)
    return result.exit_code, result.stdout, result.stderr


def test_a_recall_that_finds_its_object_exits_0() -> None:
    code, out, err = _run(*MAP_ONLY, "--recall", "mug", "--duration", "1")
    assert code == 0, err
    assert "recall 'mug': found" in out and "not done" not in err


def test_an_estop_exits_4_with_the_estop_in_one_sentence() -> None:
    code, _, err = _run("--enable-octomap", "--enable-object-detector", "--duration", "0.2")
    assert code == 4, err
    lines = [line for line in err.splitlines() if line.startswith("openral run: not done:")]
    assert len(lines) == 1, err
    assert re.fullmatch(
        r"openral run: not done: the kernel E-stopped the robot: E-stop at step 1 "
        # The open fingers are nearest the counter (issue 18's finger capsules); the two
        # tie to 1e-12 m, so either may be the one the kernel names.
        r"\(t=0\.000 s\): panda_(left|right)finger is \d\.\d cm from a voxel "
        r"\(cell \d+, \d+, \d+\); "
        r"the margin is 6\.3 cm \(2\.0 cm plus half a 5\.0 cm voxel's diagonal\)", lines[0])


def test_a_recall_that_finds_nothing_exits_4_and_says_why(tmp_path: Path) -> None:
    # The mug is moved behind the robot, where no camera looks: its label is a scene
    # label (so the compiler accepts it), but the detector never sees it.
    scenes = kitchen_copy(tmp_path, r'<body name="obj_mug" pos="[^"]*"',
                          '<body name="obj_mug" pos="-1.2 0 0.05"')
    code, out, err = _run(*MAP_ONLY, "--recall", "mug", "--duration", "0.6",
                          "--scenes-dir", str(scenes))
    assert code == 4, err
    lines = [line for line in err.splitlines() if line.startswith("openral run: not done:")]
    assert len(lines) == 1 and lines[0].startswith(
        "openral run: not done: recall_object('mug') found nothing"), err
    assert "recall 'mug': not found (" in out
