"""`openral bench sensors`: what the simulated sensors cost.

Workload: the robot's default plan (``openral plan --robot panda_mobile``, or with
``--scene``) cut down to mujoco_sim + sim_sensor_bridge, with every camera topic
subscribed so each camera renders at its own rate (the bridge renders nothing nobody
reads). The first tick (GL warm-up) is not measured. Figures: the
bridge's wall time per tick (mean, p95, max; a tick includes the TF broadcast and, on some
ticks, renders), and per camera the frames rendered, ms per frame and the frame rate one
core could sustain for it alone (1000 / ms per frame). Run with and without shadows
unless one is picked.

The render floor (issue 20): per camera, a bare ``mujoco.Renderer`` in the same process
renders the same camera at the same size, on the same model and state, ``FLOOR_FRAMES``
times: the primary image of its modality alone (colour; depth for a depth camera), and
the same outputs as the bridge's (plus the segmentation it renders). The bridge's ms per
frame over the first is all the bridge adds (its segmentation, point cloud, copies and
publishing); over the second, what its way of rendering costs or saves.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from openral_cfg.commands.flags import RobotsDirOpt, SceneOpt, ScenesDirOpt
from openral_cfg.compiler.plan import RuntimePlan
from openral_cfg.components.sim_sensor_bridge import SimSensorBridge
from openral_cfg.compose import compile_robot
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.kinds import mujoco_sim, sim_sensor_bridge
from openral_cfg.kinds.sim_sensor_bridge import SimSensorBridgeParams
from openral_cfg.resources import DEFAULT_SCENE
from openral_cfg.resources import robots_dir as robots_dir_default
from openral_cfg.resources import scenes_dir as scenes_dir_default
from openral_cfg.runtime.bus import Bus
from openral_cfg.runtime.component import RuntimeContext
from openral_cfg.runtime.executor import build
from openral_cfg.runtime.tf import TfBuffer

SIM_KINDS = (mujoco_sim.KIND.name, sim_sensor_bridge.KIND.name)
FLOOR_FRAMES = 30  # bare renders per camera for the floor (after two warm-up renders)


def sensor_plan(robots_dir: Path, robot: str, shadows: bool, scene: str) -> RuntimePlan:
    compiled = compile_robot(robot, robots_dir, LaunchOptions(scene=scene), scene_given=True)
    if compiled.plan is None:
        raise typer.BadParameter(f"{robot}'s default plan is rejected", param_hint="--robot")
    nodes = []
    for node in compiled.plan.components:
        if node.kind not in SIM_KINDS:
            continue
        if node.kind == sim_sensor_bridge.KIND.name:
            p = node.typed(SimSensorBridgeParams).model_copy(update={"shadows": shadows})
            node = node.model_copy(update={"params": p.model_dump(mode="json")})
        nodes.append(node)
    if len(nodes) != len(SIM_KINDS):
        raise typer.BadParameter(f"{robot}'s plan has no simulator and sensor bridge",
                                 param_hint="--robot")
    return compiled.plan.model_copy(update={"components": tuple(nodes)})


def _timed(step: Callable[[float], None], out: list[float]) -> Callable[[float], None]:
    def wrapper(t: float) -> None:
        t0 = time.perf_counter()
        step(t)
        out.append((time.perf_counter() - t0) * 1e3)

    return wrapper


def measure(plan: RuntimePlan, robots_dir: Path, scenes_dir: Path, duration_s: float,
            readers: frozenset[str] | None = None) -> dict[str, Any]:
    """``readers``: the camera topics to subscribe (a plan's own readers, so the bridge
    renders what that plan's run renders); None: every camera topic."""
    bus = Bus()
    ctx = RuntimeContext(bus=bus, tf=TfBuffer(), seed=0, robots_dir=robots_dir,
                         scenes_dir=scenes_dir, plan_hash=plan.plan_hash)
    ex = build(plan, ctx)
    bridge_node = plan.component(sim_sensor_bridge.KIND.name)
    assert bridge_node is not None
    params = bridge_node.typed(SimSensorBridgeParams)
    for cam in params.cameras:  # a reader per topic, so every camera renders
        for topic in (cam.image_topic, cam.depth_topic, cam.points_topic,
                      cam.segmentation_topic):
            if topic and (readers is None or topic in readers):
                bus.subscribe(topic, "bench")
    with ex:
        bridge = ex.component(bridge_node.name)
        assert isinstance(bridge, SimSensorBridge)
        # Warm-up tick (GL context, shader and texture upload) outside the figures.
        warm = ex.run(0.0)
        if warm.fault is not None:
            raise RuntimeError(str(warm.fault))
        frames0, render0 = bridge.frame_counts(), bridge.render_ms()
        ticks: list[float] = []
        bridge.step = _timed(bridge.step, ticks)  # type: ignore[method-assign]
        t0 = time.perf_counter()
        result = ex.run(duration_s)
        wall = time.perf_counter() - t0
        if result.fault is not None:
            raise RuntimeError(str(result.fault))
        frames = {k: v - frames0[k] for k, v in bridge.frame_counts().items()}
        render_ms = {k: v - render0[k] for k, v in bridge.render_ms().items()}
        floor = render_floor(bridge)
    arr = np.asarray(ticks)
    cams = {}
    for cam in params.cameras:
        n = frames[cam.sensor]
        per = render_ms[cam.sensor] / n if n else 0.0
        w, h = (round(v * params.render_scale) for v in (cam.intrinsics.width,
                                                         cam.intrinsics.height))
        cams[cam.sensor] = {
            "modality": cam.modality, "size": f"{w}x{h}", "rate_hz": cam.rate_hz,
            "frames": n, "ms_per_frame": round(per, 3),
            "fps_capacity": round(1000.0 / per, 1) if per > 0 else None,
            "floor_ms_per_frame": round(floor[cam.sensor][0], 3),
            "over_floor": round(per / floor[cam.sensor][0], 3) if per > 0 else None,
            "floor_same_outputs_ms": round(floor[cam.sensor][1], 3),
            "over_same_outputs": round(per / floor[cam.sensor][1], 3) if per > 0 else None,
        }
    return {
        "shadows": params.shadows, "ticks": int(arr.size), "sim_s": round(result.sim_time, 6),
        "wall_s": round(wall, 3), "rtf": round(result.sim_time / wall, 3) if wall else None,
        "bridge_tick_ms": {"mean": round(float(arr.mean()), 3),
                           "p95": round(float(np.percentile(arr, 95)), 3),
                           "max": round(float(arr.max()), 3)},
        "mujoco_sim_ms_mean": round(result.timings[plan.components[0].name].mean_ms, 3),
        "render_scale": params.render_scale,
        "cameras": cams,
    }


def _bare_ms(world: Any, cam: Any, mode: str, frames: int) -> float:
    """ms per frame of a bare ``mujoco.Renderer``: ``mode`` is rgb, depth or segmentation.
    Made and warmed up outside the timing, as the bridge's renderers are."""
    import mujoco

    renderer = mujoco.Renderer(world.model, height=cam.k.height, width=cam.k.width)
    try:
        if mode == "depth":
            renderer.enable_depth_rendering()
        elif mode == "segmentation":
            renderer.enable_segmentation_rendering()
        for _ in range(2):  # shader compile, texture upload
            renderer.update_scene(world.data, camera=cam.cam_id)
            renderer.render()
        t0 = time.perf_counter()
        for _ in range(frames):
            renderer.update_scene(world.data, camera=cam.cam_id)
            renderer.render()
        return (time.perf_counter() - t0) * 1e3 / frames
    finally:
        renderer.close()


def render_floor(bridge: SimSensorBridge, frames: int = FLOOR_FRAMES,
                 ) -> dict[str, tuple[float, float]]:
    """Per camera of the bridge, two floors in ms per frame, from a bare
    ``mujoco.Renderer`` on the same MJCF camera, render size, model and data:
    - the primary image of its modality alone (colour; depth for a depth camera);
    - the same outputs as the bridge's: a depth camera's depth plus the segmentation it
      needs (its own pixels and the background are dropped by geom), a colour camera's
      colour plus its segmentation on the share of frames that carry one."""
    out: dict[str, tuple[float, float]] = {}
    for cam in bridge.cameras:
        spec = cam.spec
        primary = _bare_ms(bridge.world, cam, "depth" if spec.modality == "depth" else "rgb",
                           frames)
        if spec.modality == "depth":
            share = 1.0
        elif spec.segmentation_topic:
            share = min(1.0, (spec.segmentation_rate_hz or spec.rate_hz) / spec.rate_hz)
        else:
            share = 0.0
        seg = _bare_ms(bridge.world, cam, "segmentation", frames) if share else 0.0
        out[spec.sensor] = (primary, primary + share * seg)
    return out


def _text(robot: str, scene: str, runs: list[dict[str, Any]]) -> str:
    lines = [f"bench sensors: {robot} in {scene}, bridge tick cost and per-camera rendering"]
    for r in runs:
        b = r["bridge_tick_ms"]
        lines.append(
            f"\nshadows {'on' if r['shadows'] else 'off'}: {r['ticks']} ticks, "
            f"{r['sim_s']:.2f} s sim in {r['wall_s']:.2f} s wall (rtf {r['rtf']}); "
            f"bridge tick mean {b['mean']:.2f} ms, p95 {b['p95']:.2f} ms, max {b['max']:.2f} ms; "
            f"mujoco_sim {r['mujoco_sim_ms_mean']:.2f} ms/tick"
        )
        lines.append(f"  {'camera':<18}{'modality':<10}{'size':<10}{'rate_hz':>8}{'frames':>8}"
                     f"{'ms/frame':>10}{'fps':>8}{'floor ms':>10}{'x floor':>9}"
                     f"{'same-out ms':>13}{'x same':>8}")
        for name, c in r["cameras"].items():
            fps = f"{c['fps_capacity']:.1f}" if c["fps_capacity"] else "-"
            over = f"{c['over_floor']:.2f}" if c["over_floor"] else "-"
            lines.append(f"  {name:<18}{c['modality']:<10}{c['size']:<10}{c['rate_hz']:>8g}"
                         f"{c['frames']:>8}{c['ms_per_frame']:>10.2f}{fps:>8}"
                         f"{c['floor_ms_per_frame']:>10.2f}{over:>9}"
                         f"{c['floor_same_outputs_ms']:>13.2f}{c['over_same_outputs'] or 0:>8.2f}")
    return "\n".join(lines)


def sensors_command(
    robot: Annotated[str, typer.Option(help="robot name under --robots-dir")] = "panda_mobile",
    duration: Annotated[float, typer.Option("--duration", min=0.1, max=600,
                                            help="simulated seconds per run")] = 2.0,
    shadows: Annotated[bool | None, typer.Option(
        "--shadows/--no-shadows", help="one setting only (default: both)")] = None,
    fmt: Annotated[str, typer.Option("--format", help="text or json")] = "text",
    scene: SceneOpt = None,
    robots_dir: RobotsDirOpt = None,
    scenes_dir: ScenesDirOpt = None,
) -> None:
    """Per-tick sensor-bridge cost and per-camera frame rates, with and without shadows."""
    if fmt not in ("text", "json"):
        raise typer.BadParameter("must be text or json", param_hint="--format")
    settings = [False, True] if shadows is None else [shadows]
    scene = scene or DEFAULT_SCENE
    chosen = robots_dir_default(robots_dir).path
    scenes = scenes_dir_default(scenes_dir, chosen)
    runs = [measure(sensor_plan(chosen, robot, s, scene), chosen, scenes, duration)
            for s in settings]
    if fmt == "json":
        typer.echo(json.dumps({"robot": robot, "scene": scene, "duration_s": duration,
                               "runs": runs},
                              indent=2, sort_keys=True))
    else:
        typer.echo(_text(robot, scene, runs))


def register(bench_app: typer.Typer) -> None:
    bench_app.command("sensors")(sensors_command)
