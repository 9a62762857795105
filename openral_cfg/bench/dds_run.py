"""`openral bench dds-run`: the README main run in-process and over DDS, side by side.

Figures: start-up (in-process: building and starting the components; DDS: the first
process started -> the simulator's first /clock tick, i.e. 7 interpreters importing
MuJoCo/cyclonedds, building, and every subscription matched), stepping wall time and
the real-time factor over stepping, the ratio DDS RTF / in-process (serial) RTF of this
one bench run, and whether both runs found the mug. The DDS run is lockstep with run-ahead
(transport/lockstep.py): its RTF is bounded by the loop that feeds the simulator its
commands (simulator and render, task, kernel, three loopback hops a tick), with the
perception processes working beside it on the machine's other core; per process, the
stepping work, the time blocked in the lockstep's waits and CPU are listed (``--json``).
Loopback only, own domain (leased). Figures, not tests: report the machine's load.
"""

from __future__ import annotations

import json
import os
import tempfile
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
    with tempfile.TemporaryDirectory(prefix="openral-bench-dds-") as logs:
        dds = run_dds(plan, DdsRunSettings(robots_dir=compiled.robots_dir,
                                           scenes_dir=compiled.scenes_dir,
                                           duration_s=duration, recall="mug",
                                           log_dir=Path(logs)))
        dds_total = time.perf_counter() - t0
        per_process = _per_process(Path(logs))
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
                "mug_found": bool(b.recall and b.recall.found),
                "per_process": per_process},
        "rtf_ratio": round(b.timing.rtf / a.timing.rtf, 3) if a.timing.rtf else None,
    }


def _per_process(logs: Path) -> dict[str, dict[str, object]]:
    """Each process's stepping work, lockstep waits (and for whom), CPU while stepping,
    acknowledgements sent and wake-ups; the simulator's largest lead over each peer
    (ticks)."""
    out: dict[str, dict[str, object]] = {}
    for f in sorted(logs.glob("*.result.json")):
        r = json.loads(f.read_text())
        out[str(r.get("process"))] = {
            "ticks": r.get("ticks"), "work_s": round(float(r.get("work_s", 0.0)), 3),
            "wait_s": r.get("wait_s"), "waited_for_s": r.get("waited_for_s"),
            "stepping_cpu_s": r.get("stepping_cpu_s"),
            # lockstep acknowledgements it sent and the wake-ups of its waits
            "acks_sent": r.get("lockstep_sent"), "wakeups": r.get("lockstep_passes"),
            **({"lead_max": r["lead_max"]} if "lead_max" in r else {})}
    return out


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
    typer.echo(f"  dds rtf / in-process rtf: {result['rtf_ratio']}")
    for name, p in result["dds"]["per_process"].items():  # type: ignore[index]
        typer.echo(f"    {name:<16} work {p['work_s']:.2f} s, waits {p['wait_s'] or 0:.2f} s, "
                   f"cpu {p['stepping_cpu_s'] or 0:.2f} s, acks sent {p['acks_sent']}, "
                   f"wake-ups {p['wakeups']}")


def register(app: typer.Typer) -> None:
    app.command("dds-run")(dds_run_command)
