"""`openral bench dds-run`: the README main run in-process and over DDS, side by side.

Figures: start-up (in-process: building and starting the components; DDS: the first
process started -> the simulator's first /clock tick, i.e. 7 interpreters importing
MuJoCo/cyclonedds, building, and every subscription matched), stepping wall time and
the real-time factor over stepping, and whether both runs found the mug. The DDS run is
lockstep (runtime/lockstep.py), so its RTF is bounded by the sum of each tick's
per-process work plus one loopback hop per process, not by the slowest process alone.
Loopback only, own domain (leased). Figures, not tests: report the machine's load.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Annotated

import typer

from openral_cfg.commands.flags import RobotsDirOpt, ScenesDirOpt


def dds_run_bench(robots_dir: Path | None, scenes_dir: Path | None, duration: float
                  ) -> dict[str, object]:
    os.environ.setdefault("MUJOCO_GL", "egl")
    from openral_cfg.commands.flags import LaunchFlags
    from openral_cfg.compose import compile_robot
    from openral_cfg.runner.dds_run import DdsRunSettings, run_dds
    from openral_cfg.runner.inprocess import RunSettings, run_plan

    options = LaunchFlags.of(enable_octomap=True, enable_octomap_kernel_check=False,
                             enable_object_detector=True).options()
    compiled = compile_robot("panda_mobile", robots_dir, options, scenes_dir=scenes_dir)
    plan = compiled.plan
    if plan is None or compiled.scenes_dir is None:
        raise typer.BadParameter("; ".join(d.message for d in compiled.diagnostics))
    t0 = time.perf_counter()
    inproc = run_plan(plan, RunSettings(robots_dir=compiled.robots_dir,
                                        scenes_dir=compiled.scenes_dir, duration_s=duration,
                                        recall="mug"))
    inproc_total = time.perf_counter() - t0
    t0 = time.perf_counter()
    dds = run_dds(plan, DdsRunSettings(robots_dir=compiled.robots_dir,
                                       scenes_dir=compiled.scenes_dir, duration_s=duration,
                                       recall="mug"))
    dds_total = time.perf_counter() - t0
    if inproc.report is None or dds.report is None:
        raise typer.BadParameter("a run produced no report")
    a, b = inproc.report, dds.report
    return {
        "duration_s": duration, "cpus": os.cpu_count(), "load": os.getloadavg(),
        "inprocess": {"startup_s": a.timing.build_s, "stepping_wall_s": a.timing.wall_s,
                      "rtf": a.timing.rtf, "total_wall_s": round(inproc_total, 3),
                      "mug_found": bool(a.recall and a.recall.found)},
        "dds": {"startup_s": b.dds.startup_s if b.dds else None,
                "stepping_wall_s": b.timing.wall_s, "rtf": b.timing.rtf,
                "total_wall_s": round(dds_total, 3), "processes": len(b.dds.processes)
                if b.dds else 0, "exit_code": dds.exit_code,
                "mug_found": bool(b.recall and b.recall.found)},
    }


def dds_run_command(
    duration: Annotated[float, typer.Option("--duration", min=0.5, max=60.0)] = 4.0,
    robots_dir: RobotsDirOpt = None,
    scenes_dir: ScenesDirOpt = None,
    as_json: Annotated[bool, typer.Option("--json", help="print JSON")] = False,
) -> None:
    """Start-up time and real-time factor of the README main run, in-process vs DDS."""
    result = dds_run_bench(robots_dir, scenes_dir, duration)
    if as_json:
        typer.echo(json.dumps(result, indent=2))
        return
    load = ", ".join(f"{x:.2f}" for x in result["load"])  # type: ignore[attr-defined]
    typer.echo(f"README main run, {duration:g} s sim, {result['cpus']} CPUs, load {load}")
    for name in ("inprocess", "dds"):
        r = result[name]
        typer.echo(f"  {name:<9} start-up {r['startup_s']:.2f} s, stepping "  # type: ignore[index]
                   f"{r['stepping_wall_s']:.2f} s wall, rtf {r['rtf']:.2f}, "  # type: ignore[index]
                   f"mug found: {r['mug_found']}")  # type: ignore[index]


def register(app: typer.Typer) -> None:
    app.command("dds-run")(dds_run_command)
