"""Each kitchen object's own box from the depth cloud (issue 17, part 3) against MuJoCo's
geometry: size within 1.5 cm per axis, and the principal axis within 15 deg for the
elongated ones (the mug's handle, the banana), after 3 s at the start pose."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import math

import mujoco
import numpy as np
import pytest
from conftest import ROBOTS, SCENES, Harness, start_harness
from test_perception import lift_plan, run, world_state

pytestmark = pytest.mark.sim

SIZE_TOL_M = 0.015
AXIS_TOL_DEG = 15.0
ELONGATED = {"mug", "banana"}  # their body x axis is the long one (handle, fruit)


@pytest.fixture(scope="module")
def seen() -> Harness:
    h = start_harness(lift_plan(), ROBOTS, SCENES)
    run(h, 3.0)
    return h


def _support(model: mujoco.MjModel, data: mujoco.MjData, g: int, u: np.ndarray) -> float:
    """max over the geom's points of p . u (its support function), exact for the
    primitives the kitchen's objects are made of."""
    c, rot, size = data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3), model.geom_size[g]
    kind = mujoco.mjtGeom(int(model.geom_type[g]))
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return float(c @ u + size[0])
    if kind in (mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_CAPSULE):
        a = rot[:, 2]
        along = abs(float(a @ u))
        side = size[0] * (math.sqrt(max(0.0, 1 - along * along))
                          if kind == mujoco.mjtGeom.mjGEOM_CYLINDER else 1.0)
        return float(c @ u + size[1] * along + side)
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return float(c @ u + np.abs(rot.T @ u) @ size[:3])
    raise AssertionError(f"geom type {kind} has no support function here")


def truth_size(model: mujoco.MjModel, data: mujoco.MjData, body: int, yaw: float
               ) -> np.ndarray:
    """(extent along the heading ``yaw``, across it, height above the body's origin) of
    every rendered geom of the body: what the depth camera can see of it."""
    along = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    across = np.array([-along[1], along[0], 0.0])
    up = np.array([0.0, 0.0, 1.0])
    # Rendered geoms, less thin protrusions (the apple's 3 mm stem): the body's top is
    # what the measured height stands for (perception/geometry.TOP_QUANTILE).
    geoms = [g for g in np.flatnonzero(model.geom_bodyid == body)
             if model.geom_group[g] <= 2 and model.geom_rgba[g][3] > 0
             and not (model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE
                      and model.geom_size[g][0] < 0.005)]

    def extent(u: np.ndarray) -> float:
        return max(_support(model, data, g, u) for g in geoms) + \
            max(_support(model, data, g, -u) for g in geoms)

    top = max(_support(model, data, g, up) for g in geoms)
    return np.array([extent(along), extent(across), top - data.xpos[body][2]])


def body_yaw(data: mujoco.MjData, body: int) -> float:
    r = data.xmat[body].reshape(3, 3)
    return math.atan2(r[1, 0], r[0, 0])


def test_every_kitchen_object_is_measured_within_1_5_cm_and_its_axis_within_15_deg(seen):
    world = seen.world
    model, data = world.model, world.data
    objects = {o.label: o for o in world_state(seen).detected_objects}
    assert set(objects) == set(world.objects), sorted(objects)
    table = []
    for label, body in world.objects.items():
        o = objects[label]
        assert o.geometry_size is not None and o.geometry_yaw is not None, label
        err_axis = None
        if label in ELONGATED:  # the long axis: the handle's, the fruit's (body x)
            err_axis = (math.degrees(o.geometry_yaw - body_yaw(data, body)) + 90.0) \
                % 180.0 - 90.0
            assert abs(err_axis) <= AXIS_TOL_DEG, (label, err_axis)
        # The truth measured along the estimate's own axes: a round object's box has no
        # preferred heading, and an octagonal bowl is wider across its corners.
        truth = truth_size(model, data, body, o.geometry_yaw)
        err = np.array(o.geometry_size) - truth
        table.append((label, np.round(truth * 100, 1), np.round(err * 100, 1),
                      None if err_axis is None else round(err_axis, 1)))
        assert np.all(np.abs(err) <= SIZE_TOL_M), (label, truth, o.geometry_size)
        # The box stands on the support (the counter top) and holds the lifted centre.
        assert o.geometry_centre is not None
        assert abs(o.geometry_centre[2] - o.geometry_size[2] / 2 - data.xpos[body][2]) < 0.01
        assert np.linalg.norm(np.array(o.geometry_centre[:2]) - data.xpos[body][:2]) < 0.05
    print(table)


def test_the_geometry_crosses_the_wire_unchanged(seen):
    """Encoded, CDR-serialised and decoded (what DDS and a bag carry): the same boxes."""
    from openral_cfg import msgs
    from openral_cfg.contracts.messages import WorldObjects
    from openral_cfg.wire.convert import TopicContext, decode, encode

    msg = WorldObjects(stamp=3.0, objects=world_state(seen).detected_objects)
    msg_type, ros = encode(msg)
    back = decode(msg_type, msgs.deserialize(msgs.serialize(ros, msg_type), msg_type),
                  TopicContext(topic="/openral/world/objects"))
    assert len(back.objects) == len(msg.objects) == 6
    for a, b in zip(msg.objects, back.objects, strict=True):
        assert b.geometry_size == pytest.approx(a.geometry_size, abs=1e-9)
        assert b.geometry_centre == pytest.approx(a.geometry_centre, abs=1e-9)
        assert b.geometry_yaw == pytest.approx(a.geometry_yaw, abs=1e-9)
        assert b.extent == pytest.approx(a.extent, abs=1e-9)  # the voxel box, unchanged
