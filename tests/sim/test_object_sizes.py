"""Object geometry from depth (issue 17 part 3) against MuJoCo's geoms, and tracks that
stay true under false detections (part 4).

Plan: panda_mobile, kitchen, --enable-octomap --no-enable-octomap-kernel-check
--enable-object-detector, run in-process for 3 s from the start pose, arm at home. The
truth is each object's tight box from its geoms' types and sizes (object_truth.py);
the estimate is world_state's reported extent (along its axis, across, height) and yaw.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import Harness, start_harness
from object_truth import axis_error_deg, object_box
from test_perception import ROBOTS, SCENES, lift_plan, run, with_params, world_state

from openral_cfg.contracts.messages import DetectedObject

pytestmark = pytest.mark.sim

SIZE_TOL_M = 0.015
AXIS_TOL_DEG = 15.0
ELONGATED = {"mug", "banana", "bottle_lying"}
LYING_YAW = math.radians(60.0)


def errors(h: Harness, obj: DetectedObject, yaw: float | None = None
           ) -> tuple[np.ndarray, float, np.ndarray]:
    """(length, width, height) errors in metres, the axis error in degrees, the truth."""
    w = h.world
    truth, truth_yaw = object_box(w.model, w.data, w.objects[obj.label], yaw)
    if truth[1] > truth[0]:  # the estimate's first side is its longer one
        truth, truth_yaw = truth[[1, 0, 2]], truth_yaw + math.pi / 2
    return np.array(obj.extent) - truth, axis_error_deg(obj.yaw, truth_yaw), truth


def table(h: Harness, yaws: dict[str, float] | None = None) -> dict[str, tuple]:
    out = {}
    for o in world_state(h).detected_objects:
        out[o.label] = (*errors(h, o, (yaws or {}).get(o.label)), o)
    return out


@pytest.fixture(scope="module")
def kitchen() -> Harness:
    h = start_harness(lift_plan(), ROBOTS, SCENES)
    run(h, 3.0)
    return h


def test_every_kitchen_object_is_sized_within_1_5_cm(kitchen: Harness) -> None:
    rows = table(kitchen)
    assert sorted(rows) == ["apple", "banana", "bottle", "bowl", "can", "mug"]
    for label, (err, _axis, truth, obj) in rows.items():
        assert np.all(np.abs(err) <= SIZE_TOL_M), (label, obj.extent, truth)
        assert obj.frame_id == "map"


def test_the_elongated_objects_axis_is_within_15_degrees(kitchen: Harness) -> None:
    rows = table(kitchen)
    for label in ("mug", "banana"):
        _err, axis, _truth, obj = rows[label]
        assert axis <= AXIS_TOL_DEG, (label, math.degrees(obj.yaw))


def lying_bottle_scenes(tmp: Path) -> Path:
    """A copy of the kitchen with the bottle lying on the counter where it stands in the
    kitchen (in view of both cameras past the arm), its axis at 60 deg."""
    out = tmp / "scenes"
    shutil.copytree(SCENES, out)
    xml = out / "kitchen.xml"
    half = LYING_YAW / 2
    c45 = math.cos(math.pi / 4)
    # Rz(yaw) * Ry(90 deg): the body's z axis (the bottle's) turned horizontal, at yaw.
    quat = (math.cos(half) * c45, -math.sin(half) * c45, math.cos(half) * c45,
            math.sin(half) * c45)
    text, n = re.subn(r'<body name="obj_bottle" pos="[^"]*" quat="[^"]*">',
                      f'<body name="obj_bottle" pos="1.76 -0.01 0.9305" '
                      f'quat="{" ".join(f"{q:.6f}" for q in quat)}">', xml.read_text())
    assert n == 1
    xml.write_text(text)
    return out


def test_a_lying_bottle_is_sized_and_its_axis_found(tmp_path: Path) -> None:
    h = start_harness(lift_plan(), ROBOTS, lying_bottle_scenes(tmp_path))
    run(h, 3.0)
    rows = table(h, {"bottle": LYING_YAW})
    err, axis, truth, obj = rows["bottle"]
    assert truth[0] == pytest.approx(0.161, abs=2e-3)  # it really lies along 60 deg
    assert np.all(np.abs(err) <= SIZE_TOL_M), (obj.extent, truth)
    assert axis <= AXIS_TOL_DEG, math.degrees(obj.yaw)


def test_false_detections_never_become_reported_objects() -> None:
    """One false box per image on average (random place, size and label): a box seen
    once is never reported, and no label is reported twice or away from its object."""
    plan = with_params(lift_plan(), "object_detector", false_positive_rate=1.0)
    h = start_harness(plan, ROBOTS, SCENES)
    topic = world_state(h).params.objects_topic
    sub = h.subs[topic]
    sub.drain()
    run(h, 3.0)
    truth = h.world.ground_truth()
    messages = sub.drain()
    assert len(messages) >= 10
    for msg in messages:
        labels = [o.label for o in msg.objects]
        assert len(labels) == len(set(labels)), labels
        for o in msg.objects:
            assert o.observations >= world_state(h).params.min_observations
            assert np.linalg.norm(np.array(o.xyz) - truth[o.label]) <= 0.05, o
    assert sorted(o.label for o in messages[-1].objects) == sorted(truth)
