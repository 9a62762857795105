"""``--pipeline on`` resolved at compile time: which components the perception worker
steps, and at what latency their results reach the rest of the plan.

The stage is the plan's components whose kind is declared ``pipelined`` (the perception
kinds: they reach the world through topics only), contiguous in plan order. The latency
is ``--perception-latency`` (default: one period of the stage, so the worker has a whole
period to process a frame while the simulator renders the next) and must be a whole
number >= 1 of base ticks (OR456): a result computed from tick k's inputs is delivered
at tick k + L exactly, never when the wall clock allows.

The kernel is never weakened to make room for it. With its voxel check on, the grid it
judges against is older by L: just before the next grid arrives it is L + the grid's
period (+ the lag of its cloud when the cloud, octomap and voxel rates differ) old. If
that can exceed ``world_voxel_deadline_s`` the plan is refused (OR457), so the limit is
met by construction instead of discovered as rejected commands.

Rendering: a depth camera of the sensor bridge whose depth and points topics are read by
stage components only (``worker_cameras``) is rendered in the worker, from the kinematic
state the main loop ships (runtime/remote_render.py): the main loop is the critical path
and that render is a third of it. It needs the simulator's node (the worker composes its
own copy of the world from it).
"""

from __future__ import annotations

from fractions import Fraction

from openral_cfg import kinds
from openral_cfg.compiler.plan import ComponentNode, PipelinePlan
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.description.models import SensorSpec
from openral_cfg.diagnostics import Diagnostic, diag
from openral_cfg.kinds import mujoco_sim, octomap_server, sim_sensor_bridge, voxel_bridge
from openral_cfg.kinds.sim_sensor_bridge import SimSensorBridgeParams
from openral_cfg.safety.params import KernelPosture

TICK_TOLERANCE = 1e-9  # latency x base rate this close to an integer is that integer


def rate(node: ComponentNode) -> Fraction:
    """A node's rate as the executor counts it (runtime/executor.py: exact fractions)."""
    return Fraction(float(node.params["rate_hz"])).limit_denominator(1_000_000)


def stage_nodes(nodes: tuple[ComponentNode, ...] | list[ComponentNode]) -> list[ComponentNode]:
    pipelined = {k.name for k in kinds.KINDS if k.pipelined}
    return [n for n in nodes if n.kind in pipelined]


def pipeline_plan(nodes: list[ComponentNode], options: LaunchOptions, posture: KernelPosture,
                  cloud_source: SensorSpec | None, path: str
                  ) -> tuple[PipelinePlan | None, list[Diagnostic]]:
    """The resolved pipeline (None: off, or nothing to pipeline) and its refusals."""
    if not options.pipeline:
        return None, []
    stage = stage_nodes(nodes)
    if not stage:
        return None, []
    index = [nodes.index(n) for n in stage]
    if index != list(range(index[0], index[0] + len(index))):  # a kind order change
        return None, [diag("OR456", "the perception components are not contiguous in plan "
                           "order, so they cannot be one pipeline stage: "
                           + ", ".join(n.name for n in stage), path=path,
                           hint="run with --pipeline off")]
    base = max(rate(n) for n in nodes)
    stage_period = 1 / max(rate(n) for n in stage)
    latency = (Fraction(options.perception_latency_s).limit_denominator(1_000_000)
               if options.perception_latency_s is not None else stage_period)
    ticks = latency * base
    whole = round(ticks)
    if whole < 1 or abs(float(ticks) - whole) > TICK_TOLERANCE:
        return None, [diag(
            "OR456", f"--perception-latency {float(latency):g} s is {float(ticks):g} base "
            f"ticks of {float(1 / base):g} s (base rate {float(base):g} Hz); a pipelined "
            "result is delivered on a tick, so the latency must be a whole number >= 1 of "
            "them", path=path,
            hint=f"give a multiple of {float(1 / base):g} s, e.g. one perception period "
            f"{float(stage_period):g} s (the default), or --pipeline off")]
    age = kernel_grid_age(nodes, cloud_source, latency) if posture.world_voxel_enabled else None
    if age is not None and age > Fraction(posture.world_voxel_deadline_s) + TICK_TOLERANCE:
        return None, [diag(
            "OR457", f"with --perception-latency {float(latency):g} s the kernel's voxel grid "
            f"can be {float(age):g} s old (the latency plus the grid's period and lag) "
            f"before the next one arrives, past its world_voxel_deadline_s "
            f"{posture.world_voxel_deadline_s:g} s: every command would then be refused "
            "as stale", path=path,
            hint="declare a smaller latency, or run with --pipeline off; the kernel's "
            "deadline is never raised to make room for a pipeline")]
    return PipelinePlan(components=tuple(n.name for n in stage), latency_s=float(latency),
                        latency_ticks=int(whole), base_hz=float(base),
                        kernel_grid_age_max_s=None if age is None else float(age),
                        worker_cameras=worker_cameras(nodes, stage)), []


def worker_cameras(nodes: list[ComponentNode], stage: list[ComponentNode]) -> tuple[str, ...]:
    """The bridge's depth cameras the worker can render: some stage component reads the
    camera's depth or points topic and no other component reads either (a reader on the
    main loop needs the frame there, on the tick it is rendered)."""
    bridge = next((n for n in nodes if n.kind == sim_sensor_bridge.KIND.name), None)
    if bridge is None or not any(n.kind == mujoco_sim.KIND.name for n in nodes):
        return ()
    names = {n.name for n in stage}
    inside = {t for n in stage for t in n.subscribes}
    outside = {t for n in nodes if n.name not in names for t in n.subscribes}
    out = []
    for cam in bridge.typed(SimSensorBridgeParams).cameras:
        own = {t for t in (cam.depth_topic, cam.points_topic) if t is not None}
        if cam.modality == "depth" and own & inside and not own & outside:
            out.append(cam.sensor)
    return tuple(out)


def kernel_grid_age(nodes: list[ComponentNode], cloud_source: SensorSpec | None,
                    latency: Fraction) -> Fraction:
    """The oldest grid the kernel can hold: delivered L after it was made, replaced one
    voxel-bridge period later; its stamp is its newest cloud's, which lags the step that
    made it by up to a cloud or octomap period unless all three rates are one (then the
    cloud is rendered on the very tick it is inserted and lowered)."""
    def period(kind: str) -> Fraction:
        node = next((n for n in nodes if n.kind == kind), None)
        return 1 / rate(node) if node is not None else Fraction(0)

    voxel = period(voxel_bridge.KIND.name)
    octo = period(octomap_server.KIND.name)
    cloud = (1 / Fraction(float(cloud_source.rate_hz)).limit_denominator(1_000_000)
             if cloud_source is not None else Fraction(0))
    lag = Fraction(0) if cloud == octo == voxel else max(cloud, octo)
    return latency + voxel + lag
