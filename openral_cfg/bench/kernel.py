"""`openral bench kernel`: the safety kernel's voxel check per tick.

Workload: the robot's capsules (7 on panda_mobile) at its home pose against a dense
262,144-cell grid (64³ at 5 cm, in base_link, the voxel bridge's box) holding a kitchen-
like scene: floor, a counter slab and wall in front of the arm, and random clutter. The
counter is placed just outside the capsules' reach so no capsule trips early: every
capsule's whole AABB slice is visited, which is the worst case for a clear tick.
Two figures: the bare ``capsules_vs_grid`` call, and a whole kernel tick (FK, self
check, voxel check at the measured state plus one command, forwarding).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from openral_cfg import topics as T
from openral_cfg.commands.flags import RobotsDirOpt
from openral_cfg.compiler.plan import RuntimePlan
from openral_cfg.components.safety_kernel import SafetyKernel
from openral_cfg.compose import compile_robot
from openral_cfg.contracts.messages import (
    JointCommand,
    JointState,
    TFMessage,
    TransformStamped,
    VoxelGrid,
)
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.kinds import safety_kernel as kernel_kind
from openral_cfg.model.collision import capsules_vs_grid
from openral_cfg.model.kinematics import CapsuleSet, KinematicTree
from openral_cfg.runtime.bus import Bus
from openral_cfg.runtime.component import RuntimeContext
from openral_cfg.safety.params import SafetyKernelParams
from openral_cfg.safety.verification import PlanVerification

GRID_SHAPE = (64, 64, 64)
RESOLUTION = 0.05
ORIGIN = np.array([-0.4, -1.6, -0.1])


def kitchen_like_grid(seed: int = 0) -> np.ndarray:
    occ = np.zeros(GRID_SHAPE, dtype=np.uint8)
    rng = np.random.default_rng(seed)
    axes = zip(ORIGIN, GRID_SHAPE, strict=True)
    centres = [o + (np.arange(n) + 0.5) * RESOLUTION for o, n in axes]
    x, y, z = np.meshgrid(*centres, indexing="ij")
    occ[z < 0.0] = 1  # floor
    occ[(x > 0.62) & (x < 1.2) & (z > 0.80) & (z < 0.90)] = 1  # counter top
    occ[(x > 1.2) & (x < 1.3)] = 1  # wall behind it
    occ |= (rng.random(GRID_SHAPE) < 0.02).astype(np.uint8)  # clutter
    # Keep clutter out of the arm's own space so the clear case stays clear.
    occ[(x > -0.3) & (x < 0.6) & (np.abs(y) < 0.5) & (z > 0.3)] = 0
    return occ


def kernel_plan(robots_dir: Path | None, robot: str) -> RuntimePlan:
    compiled = compile_robot(robot, robots_dir, LaunchOptions(enable_octomap=True))
    if compiled.plan is None:
        raise typer.BadParameter(f"{robot} does not compile", param_hint="--robot")
    return compiled.plan


def kernel_params(robots_dir: Path | None, robot: str) -> SafetyKernelParams:
    node = kernel_plan(robots_dir, robot).component(kernel_kind.KIND.name)
    assert node is not None
    return node.typed(SafetyKernelParams)


def home_vector(tree: KinematicTree, home: dict[str, float]) -> np.ndarray:
    q = np.zeros(len(tree.movable_names))
    for name, value in home.items():
        col = tree.column(name)
        if col is not None:
            q[col] = value
    return q


def _stats(samples_ms: list[float]) -> dict[str, float]:
    a = np.array(samples_ms)
    return {"median_ms": float(np.median(a)), "p99_ms": float(np.percentile(a, 99)),
            "max_ms": float(a.max()), "mean_ms": float(a.mean())}


def run_bench(robots_dir: Path | None, robot: str, iterations: int) -> dict[str, object]:

    plan = kernel_plan(robots_dir, robot)
    node = plan.component(kernel_kind.KIND.name)
    assert node is not None
    params = node.typed(SafetyKernelParams)
    tree = KinematicTree(params.joints, params.base_frame)
    caps = CapsuleSet(params.collision_geometry, tree)
    home = {j.name: 0.0 for j in params.joints if j.movable}
    home.update({"panda_joint2": -0.785, "panda_joint4": -2.356, "panda_joint6": 1.571,
                 "panda_joint7": 0.785})
    q = home_vector(tree, home)
    start, end = (s[0] for s in caps.segments(tree.link_poses(q)))
    occ = kitchen_like_grid()
    margin = params.posture.world_voxel_margin_m

    bare: list[float] = []
    for _ in range(iterations):
        t0 = time.perf_counter()
        hit = capsules_vs_grid(start, end, caps.radius, occ, ORIGIN, RESOLUTION, margin)
        bare.append((time.perf_counter() - t0) * 1e3)

    # Worst case for the arithmetic: every cell occupied, so each capsule's whole AABB
    # slice comes back from nonzero() and is measured (the check then reports a hit).
    full = np.ones(GRID_SHAPE, dtype=np.uint8)
    dense: list[float] = []
    for _ in range(iterations):
        t0 = time.perf_counter()
        capsules_vs_grid(start, end, caps.radius, full, ORIGIN, RESOLUTION, margin)
        dense.append((time.perf_counter() - t0) * 1e3)

    bus = Bus()
    # A base standing at the map origin: the kernel moves base_link grids through TF.
    bus.publish(T.TF_STATIC, TFMessage(stamp=0.0, transforms=(
        TransformStamped(0.0, params.map_frame, params.base_frame, np.eye(4)),)))
    from openral_cfg.resources import robots_dir_for_plan
    from openral_cfg.trust import verify_for_run

    token = verify_for_run(plan, robots_dir_for_plan(robots_dir,
                                                     plan.robot.robots_dir_origin).path)
    assert isinstance(token, PlanVerification), token
    ctx = RuntimeContext(bus=bus, seed=0, robots_dir=Path("."), scenes_dir=Path("."),
                         plan_hash=plan.plan_hash, verification=token)
    kernel = SafetyKernel(node, ctx)
    kernel.start()
    names = tree.movable_names
    grid = VoxelGrid(stamp=0.0, frame_id=params.base_frame, origin=ORIGIN,
                     resolution=RESOLUTION, size=GRID_SHAPE, occupancy=occ)
    tick: list[float] = []
    for k in range(iterations):
        t = k / params.rate_hz
        bus.publish(params.joint_states_topic,
                    JointState(stamp=t, names=names, positions=q, velocities=np.zeros_like(q)))
        bus.publish(params.voxels_topic or T.WORLD_VOXELS,
                    VoxelGrid(**{**grid.__dict__, "stamp": t}))
        bus.publish(params.command_in_topic,
                    JointCommand(stamp=t, names=names, positions=q, source="bench"))
        t0 = time.perf_counter()
        kernel.step(t)
        tick.append((time.perf_counter() - t0) * 1e3)
    return {
        "robot": robot,
        "capsules": len(caps),
        "grid_cells": int(occ.size),
        "occupied_cells": int(occ.sum()),
        "resolution_m": RESOLUTION,
        # Every tick forwarded: a rejected command (no grid, no TF) would time nothing.
        "clear": hit is None and kernel.estop is None and kernel.accepted == iterations,
        "accepted": kernel.accepted,
        "voxel_check": _stats(bare),
        "voxel_check_all_occupied": _stats(dense),
        "kernel_tick": _stats(tick),
        "goal_ms": 0.5,
    }


def register(bench_app: typer.Typer) -> None:
    @bench_app.command("kernel")
    def bench_kernel(
        robots_dir: RobotsDirOpt = None,
        robot: Annotated[str, typer.Option("--robot")] = "panda_mobile",
        iterations: Annotated[int, typer.Option("--iterations", min=10)] = 2000,
        as_json: Annotated[bool, typer.Option("--json")] = False,
    ) -> None:
        """Voxel check per kernel tick: capsules vs a 262,144-cell grid (goal <= 0.5 ms)."""
        out = run_bench(robots_dir, robot, iterations)
        if as_json:
            typer.echo(json.dumps(out, indent=2, sort_keys=True))
            return
        v, d, k = out["voxel_check"], out["voxel_check_all_occupied"], out["kernel_tick"]
        assert isinstance(v, dict) and isinstance(d, dict) and isinstance(k, dict)
        typer.echo(f"{out['capsules']} capsules vs {out['grid_cells']} cells "
                   f"({out['occupied_cells']} occupied, {RESOLUTION} m), clear={out['clear']}")
        typer.echo(f"voxel check : median {v['median_ms']:.3f} ms  p99 {v['p99_ms']:.3f} ms  "
                   f"max {v['max_ms']:.3f} ms  (goal <= 0.5 ms)")
        typer.echo(f"all occupied: median {d['median_ms']:.3f} ms  p99 {d['p99_ms']:.3f} ms  "
                   f"max {d['max_ms']:.3f} ms  (every AABB cell visited)")
        typer.echo(f"kernel tick : median {k['median_ms']:.3f} ms  p99 {k['p99_ms']:.3f} ms  "
                   f"max {k['max_ms']:.3f} ms  (FK + self + voxel x2 + forward)")
