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

from collections.abc import Iterator

import mujoco
import numpy as np
import pytest
from conftest import ROBOTS, SCENES, Harness, start_harness

from openral_cfg.compiler.plan import RuntimePlan
from openral_cfg.runtime.components.sim_sensor_bridge import scale_intrinsics
from openral_cfg.runtime.offscreen import OffscreenRenderer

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


def _pair(h: Harness, sensor: str, shadows: bool,
          ) -> Iterator[tuple[int, mujoco.Renderer, OffscreenRenderer]]:
    cam = h.camera(sensor)
    k = scale_intrinsics(cam.intrinsics, h.bridge.render_scale)
    ref = mujoco.Renderer(h.world.model, height=k.height, width=k.width)
    ref.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows
    new = OffscreenRenderer(h.world.model, k.width, k.height, shadows=shadows)
    try:
        yield h.world.camera_id(cam.mjcf_camera), ref, new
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


@pytest.mark.parametrize("sensor", CAMERAS)
def test_matches_mujoco_renderer(kitchen: Harness, sensor: str) -> None:
    for cam_id, ref, new in _pair(kitchen, sensor, kitchen.bridge.shadows):
        d = kitchen.world.data
        ref.update_scene(d, camera=cam_id)
        rgb = new.rgb(d, cam_id)
        assert rgb.dtype == np.uint8 and rgb.shape == (new.height, new.width, 3)
        np.testing.assert_array_equal(rgb, ref.render())

        want_ids = _ref_geom_ids(ref)
        assert (want_ids >= 0).mean() > 0.5  # the view shows geometry, not just sky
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


def test_shadows_flag_matches(kitchen: Harness) -> None:
    # The plan renders without shadows; the flag must mean the same with them allowed.
    for cam_id, ref, new in _pair(kitchen, "agentview_left", not kitchen.bridge.shadows):
        ref.update_scene(kitchen.world.data, camera=cam_id)
        np.testing.assert_array_equal(new.rgb(kitchen.world.data, cam_id), ref.render())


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
