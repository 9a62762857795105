"""sim_sensor_bridge: renders the robot's MuJoCo cameras and broadcasts their optical frames.

Conventions (see docs/runtime.md):

- Pixel (u, v) covers [u, u+1) x [v, v+1); its centre is (u + 0.5, v + 0.5). Intrinsics
  are in these continuous coordinates, which is how MuJoCo projects: a camera of vertical
  field of view ``fovy`` rendering W x H has cx = W/2, cy = H/2, fx = fy = H/(2 tan(fovy/2)).
  ``start()`` checks every camera's intrinsics against its MJCF camera, so a point cloud
  built with them lands on the rendered geometry.
- Depth is metric z along the optical axis (MuJoCo's renderer linearises the z-buffer to
  eye-space depth, not the distance along the ray); 0 = no return or out of range.
- TF: ``base_frame -> <camera>_optical_frame`` only for the plan's ``tf_broadcasts``, from
  the live MuJoCo camera pose. Cameras framed on a robot link get none: their frame
  belongs to the robot's state publisher.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from openral_cfg.components.mujoco_sim import base_pose
from openral_cfg.contracts.messages import (
    DepthImage,
    Image,
    PointCloud,
    Segmentation,
    TFMessage,
    TransformStamped,
)
from openral_cfg.description.models import Intrinsics
from openral_cfg.geometry import R_MUJOCO_CAMERA_FROM_OPTICAL, Pinhole, invert_transform
from openral_cfg.kinds.sim_sensor_bridge import BridgeCamera, SimSensorBridgeParams
from openral_cfg.runtime.component import Component
from openral_cfg.runtime.render_offload import RenderJob, RenderSetup, model_fingerprint
from openral_cfg.sim.offscreen import OffscreenRenderer
from openral_cfg.sim.world import SimWorld

if TYPE_CHECKING:
    from openral_cfg.compiler.plan import RuntimePlan
    from openral_cfg.components.worker_render import WorkerRender
    from openral_cfg.runtime.bus import MessageBus

F_TOLERANCE = 5e-3  # relative; robot.yaml focal lengths are written to ~4 decimals
C_TOLERANCE_PX = 0.5

_OPTICAL = np.eye(4)
_OPTICAL[:3, :3] = R_MUJOCO_CAMERA_FROM_OPTICAL


class CameraMismatchError(ValueError):
    """robot.yaml's intrinsics disagree with the MJCF camera the bridge renders."""


def scale_intrinsics(k: Intrinsics, scale: float) -> Pinhole:
    """Intrinsics of the image actually rendered (robot.yaml's, times render_scale)."""
    return Pinhole.of(k).scaled(scale)


def check_intrinsics(cam: BridgeCamera, k: Pinhole, fovy_deg: float) -> None:
    f = k.height / (2.0 * np.tan(np.radians(fovy_deg) / 2.0))
    problems = [
        f"{name}={val:.4f} but the MJCF camera gives {want:.4f}"
        for name, val, want, tol in (
            ("fx", k.fx, f, F_TOLERANCE * f), ("fy", k.fy, f, F_TOLERANCE * f),
            ("cx", k.cx, k.width / 2, C_TOLERANCE_PX), ("cy", k.cy, k.height / 2, C_TOLERANCE_PX),
        )
        if abs(val - want) > tol
    ]
    if problems:
        raise CameraMismatchError(
            f"camera {cam.sensor} (MJCF {cam.mjcf_camera}, fovy {fovy_deg:g} deg, "
            f"{k.width}x{k.height}): " + "; ".join(problems)
        )


def optical_poses(world: SimWorld, base_id: int, cam_ids: np.ndarray) -> np.ndarray:
    """(n, 4, 4) T_base_from_optical for MuJoCo cameras ``cam_ids``, from the live pose."""
    d = world.data
    t_world_cam = np.zeros((cam_ids.size, 4, 4))
    t_world_cam[:, :3, :3] = d.cam_xmat[cam_ids].reshape(-1, 3, 3)
    t_world_cam[:, :3, 3] = d.cam_xpos[cam_ids]
    t_world_cam[:, 3, 3] = 1.0
    return invert_transform(base_pose(world, base_id)) @ t_world_cam @ _OPTICAL


def rigidly_on(world: SimWorld, body: int, base: int) -> bool:
    """Whether ``body`` is ``base`` or welded to it: every body from it up to ``base`` has
    no joint and is not a mocap body (a mocap body moves however its parent does)."""
    m = world.model
    while body != base:
        if body == 0 or int(m.body_jntnum[body]) > 0 or int(m.body_mocapid[body]) >= 0:
            return False
        body = int(m.body_parentid[body])
    return True


def ray_grid(k: Pinhole) -> tuple[np.ndarray, np.ndarray]:
    """Per-pixel (x/z, y/z) in the optical frame, at pixel centres."""
    u = (np.arange(k.width) + 0.5 - k.cx) / k.fx
    v = (np.arange(k.height) + 0.5 - k.cy) / k.fy
    return np.broadcast_to(u, (k.height, k.width)), np.broadcast_to(v[:, None], (k.height, k.width))


class BridgedCamera:
    """One bridged camera: its render size, schedule and precomputed rays."""

    def __init__(self, spec: BridgeCamera, world: SimWorld, scale: float) -> None:
        self.spec = spec
        self.cam_id = world.camera_id(spec.mjcf_camera)
        self.k = scale_intrinsics(spec.intrinsics, scale)
        check_intrinsics(spec, self.k, float(world.model.cam_fovy[self.cam_id]))
        self.rays = ray_grid(self.k) if spec.modality == "depth" else None
        self.last_slot = -1  # index of the last rate period rendered
        self.last_seg_slot = -1  # likewise for the segmentation pass (its own rate)
        self.frames = 0
        self.render_ms = 0.0  # wall time spent rendering and publishing (benchmarks)
        self.remote = False  # rendered in the pipeline's worker (runtime/render_offload.py)

    def due(self, t: float) -> bool:
        # Period n covers [n/rate, (n+1)/rate); render once per period, at its first tick.
        # The epsilon absorbs float error of t = k/base_rate (exact-period boundaries).
        slot = int(np.floor(t * self.spec.rate_hz + 1e-9))
        if slot <= self.last_slot:
            return False
        self.last_slot = slot
        return True

    def segmentation_due(self, t: float) -> bool:
        """Asked only on frames this camera renders, so a segmentation always has an
        image of the same stamp to pair with."""
        rate = self.spec.segmentation_rate_hz or self.spec.rate_hz
        slot = int(np.floor(t * rate + 1e-9))
        if slot <= self.last_seg_slot:
            return False
        self.last_seg_slot = slot
        return True


def robot_geom_mask(world: SimWorld) -> np.ndarray:
    """(ngeom + 1,) bool: the robot's own geoms; the last entry (id -1) is background."""
    mask = np.zeros(world.model.ngeom + 1, dtype=bool)
    mask[world.robot_geom_ids] = True
    return mask


def render_sizes(cameras: Iterable[BridgedCamera]) -> list[tuple[int, int]]:
    """(height, width) of every image size among ``cameras``, sorted."""
    return sorted({(c.k.height, c.k.width) for c in cameras})


def configure_offscreen(model: mujoco.MjModel, p: SimSensorBridgeParams,
                        sizes: list[tuple[int, int]]) -> None:
    """Multisampling, and an offscreen buffer that holds the largest image."""
    vis = model.vis
    vis.quality.offsamples = p.msaa_samples
    if sizes:
        vis.global_.offheight = max(vis.global_.offheight, max(h for h, _ in sizes))
        vis.global_.offwidth = max(vis.global_.offwidth, max(w for _, w in sizes))


def make_renderers(model: mujoco.MjModel, p: SimSensorBridgeParams,
                   sizes: list[tuple[int, int]]) -> dict[tuple[int, int], OffscreenRenderer]:
    """One renderer per image size (``configure_offscreen`` first). Shadows cost a second
    pass per light; the scene still decides which lights cast them (castshadow,
    <quality shadowsize>), the flag only allows them."""
    return {(h, w): OffscreenRenderer(model, w, h, shadows=p.shadows) for h, w in sizes}


def depth_frame(cam: BridgedCamera, renderer: OffscreenRenderer, data: mujoco.MjData,
                robot_geom: np.ndarray, t: float) -> list[tuple[str, DepthImage | PointCloud]]:
    """A depth camera's frame, as (topic, message) in publish order: the depth image,
    then the point cloud. The same function wherever the camera renders (the main loop,
    or the pipeline's worker: components/worker_render.py)."""
    s, k = cam.spec, cam.k
    # One pass gives both: the depth pass renders id colours anyway (see offscreen.py).
    z, geom = renderer.depth_and_geom_ids(data, cam.cam_id)
    lo, hi = s.range_min_m or 0.0, s.range_max_m or np.inf
    # Background pixels carry the far-plane depth, not a return; range limits are the
    # sensor's, as a real depth camera reports 0 outside them.
    valid = (geom >= 0) & (z >= lo) & (z <= hi) & np.isfinite(z)
    depth = np.where(valid, z, 0.0).astype(np.float32)
    out: list[tuple[str, DepthImage | PointCloud]] = []
    if s.depth_topic:
        out.append((s.depth_topic, DepthImage(
            stamp=t, sensor=s.sensor, frame_id=s.frame_id, data=depth,
            fx=k.fx, fy=k.fy, cx=k.cx, cy=k.cy,
        )))
    if s.points_topic:
        # The robot seeing itself is not an obstacle: drop its own pixels here (the
        # depth image keeps them, as a real sensor's would).
        keep = valid & ~robot_geom[geom]
        assert cam.rays is not None
        zk = depth[keep]
        pts = np.stack([cam.rays[0][keep] * zk, cam.rays[1][keep] * zk, zk], axis=1)
        out.append((s.points_topic, PointCloud(
            stamp=t, sensor=s.sensor, frame_id=s.frame_id, points=pts.astype(np.float32),
        )))
    return out


class SimSensorBridge(Component[SimSensorBridgeParams]):
    params_model = SimSensorBridgeParams

    def start(self) -> None:
        world = self.ctx.sim.world
        if world is None:
            raise RuntimeError("sim_sensor_bridge needs a mujoco_sim earlier in the plan")
        self.world: SimWorld = world
        p = self.params
        self._base_id = world.body_id(p.base_body)
        self.cameras = [BridgedCamera(c, world, p.render_scale) for c in p.cameras]
        for tf in p.tf_broadcasts:
            if tf.parent != p.base_frame:
                raise ValueError(f"TF broadcast {tf.child} has parent {tf.parent}, "
                                 f"not the bridge's base frame {p.base_frame}")
        self._tf_children = tuple(tf.child for tf in p.tf_broadcasts)
        self._tf_cams = np.array([world.camera_id(tf.mjcf_camera) for tf in p.tf_broadcasts],
                                 dtype=np.int64)
        self._robot_geom = robot_geom_mask(world)
        self._label_of_geom = np.append(world.geom_label_ids, 0).astype(np.int32)
        offload = self.ctx.sim.offload
        remote = offload.cameras if offload is not None else frozenset()
        for cam in self.cameras:
            cam.remote = cam.spec.sensor in remote
        # The model's offscreen settings come from every camera, wherever it renders, so
        # the worker's copy of the model is configured exactly as this one.
        configure_offscreen(world.model, p, render_sizes(self.cameras))
        self._renderers = make_renderers(
            world.model, p, render_sizes(c for c in self.cameras if not c.remote))
        if offload is not None and any(c.remote for c in self.cameras):
            offload.hand_over(RenderSetup(model_fingerprint(world.model)))
        self._offload = offload
        # A camera rigidly mounted on the base (no joint, no mocap body between them) has a
        # fixed base -> optical transform: published once on /tf_static (as ROS publishes
        # fixed mounts); the others, live, on /tf every step.
        fixed = np.array([rigidly_on(world, int(world.model.cam_bodyid[c]), self._base_id)
                          for c in self._tf_cams], dtype=bool)
        self._tf = self.ports.tf_broadcaster() if self._tf_children else None
        self._tf_static = self.ports.tf_broadcaster(static=True) if self._tf_children else None
        if fixed.any():
            assert self._tf_static is not None
            poses = optical_poses(world, self._base_id, self._tf_cams[fixed])
            children = [c for c, f in zip(self._tf_children, fixed, strict=True) if f]
            self._tf_static.publish(TFMessage(stamp=0.0, transforms=tuple(
                TransformStamped(0.0, p.base_frame, child, pose)
                for child, pose in zip(children, poses, strict=True))))
        self._tf_children = tuple(c for c, f in zip(self._tf_children, fixed, strict=True)
                                  if not f)
        self._tf_cams = self._tf_cams[~fixed]
        self._out = {t: self.ports.publisher(t) for c in p.cameras
                     for t in (c.image_topic, c.segmentation_topic, c.depth_topic,
                               c.points_topic) if t is not None}

    # -- stepping ------------------------------------------------------------------
    def step(self, t: float) -> None:
        self._broadcast(t)
        ports = self.ports
        for cam in self.cameras:
            s = cam.spec
            wanted = [topic for topic in (s.image_topic, s.segmentation_topic, s.depth_topic,
                                          s.points_topic) if topic and ports.has_subscribers(topic)]
            # A camera the worker renders has its readers there (compiler/pipeline.py).
            if not (wanted or cam.remote) or not cam.due(t):
                continue
            t0 = time.perf_counter()
            if cam.remote:
                self._hand_over(cam, t)
                cam.frames += 1
                cam.render_ms += (time.perf_counter() - t0) * 1e3
                continue
            renderer = self._renderers[(cam.k.height, cam.k.width)]
            if s.modality == "rgb":
                self._rgb(cam, renderer, t, wanted)
            else:
                self._depth(cam, renderer, t)
            cam.frames += 1
            cam.render_ms += (time.perf_counter() - t0) * 1e3

    def _broadcast(self, t: float) -> None:
        if self._tf is None or not self._tf_children:
            return
        poses = optical_poses(self.world, self._base_id, self._tf_cams)
        base = self.params.base_frame
        self._tf.publish(TFMessage(stamp=t, transforms=tuple(
            TransformStamped(t, base, child, pose)
            for child, pose in zip(self._tf_children, poses, strict=True)
        )))

    def _rgb(self, cam: BridgedCamera, renderer: OffscreenRenderer, t: float,
             wanted: list[str]) -> None:
        s, k, data = cam.spec, cam.k, self.world.data
        if s.image_topic in wanted:
            self._out[s.image_topic].publish(Image(
                stamp=t, sensor=s.sensor, frame_id=s.frame_id,
                data=renderer.rgb(data, cam.cam_id), fx=k.fx, fy=k.fy, cx=k.cx, cy=k.cy,
            ))
        if s.segmentation_topic in wanted and cam.segmentation_due(t):
            # A second pass: shaded colour and id colour cannot share one render.
            geom = renderer.geom_ids(data, cam.cam_id)
            self._out[s.segmentation_topic].publish(Segmentation(
                stamp=t, sensor=s.sensor, ids=self._label_of_geom[geom],
                labels=dict(self.world.labels),
            ))

    def _depth(self, cam: BridgedCamera, renderer: OffscreenRenderer, t: float) -> None:
        for topic, msg in depth_frame(cam, renderer, self.world.data, self._robot_geom, t):
            self._out[topic].publish(msg)

    def _hand_over(self, cam: BridgedCamera, t: float) -> None:
        """The worker renders this frame: hand it the state to render from, here, at the
        place in the tick where this bridge would have published the frame."""
        assert self._offload is not None
        state = self.ctx.sim.kinematics
        if state is None:
            raise RuntimeError(f"camera {cam.spec.sensor} is rendered in the pipeline's "
                               "worker, but the simulator kept no kinematic state")
        self._offload.hand_over(RenderJob(cam.spec.sensor, t, state))
        self._offload.count((cam.spec.depth_topic, cam.spec.points_topic))

    @staticmethod
    def worker_render(plan: RuntimePlan, sensors: tuple[str, ...], bus: MessageBus,
                      robots_dir: Path, scenes_dir: Path) -> WorkerRender:
        """The pipeline worker's renderer of ``sensors`` (runtime/pipeline.py reaches it
        through this kind's runtime class, as it builds the stage's components)."""
        from openral_cfg.components.worker_render import WorkerRender

        return WorkerRender(plan, sensors, bus, robots_dir, scenes_dir)

    # -- introspection -------------------------------------------------------------
    def frame_counts(self) -> dict[str, int]:
        return {c.spec.sensor: c.frames for c in self.cameras}

    def render_ms(self) -> dict[str, float]:
        """Per camera, ms spent on its frames here: rendering them, or, for a camera the
        pipeline's worker renders (``rendered_in``), handing them over."""
        return {c.spec.sensor: c.render_ms for c in self.cameras}

    def rendered_in(self) -> dict[str, str]:
        return {c.spec.sensor: "worker" if c.remote else "main" for c in self.cameras}

    def close(self) -> None:
        for r in getattr(self, "_renderers", {}).values():
            with contextlib.suppress(Exception):  # close must not raise (dying GL context)
                r.close()
        self._renderers = {}
