"""The pipeline worker's side of the sensor bridge: renders the cameras the plan moved off
the main loop (``plan.pipeline.worker_cameras``; runtime/render_offload.py says why and how
the frames stay bit-identical).

The worker composes its own world from the plan's simulator node, exactly as mujoco_sim
does, configures its offscreen settings as the bridge does (from every bridged camera),
checks its model against the main loop's (``RenderSetup``) and then, for each
``RenderJob`` in the stage's input record, puts the shipped kinematic state into its
MjData and renders with the same function the bridge uses (``depth_frame``), publishing
onto the worker's bus with the bridge's node's ports.
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Any

from openral_cfg.compiler.plan import RuntimePlan
from openral_cfg.components.mujoco_sim import robot_name_of
from openral_cfg.components.sim_sensor_bridge import (
    BridgedCamera,
    configure_offscreen,
    depth_frame,
    make_renderers,
    render_sizes,
    robot_geom_mask,
)
from openral_cfg.description.scene import scene_path
from openral_cfg.kinds import mujoco_sim as sim_kind
from openral_cfg.kinds import sim_sensor_bridge as bridge_kind
from openral_cfg.kinds.mujoco_sim import MujocoSimParams
from openral_cfg.kinds.sim_sensor_bridge import SimSensorBridgeParams
from openral_cfg.runtime.bus import MessageBus
from openral_cfg.runtime.component import port_types
from openral_cfg.runtime.ports import Ports
from openral_cfg.runtime.render_offload import RenderJob, RenderSetup, model_fingerprint
from openral_cfg.sim.world import compose


class RenderSetupMismatch(RuntimeError):
    """The worker's model is not the main loop's: its frames would not be the same."""


class WorkerRender:
    """The worker's renderer of ``sensors`` (all depth cameras of the plan's bridge)."""

    def __init__(self, plan: RuntimePlan, sensors: tuple[str, ...], bus: MessageBus,
                 robots_dir: Path, scenes_dir: Path) -> None:
        sim = plan.component(sim_kind.KIND.name)
        bridge = plan.component(bridge_kind.KIND.name)
        if sim is None or bridge is None:
            raise RuntimeError("a camera rendered in the worker needs the plan's mujoco_sim "
                               "and sim_sensor_bridge")
        self.name = bridge.name  # faults here are the bridge's
        sp, bp = sim.typed(MujocoSimParams), bridge.typed(SimSensorBridgeParams)
        scene = scene_path(scenes_dir, sp.scene) if sp.scene else None
        self.world = compose(scene, robots_dir / sp.robot_mjcf, robot_name_of(sp.robot_mjcf),
                             physics_dt=sp.physics_dt, start_name=sp.start)
        cameras = [BridgedCamera(c, self.world, bp.render_scale) for c in bp.cameras]
        configure_offscreen(self.world.model, bp, render_sizes(cameras))
        self.cameras = {c.spec.sensor: c for c in cameras if c.spec.sensor in sensors}
        if set(self.cameras) != set(sensors) or any(
                c.spec.modality != "depth" for c in self.cameras.values()):
            raise RuntimeError(f"the worker renders depth cameras of {bridge.name} only, "
                               f"not {', '.join(sorted(sensors))}")
        self._robot_geom = robot_geom_mask(self.world)
        self._renderers = make_renderers(self.world.model, bp,
                                         render_sizes(self.cameras.values()))
        ports = Ports(bus, bridge, port_types(bp))
        self._out = {t: ports.publisher(t) for c in self.cameras.values()
                     for t in (c.spec.depth_topic, c.spec.points_topic) if t is not None}
        self._checked = False
        self.frames = 0

    def check(self, setup: RenderSetup) -> None:
        mine = model_fingerprint(self.world.model)
        if setup.fingerprint != mine:
            raise RenderSetupMismatch(
                "the worker's MuJoCo model differs from the main loop's (model sha256 "
                f"{mine[:12]} vs {setup.fingerprint[:12]}): its frames would not be the "
                "main loop's; was the world composed other than from the plan's simulator?")
        self._checked = True

    def render(self, job: RenderJob) -> list[tuple[str, Any]]:
        """Render ``job`` and publish its frame; returns the frame's (topic, message)."""
        if not self._checked:
            raise RuntimeError("a render job before the main loop's model was checked")
        cam = self.cameras[job.sensor]
        data = self.world.data
        job.state.apply(self.world.model, data)
        renderer = self._renderers[(cam.k.height, cam.k.width)]
        frame = depth_frame(cam, renderer, data, self._robot_geom, job.t)
        for topic, msg in frame:
            self._out[topic].publish(msg)
        self.frames += 1
        return list(frame)

    def close(self) -> None:
        for r in self._renderers.values():
            with contextlib.suppress(Exception):  # a dying GL context must not raise
                r.close()
        self._renderers = {}
