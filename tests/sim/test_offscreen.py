"""OffscreenRenderer against mujoco.Renderer: same images, ids and depth, per camera.

The bridge publishes what OffscreenRenderer renders, and OffscreenRenderer re-implements
on the low-level API what mujoco.Renderer does (row flip, reversed-Z linearisation,
id-colour decoding, depth rendered with the segmentation flags on). These tests are what
catches a MuJoCo release that changes any of that: they render the composed kitchen world
from each of panda_mobile's cameras with both renderers and compare.

RGB must be bit-identical: both draw the same scene with the same flags into framebuffers
of the same size and sampling, on the same GL driver, so any difference is a convention
change (flip, flags, lighting), not rasterisation noise that a tolerance should absorb.
Depth is compared within 1e-4 m, although the arithmetic is the Renderer's and exact today.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import mujoco
import numpy as np
import pytest
from conftest import ROBOTS, SCENES, Harness, start_harness

from openral_cfg.compiler.plan import RuntimePlan
from openral_cfg.components.sim_sensor_bridge import scale_intrinsics
from openral_cfg.sim.offscreen import OffscreenRenderer

CAMERAS = ("agentview_left", "agentview_right", "wrist", "front_depth")
DEPTH_ATOL_M = 1e-4
GEOM = int(mujoco.mjtObj.mjOBJ_GEOM)


@pytest.fixture(scope="module")
def kitchen(kitchen_plan: RuntimePlan) -> Iterator[Harness]:
    # The bridge's start() has sized the model's offscreen buffer and set its msaa, so both
    # renderers below get the bridge's framebuffer. A short run moves the arm off its
    # keyframe; the base is moved so the views are not the plan's start views.
    h = start_harness(kitchen_plan, ROBOTS, SCENES,
                      before_run=lambda h: h.move_base(-0.1, 0.05, 0.2))
    assert h.executor.run(0.3).ok
    yield h
    h.executor.close()


@contextlib.contextmanager
def _pair(model: mujoco.MjModel, width: int, height: int, shadows: bool,
          ) -> Iterator[tuple[mujoco.Renderer, OffscreenRenderer]]:
    ref = mujoco.Renderer(model, height=height, width=width)
    ref.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows
    new = OffscreenRenderer(model, width, height, shadows=shadows)
    try:
        yield ref, new
    finally:
        new.close()
        ref.close()


def _ref_geom_ids(ref: mujoco.Renderer) -> np.ndarray:
    ref.enable_segmentation_rendering()
    try:
        seg = ref.render()
    finally:
        ref.disable_segmentation_rendering()
    return np.where(seg[..., 1] == GEOM, seg[..., 0], -1).astype(np.int64)


def test_covers_every_camera(kitchen: Harness) -> None:
    assert {c.sensor for c in kitchen.bridge.cameras} == set(CAMERAS)


def _assert_same(ref: mujoco.Renderer, new: OffscreenRenderer, d: mujoco.MjData,
                 cam_id: int) -> None:
    ref.update_scene(d, camera=cam_id)
    rgb = new.rgb(d, cam_id)
    assert rgb.dtype == np.uint8 and rgb.shape == (new.height, new.width, 3)
    np.testing.assert_array_equal(rgb, ref.render())

    want_ids = _ref_geom_ids(ref)
    assert (want_ids >= 0).mean() > 0.3  # the view shows geometry, not just sky
    np.testing.assert_array_equal(new.geom_ids(d, cam_id), want_ids)

    ref.enable_depth_rendering()
    try:
        want_z = ref.render()
    finally:
        ref.disable_depth_rendering()
    z, ids = new.depth_and_geom_ids(d, cam_id)
    assert z.dtype == np.float32 and z.shape == (new.height, new.width)
    np.testing.assert_allclose(z, want_z, rtol=0, atol=DEPTH_ATOL_M)
    # The single depth pass's id colours are the segmentation pass's.
    np.testing.assert_array_equal(ids, want_ids)


@pytest.mark.parametrize("sensor", CAMERAS)
def test_matches_mujoco_renderer(kitchen: Harness, sensor: str) -> None:
    cam = kitchen.camera(sensor)
    k = scale_intrinsics(cam.intrinsics, kitchen.bridge.render_scale)
    with _pair(kitchen.world.model, k.width, k.height, kitchen.bridge.shadows) as (ref, new):
        _assert_same(ref, new, kitchen.world.data, kitchen.world.camera_id(cam.mjcf_camera))


# The kitchen's lights cast no shadows and the plan uses no msaa, so the shadows flag,
# multisampling and the orthographic depth branch are checked on a small world that has
# a shadow-casting light, 4x msaa and an orthographic camera.
SHADOW_WORLD = """
<mujoco>
  <visual><quality offsamples="4"/><global offwidth="96" offheight="64"/></visual>
  <worldbody>
    <light pos="0.3 0.2 2" dir="-0.1 -0.1 -1" castshadow="true"/>
    <geom type="plane" size="2 2 0.1" rgba="0.8 0.8 0.8 1"/>
    <body pos="0 0 0.3">
      <freejoint/><geom type="box" size="0.1 0.15 0.2" rgba="0.9 0.2 0.1 1"/>
    </body>
    <geom type="sphere" size="0.08" pos="0.3 -0.2 0.08" rgba="0.1 0.3 0.9 1"/>
    <camera name="persp" pos="1.2 -0.9 0.9" xyaxes="0.6 0.8 0 -0.3 0.2 0.93" fovy="50"/>
    <camera name="ortho" pos="1.2 -0.9 0.9" xyaxes="0.6 0.8 0 -0.3 0.2 0.93" fovy="1.5"
            projection="orthographic"/>
  </worldbody>
</mujoco>
"""


@pytest.mark.parametrize("shadows", [False, True])
@pytest.mark.parametrize("camera", ["persp", "ortho"])
def test_matches_with_shadows_msaa_ortho(shadows: bool, camera: str) -> None:
    model = mujoco.MjModel.from_xml_string(SHADOW_WORLD)
    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    with _pair(model, 96, 64, shadows) as (ref, new):
        _assert_same(ref, new, d, cam_id)
        with _pair(model, 96, 64, not shadows) as (_, other):
            # The flag is live in this world (else the case above proves nothing).
            assert not np.array_equal(new.rgb(d, cam_id), other.rgb(d, cam_id))


def test_close_is_idempotent_and_final(kitchen: Harness) -> None:
    r = OffscreenRenderer(kitchen.world.model, 32, 24)
    r.close()
    r.close()
    with pytest.raises(RuntimeError):
        r.rgb(kitchen.world.data, 0)


def test_rejects_image_larger_than_buffer(kitchen: Harness) -> None:
    vis = kitchen.world.model.vis.global_
    with pytest.raises(ValueError, match="framebuffer"):
        OffscreenRenderer(kitchen.world.model, vis.offwidth + 1, 8)
