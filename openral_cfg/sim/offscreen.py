"""Offscreen camera rendering on MuJoCo's public low-level API.

``mujoco.Renderer`` reads one buffer per ``render()``: colour, depth, or segmentation.
But its depth mode already renders with the segmentation flags on (mjRND_SEGMENT and
mjRND_IDCOLOR: MuJoCo says flat id colours make far depth more accurate), so the colour
buffer of a depth pass holds the per-pixel segment ids. ``OffscreenRenderer`` reads both
buffers of that one pass, so a depth camera that also needs to know which geom each pixel
shows (the sensor bridge drops the robot's own pixels from its point cloud) costs one
render instead of two.

Outputs match ``mujoco.Renderer``'s on the same model, data and camera:
tests/sim/test_offscreen.py checks that, so a MuJoCo upgrade that changes the Renderer's
conventions fails there rather than silently shifting the published images.

- rows top to bottom (OpenGL reads bottom-up; the Renderer flips rows for every GL
  context backend, which is what ``mujoco.GLContext`` always is here);
- depth: metres along the camera's optical axis, the Renderer's reversed-Z
  linearisation, computed in float64 with its float32 constants, returned as float32;
- geom ids: the colour decoded to a segment id (r + g<<8 + b<<16; 0 = background), the
  scene geom with that segid gives (objtype, objid); only mjOBJ_GEOM counts, else -1.
"""

from __future__ import annotations

import contextlib

import mujoco
import numpy as np

_GEOM = int(mujoco.mjtObj.mjOBJ_GEOM)
_SEGMENT = int(mujoco.mjtRndFlag.mjRND_SEGMENT)
_IDCOLOR = int(mujoco.mjtRndFlag.mjRND_IDCOLOR)
_SHADOW = int(mujoco.mjtRndFlag.mjRND_SHADOW)


class OffscreenRenderer:
    """Renders a model's fixed cameras at ``width`` x ``height`` into numpy arrays.

    Each instance owns a GL context and an MjrContext (meshes and textures uploaded once).
    The offscreen framebuffer is sized and multisampled from ``model.vis`` (``global_
    .offwidth/offheight``, ``quality.offsamples``) when the instance is created, so set
    those first. ``shadows`` only allows shadows; the model's lights still decide.
    """

    def __init__(self, model: mujoco.MjModel, width: int, height: int, *,
                 shadows: bool = False, max_geom: int = 10000) -> None:
        # Set before anything can raise, so close() (and __del__) is always safe.
        self._gl: mujoco.GLContext | None = None
        self._con: mujoco.MjrContext | None = None
        buf_w, buf_h = model.vis.global_.offwidth, model.vis.global_.offheight
        if width > buf_w or height > buf_h:
            raise ValueError(f"image {width}x{height} exceeds the offscreen framebuffer "
                             f"{buf_w}x{buf_h} (model.vis.global_.offwidth/offheight)")
        self.model = model
        self.width, self.height = width, height
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._scene = mujoco.MjvScene(model, maxgeom=max_geom)
        self._scene.flags[_SHADOW] = shadows
        self._option = mujoco.MjvOption()
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._gl = mujoco.GLContext(width, height)
        self._gl.make_current()
        # Same font scale as the Renderer: the MjrContext's content must not differ.
        self._con = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._con)
        # ZEROFAR: reversed Z (near = 1, far = 0), the mapping the linearisation undoes.
        self._con.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._rgb = np.empty((height, width, 3), dtype=np.uint8)
        self._depth = np.empty((height, width), dtype=np.float32)

    # -- public --------------------------------------------------------------------
    def rgb(self, data: mujoco.MjData, cam_id: int) -> np.ndarray:
        """(h, w, 3) uint8 colour image from camera ``cam_id``."""
        self._render(data, cam_id, segment=False)
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._con)
        return np.ascontiguousarray(self._rgb[::-1])

    def geom_ids(self, data: mujoco.MjData, cam_id: int) -> np.ndarray:
        """(h, w) int64 id of the geom each pixel shows; -1 for background or non-geoms."""
        self._render(data, cam_id, segment=True)
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._con)
        return self._decode_geoms()

    def depth_and_geom_ids(self, data: mujoco.MjData, cam_id: int,
                           ) -> tuple[np.ndarray, np.ndarray]:
        """(depth, geom ids) from one pass: depth (h, w) float32 in metres along the
        optical axis (the far plane where nothing is hit), geom ids as ``geom_ids``."""
        self._render(data, cam_id, segment=True)
        mujoco.mjr_readPixels(self._rgb, self._depth, self._rect, self._con)
        return self._linear_depth(), self._decode_geoms()

    def close(self) -> None:
        """Free the GL resources; idempotent, and never raises (a dying GL context)."""
        con, gl = self._con, self._gl
        self._con = self._gl = None
        with contextlib.suppress(Exception):
            if con is not None:
                if gl is not None:
                    # The MjrContext's GL objects belong to this context: free them in it.
                    with gl.as_current():
                        con.free()
                else:
                    con.free()
        with contextlib.suppress(Exception):
            if gl is not None:
                gl.free()

    def __enter__(self) -> OffscreenRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        self.close()

    # -- internals -----------------------------------------------------------------
    def _render(self, data: mujoco.MjData, cam_id: int, *, segment: bool) -> None:
        if self._con is None or self._gl is None:
            raise RuntimeError("OffscreenRenderer used after close()")
        if not 0 <= cam_id < self.model.ncam:
            raise ValueError(f"camera id {cam_id} is out of range [0, {self.model.ncam})")
        self._camera.fixedcamid = cam_id
        mujoco.mjv_updateScene(self.model, data, self._option, None, self._camera,
                               mujoco.mjtCatBit.mjCAT_ALL.value, self._scene)
        # Both flags, as the Renderer sets them for its depth and segmentation modes:
        # IDCOLOR makes the colour segid + 1, not a random colour per segment.
        self._scene.flags[_SEGMENT] = segment
        self._scene.flags[_IDCOLOR] = segment
        # Several renderers (one per image size) each have a context: make ours current.
        self._gl.make_current()
        mujoco.mjr_render(self._rect, self._scene, self._con)

    def _decode_geoms(self) -> np.ndarray:
        img = self._rgb[::-1].astype(np.int64)
        segid = img[..., 0] | (img[..., 1] << 8) | (img[..., 2] << 16)
        # Lookup colour -> geom id. The Renderer sizes its table ngeom + 1 (colour 0 is
        # the background, colour c is segid c - 1) and keys it by each scene geom's segid
        # field, not its index; so does this, keeping only mjOBJ_GEOM entries.
        scn = self._scene
        table = np.full(scn.ngeom + 1, -1, dtype=np.int64)
        for g in scn.geoms[:scn.ngeom]:
            if g.segid != -1 and g.objtype == _GEOM:
                table[g.segid + 1] = g.objid
        return table[segid]

    def _linear_depth(self) -> np.ndarray:
        # Exactly mujoco.Renderer's arithmetic (float32 clip planes like glFrustum's,
        # float64 inversion, float32 result), so the published depth is bit-identical.
        extent = self.model.stat.extent
        znear = np.float32(self.model.vis.map.znear * extent)
        zfar = np.float32(self.model.vis.map.zfar * extent)
        z = self._depth[::-1].astype(np.float64)
        if self._scene.camera[0].orthographic:
            z = zfar - z * (zfar - znear)
        else:
            c_coef = -(zfar + znear) / (zfar - znear)
            d_coef = -(np.float32(2) * zfar * znear) / (zfar - znear)
            # Reversed Z remaps the projection's depth row; window z is then NDC z.
            c_coef = np.float32(-0.5) * c_coef - np.float32(0.5)
            d_coef = np.float32(-0.5) * d_coef
            z = d_coef / (z + c_coef)
        return z.astype(np.float32)
