"""Sim test harness: compile a robot's plan, run only mujoco_sim + sim_sensor_bridge.

MUJOCO_GL must be set before anything imports mujoco (software EGL here), hence the
imports after the assignment (ruff allows os.environ set-up before imports).
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import hashlib
from collections.abc import Callable
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest

from openral_cfg import compose
from openral_cfg.compiler.plan import RuntimePlan
from openral_cfg.components.mujoco_sim import MujocoSim
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.kinds.sim_sensor_bridge import BridgeCamera, SimSensorBridgeParams
from openral_cfg.runtime.bus import Bus, Subscription
from openral_cfg.runtime.component import RuntimeContext
from openral_cfg.runtime.executor import Executor, build
from openral_cfg.runtime.tf import TfBuffer
from openral_cfg.safety.verification import PlanVerification, issue
from openral_cfg.sim.world import SimWorld
from openral_cfg.trust import verify_for_run

ROOT = Path(__file__).resolve().parents[2]
ROBOTS = ROOT / "robots"
SCENES = ROOT / "scenes"
# The README's main run, as the DDS tests run it.
MAIN_RUN = LaunchOptions(enable_octomap=True, enable_octomap_kernel_check=False,
                         enable_object_detector=True)
FIXTURE = ROOT / "tests" / "fixtures" / "two_cam_sim"
FIXTURE_ROBOTS = FIXTURE / "robots"
FIXTURE_SCENES = FIXTURE / "scenes"
SIM_KINDS = ("mujoco_sim", "sim_sensor_bridge")
VISIBLE_GROUPS = np.array([1, 1, 1, 0, 0, 0], dtype=np.uint8)  # mjvOption's default


def compile_robot(robots_dir: Path, robot: str, scene: str, segment_all: bool = False,
                  kinds: tuple[str, ...] = SIM_KINDS) -> RuntimePlan:
    """The robot's real plan, cut down to the simulator and the bridge. ``segment_all``
    gives every optical-framed RGB camera a segmentation topic (the compiler gives one
    only to the detector's camera), so tests can check each camera's projection."""
    options = LaunchOptions(scene=scene, enable_octomap=True,
                            enable_octomap_kernel_check=False, enable_object_detector=True)
    compiled = compose.compile_robot(robot, robots_dir, options, scene_given=True)
    assert compiled.plan is not None, compiled.diagnostics
    nodes = []
    for node in compiled.plan.components:
        if node.kind not in kinds:
            continue
        if segment_all and node.kind == "sim_sensor_bridge":
            p = node.typed(SimSensorBridgeParams)
            cams = tuple(_segmented(c) for c in p.cameras)
            extra = tuple(c.segmentation_topic for c in cams if c.segmentation_topic)
            node = node.model_copy(update={
                "params": p.model_copy(update={"cameras": cams}).model_dump(mode="json"),
                "publishes": tuple(sorted(set(node.publishes) | set(extra))),
            })
        nodes.append(node)
    return compiled.plan.model_copy(update={"components": tuple(nodes)})


def _segmented(c: BridgeCamera) -> BridgeCamera:
    if c.modality != "rgb" or not c.frame_id.endswith("_optical_frame"):
        return c
    return c.model_copy(update={"segmentation_topic": f"/openral/cameras/{c.sensor}/segmentation"})


def digest(obj: Any, h: Any) -> None:
    """Feed a message (dataclasses, arrays, containers, scalars) into a hash, exactly."""
    if isinstance(obj, np.ndarray):
        h.update(f"{obj.dtype}{obj.shape}".encode())
        h.update(np.ascontiguousarray(obj).tobytes())
    elif is_dataclass(obj):
        h.update(type(obj).__name__.encode())
        for f in fields(obj):
            digest(getattr(obj, f.name), h)
    elif isinstance(obj, dict):
        for k in sorted(obj):
            digest(k, h)
            digest(obj[k], h)
    elif isinstance(obj, (list, tuple)):
        h.update(f"[{len(obj)}".encode())
        for v in obj:
            digest(v, h)
    else:
        h.update(repr(obj).encode())


@dataclass
class Harness:
    plan: RuntimePlan
    ctx: RuntimeContext
    executor: Executor
    subs: dict[str, Subscription]
    tf_log: list[Any] = field(default_factory=list)
    hash: Any = field(default_factory=hashlib.sha256)

    @property
    def world(self) -> SimWorld:
        return self.ctx.sim.world

    @property
    def bridge(self) -> SimSensorBridgeParams:
        node = self.plan.component("sim_sensor_bridge")
        assert node is not None
        return node.typed(SimSensorBridgeParams)

    def camera(self, sensor: str) -> BridgeCamera:
        return next(c for c in self.bridge.cameras if c.sensor == sensor)

    def run_until(self, topic: str, max_s: float = 2.0) -> Any:
        """Step until ``topic`` gets a message; stop on that tick, so the world state
        is the one the message was made from. Returns the message."""
        sub = self.subs[topic]
        sub.drain()
        result = self.executor.run(max_s, on_tick=lambda t: bool(sub._queue))
        assert result.ok, result.fault
        msgs = sub.drain()
        assert msgs, f"no message on {topic}"
        return msgs[-1]

    def move_base(self, dx: float, dy: float, dyaw: float) -> None:
        """Put the base joints (and their servos' targets) at a new planar pose."""
        sim = self.executor.component("mujoco_sim")
        assert isinstance(sim, MujocoSim)
        d, j = self.world.data, sim.joints
        base = [i for i, jt in enumerate(sim.params.joints) if jt.role == "base"]
        assert len(base) == 3
        for i, value in zip(base, (dx, dy, dyaw), strict=True):
            d.qpos[j.qpos_adr[i]] += value
            if j.actuator[i] >= 0:
                d.ctrl[j.actuator[i]] = d.qpos[j.qpos_adr[i]]
        mujoco.mj_forward(self.world.model, d)


def start_harness(plan: RuntimePlan, robots_dir: Path, scenes_dir: Path, seed: int = 0,
                  tf: TfBuffer | None = None,
                  before_run: Callable[[Harness], None] | None = None) -> Harness:
    bus = Bus()
    # Harness plans may be partial or deliberately broken (the ADR-0052 causes put back
    # by hand): such a plan fails verification, and the harness then issues the kernel's
    # token itself, by name, as only a test may. Runs through run_plan never do.
    token = verify_for_run(plan, robots_dir)
    if not isinstance(token, PlanVerification):
        token = issue(plan.plan_hash)
    ctx = RuntimeContext(bus=bus, tf=tf or TfBuffer(), seed=seed, robots_dir=robots_dir,
                         scenes_dir=scenes_dir, plan_hash=plan.plan_hash, verification=token)
    executor = build(plan, ctx)
    topics = sorted({t for n in plan.components for t in n.publishes})
    subs = {t: bus.subscribe(t, "test_probe") for t in topics}
    harness = Harness(plan=plan, ctx=ctx, executor=executor, subs=subs)

    def tap(topic: str, msg: Any) -> None:
        digest(topic, harness.hash)
        digest(msg, harness.hash)
        if topic in ("/tf", "/tf_static"):
            harness.tf_log.append(msg)

    bus.add_tap(tap)
    assert executor.start() is None, executor.fault
    if before_run is not None:
        before_run(harness)
    return harness


def _cast(world: SimWorld, origin: np.ndarray, dirs: np.ndarray,
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = dirs.shape[0]
    geom = np.full(n, -1, dtype=np.int32)
    dist = np.full(n, -1.0)
    normal = np.zeros(3 * n)
    mujoco.mj_multiRay(world.model, world.data, origin.astype(np.float64),
                       np.ascontiguousarray(dirs, dtype=np.float64).reshape(-1), VISIBLE_GROUPS,
                       1, -1, geom, dist, normal, n, 100.0)
    return geom, dist, normal.reshape(n, 3)


def multi_ray(world: SimWorld, origin: np.ndarray, dirs: np.ndarray,
              ) -> tuple[np.ndarray, np.ndarray]:
    """First visible geom and distance along each of ``dirs`` (unit, (n, 3)) from origin,
    as the renderer sees it. Cameras sit inside their housing geoms; the renderer culls
    those back faces, while mj_ray would hit them from inside. So geoms first hit from
    behind (normal along the ray) are hidden (moved to an unrendered group) and the rays
    cast again."""
    geom, dist, normal = _cast(world, origin, dirs)
    inside = np.unique(geom[(geom >= 0) & (np.einsum("ij,ij->i", normal, dirs) > 0)])
    if inside.size == 0:
        return geom, dist
    groups = world.model.geom_group[inside].copy()
    world.model.geom_group[inside] = 5
    try:
        geom, dist, _ = _cast(world, origin, dirs)
    finally:
        world.model.geom_group[inside] = groups
    return geom, dist


@pytest.fixture(scope="module")
def kitchen_plan() -> RuntimePlan:
    return compile_robot(ROBOTS, "panda_mobile", "kitchen", segment_all=True)


@pytest.fixture(scope="module")
def kitchen_sim_plan() -> RuntimePlan:
    """The simulator alone (no rendering): for tests of physics, state and odometry."""
    return compile_robot(ROBOTS, "panda_mobile", "kitchen", kinds=("mujoco_sim",))


def main_plan(options: LaunchOptions = MAIN_RUN) -> RuntimePlan:
    """panda_mobile's plan in the kitchen with ``options`` (the DDS tests' plan)."""
    compiled = compose.compile_robot("panda_mobile", ROBOTS, options, scene_given=False,
                                     scenes_dir=SCENES, require_scene=True)
    assert compiled.plan is not None, compiled.diagnostics
    return compiled.plan


def pid_gone(pid: int) -> bool:
    """No process of that pid. A zombie is not gone: ProcessGroup reaps every child."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


def kitchen_copy(tmp_path: Path, pattern: str, replacement: str) -> Path:
    """A copy of the scenes folder whose kitchen.xml has ``pattern`` (a regex) replaced
    once; fails if nothing matched, so a moved object is never silently left in place."""
    import re
    import shutil

    scenes = tmp_path / "scenes"
    shutil.copytree(SCENES, scenes)
    xml = scenes / "kitchen.xml"
    text = xml.read_text()
    moved = re.sub(pattern, replacement, text, count=1)
    assert moved != text, pattern
    xml.write_text(moved)
    return scenes
