"""`openral bench grab --placements 1 --seed 0 --objects mug`, end to end (issue 17): the
placement the sampler keeps first is the one the run is made at (in a scene copy with the
mug moved there), MuJoCo judges it, and the summary counts it."""

from __future__ import annotations

import json
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import zlib
from pathlib import Path

import pytest
from typer.testing import CliRunner

from openral_cfg.bench import placements as pl
from openral_cfg.cli import app
from openral_cfg.compose import compile_robot
from openral_cfg.contracts.options import LaunchOptions

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.sim


def test_one_placement_of_the_mug_is_grabbed_where_the_sampler_put_it() -> None:
    result = CliRunner().invoke(app, [
        "bench", "grab", "--robots-dir", str(ROOT / "robots"), "--scenes-dir",
        str(ROOT / "scenes"), "--objects", "mug", "--placements", "1", "--seed", "0",
        "--json"])
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)  # the progress lines go to stderr
    assert "mug placement 0 on counter_back_top: lifted" in result.stderr
    mug = out["objects"]["mug"]
    assert (mug["runs"], mug["estops"], mug["forbidden_contacts"]) == (1, 0, 0)
    (run,) = mug["runs_detail"]
    # The same placement as the sampler's own first, for this seed and label.
    options = LaunchOptions(enable_octomap=True, enable_object_detector=True, grab="mug")
    plan = compile_robot("panda_mobile", ROOT / "robots", options,
                         scenes_dir=ROOT / "scenes").plan
    assert plan is not None
    checker = pl.Checker(pl.load_layout(ROOT / "scenes" / "kitchen.yaml"),
                         pl.ReachModel.from_plan(plan, ROOT / "robots", ROOT / "scenes"))
    first = pl.sample(checker, "mug", 1, [0, zlib.crc32(b"mug")]).kept[0]
    assert {k: run[k] for k in ("support", "x", "y", "yaw_deg")} == {
        k: pl.json_of(first)[k] for k in ("support", "x", "y", "yaw_deg")}
    assert run["success"] and run["cause_kind"] is None and run["exit_code"] == 0, run
    assert mug["successes"] == 1 and mug["causes"] == {}
    assert mug["time_to_grasp_s_median"] == run["time_to_grasp_s"] > 0
