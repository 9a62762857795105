"""`openral bench run`: real-time factor of the README main run, serial, pipelined and
over DDS, in one bench run, and where the time goes.

The run is `openral run --robot panda_mobile --enable-octomap
--no-enable-octomap-kernel-check --enable-object-detector --recall mug`, stepped three
ways, interleaved per repeat so the three share the machine's conditions, each in-process
run in a fresh interpreter as `openral run` would be:

- serial: every component on the main loop (`--pipeline off`, the reference);
- pipelined: perception in a worker process, results one perception period later in sim
  time, rendering on one thread (`--pipeline on`, runtime/pipeline.py);
- dds: one process per component over Cyclone DDS, lockstep (runner/dds_run.py).

Per mode: the RTF over stepping (median, min, max; component construction and start-up
are not stepping), and per component the ms of step wall time per sim second of the
median run (a pipelined run's perception components are timed in the worker, on the
other core, so their sum exceeds the wall time: that is the point). Goals (issue 20), as
ratios of medians in the same bench run: pipelined / serial >= 1.5, dds / serial >= 1.0.

The render floor: the sensor bridge's ms per frame, per camera the README run renders
(the simulator and bridge of the same plan, the same readers, so the same renders),
against a bare ``mujoco.Renderer`` rendering the same camera at the same size in the
same process (bench/sensors.py): its primary image alone, and the same outputs (plus the
segmentation the bridge renders). Goal: bridge <= 1.2 x the floor. The machine's load
(os.getloadavg) before and after is printed: figures, not tests.
"""

from __future__ import annotations

import json
import os
import statistics
from pathlib import Path
from typing import Annotated, Any

import typer

from openral_cfg.commands.flags import RobotsDirOpt, ScenesDirOpt, SetOpt

GOAL_RTF = 3.0
GOAL_PIPELINED_OVER_SERIAL = 1.5
GOAL_DDS_OVER_SERIAL = 1.0
GOAL_OVER_FLOOR = 1.2
MODES = ("serial", "pipelined", "dds")
FLOOR_DURATION_S = 2.0


def _plan(robots_dir: Path | None, scenes_dir: Path | None, robot: str,
          sets: tuple[str, ...], pipeline: bool) -> tuple[Any, Any]:
    from openral_cfg.commands.flags import LaunchFlags
    from openral_cfg.compose import compile_robot

    # The README main run: these three flags are what is measured, so they are fixed.
    options = LaunchFlags.of(enable_octomap=True, enable_octomap_kernel_check=False,
                             enable_object_detector=True, sets=list(sets)
                             ).options(pipeline=pipeline)
    compiled = compile_robot(robot, robots_dir, options, scenes_dir=scenes_dir)
    if compiled.plan is None or compiled.scenes_dir is None:
        raise typer.BadParameter("; ".join(d.message for d in compiled.diagnostics),
                                 param_hint="--robot")
    return compiled.plan, compiled


def _one_run(mode: str, plan: Any, compiled: Any, duration: float) -> Any:
    """One run's report. The in-process modes run in a fresh interpreter each, as
    `openral run` does: the renderer's threads are fixed by the first GL context of a
    process (a pipelined run renders on one thread, runner/inprocess.py), so two modes in
    one process would share the first one's."""
    if mode == "dds":
        from openral_cfg.runner.dds_run import DdsRunSettings, run_dds

        outcome: Any = run_dds(plan, DdsRunSettings(
            robots_dir=compiled.robots_dir, scenes_dir=compiled.scenes_dir,
            duration_s=duration, recall="mug"))
        if outcome.report is None or outcome.exit_code != 0:
            raise typer.BadParameter(f"the dds run failed (exit {outcome.exit_code}): "
                                     + "; ".join(d.message for d in outcome.diagnostics))
        return outcome.report
    import subprocess
    import sys

    from openral_cfg.contracts.report import RunReport

    job = json.dumps({"plan": plan.model_dump(mode="json"), "duration": duration,
                      "robots_dir": str(compiled.robots_dir),
                      "scenes_dir": str(compiled.scenes_dir)})
    done = subprocess.run([sys.executable, "-c", "from openral_cfg.bench.run import "
                           "child_run; child_run()"], input=job, capture_output=True,
                          text=True, timeout=600, check=False)
    if done.returncode != 0:
        raise typer.BadParameter(f"the {mode} run failed (exit {done.returncode}): "
                                 f"{done.stderr.strip()[-2000:]}")
    return RunReport.model_validate_json(done.stdout)


def child_run() -> None:
    """One in-process run of the plan on stdin (``_one_run``); its report on stdout."""
    import sys

    os.environ.setdefault("MUJOCO_GL", "egl")
    from openral_cfg.compiler.plan import RuntimePlan
    from openral_cfg.runner.inprocess import RunSettings, run_plan

    job = json.loads(sys.stdin.read())
    outcome = run_plan(RuntimePlan.model_validate(job["plan"]), RunSettings(
        robots_dir=Path(job["robots_dir"]), scenes_dir=Path(job["scenes_dir"]),
        duration_s=float(job["duration"]), recall="mug"))
    if outcome.report is None or outcome.exit_code != 0:
        sys.stderr.write("; ".join(d.message for d in outcome.diagnostics) + "\n")
        raise SystemExit(outcome.exit_code or 1)
    sys.stdout.write(outcome.report.model_dump_json())


def _summary(runs: list[Any]) -> dict[str, Any]:
    rtfs = [r.timing.rtf for r in runs]
    # The median run, not the best: on a shared VM the spread is the honest part.
    median = sorted(runs, key=lambda r: r.timing.rtf)[len(runs) // 2]
    t = median.timing
    sim = max(t.sim_s, 1e-9)
    components = {
        name: {"mean_ms": c.mean_ms, "calls": c.calls,
               "ms_per_sim_s": round(c.total_ms / sim, 2),
               "share": round(c.total_ms / max(t.wall_s * 1e3, 1e-9), 3)}
        for name, c in sorted(t.components.items(), key=lambda kv: -kv[1].total_ms)
    }
    out: dict[str, Any] = {
        "rtf_median": statistics.median(rtfs), "rtf_min": min(rtfs), "rtf_max": max(rtfs),
        "rtf_all_runs": rtfs, "sim_s": t.sim_s, "wall_s": t.wall_s, "build_s": t.build_s,
        "components": components, "wall_ms_per_sim_s": round(t.wall_s * 1e3 / sim, 1),
        "recall_found": bool(median.recall and median.recall.found),
    }
    if t.pipeline_main_ms is not None:
        out["pipeline_main_ms_per_sim_s"] = round(t.pipeline_main_ms / sim, 2)
    if t.worker_render is not None and median.pipeline is not None:
        # The cameras the pipelined run rendered in its worker, timed there.
        out["worker_cameras"] = list(median.pipeline.worker_cameras)
        out["worker_render_ms_per_sim_s"] = round(t.worker_render.total_ms / sim, 2)
        out["worker_render_ms_per_frame"] = t.worker_render.mean_ms
    return out


def render_floor(plan: Any, compiled: Any, duration: float = FLOOR_DURATION_S
                 ) -> dict[str, Any]:
    """Per camera the README run renders: the bridge's ms per frame and the bare
    ``mujoco.Renderer`` floors (bench/sensors.py), on the plan's simulator and bridge
    with the plan's own camera readers."""
    from openral_cfg.bench.sensors import SIM_KINDS, measure

    readers = frozenset(t for n in plan.components if n.kind not in SIM_KINDS
                        for t in n.subscribes)
    cut = plan.model_copy(update={"components": tuple(
        n for n in plan.components if n.kind in SIM_KINDS)})
    measured = measure(cut, compiled.robots_dir, compiled.scenes_dir, duration, readers)
    cams = {name: c for name, c in measured["cameras"].items() if c["frames"]}
    return {"cameras": cams, "bridge_tick_ms": measured["bridge_tick_ms"]}


def run_bench(robots_dir: Path | None, scenes_dir: Path | None, robot: str, duration: float,
              repeats: int, sets: tuple[str, ...] = (), modes: tuple[str, ...] = MODES,
              floor: bool = True) -> dict[str, object]:
    os.environ.setdefault("MUJOCO_GL", "egl")
    plans = {m: _plan(robots_dir, scenes_dir, robot, sets, pipeline=m == "pipelined")
             for m in modes}
    load_before = os.getloadavg()
    runs: dict[str, list[Any]] = {m: [] for m in modes}
    for _ in range(repeats):
        for m in modes:  # interleaved: each mode sees the machine as the others do
            runs[m].append(_one_run(m, *plans[m], duration))
    load_after = os.getloadavg()
    summary = {m: _summary(runs[m]) for m in modes}
    out: dict[str, Any] = {
        "robot": robot, "duration_s": duration, "repeats": repeats, "cpus": os.cpu_count(),
        "load_before": [round(x, 2) for x in load_before],
        "load_after": [round(x, 2) for x in load_after],
        "goal_rtf": GOAL_RTF, "modes": summary,
    }
    if "pipelined" in modes:
        p = plans["pipelined"][0].pipeline
        out["pipeline_latency_s"] = p.latency_s if p is not None else None
    ratios: dict[str, Any] = {}
    if "serial" in summary:
        base = summary["serial"]["rtf_median"]
        for m, goal in (("pipelined", GOAL_PIPELINED_OVER_SERIAL),
                        ("dds", GOAL_DDS_OVER_SERIAL)):
            if m in summary and base:
                ratios[f"{m}_over_serial"] = {
                    "ratio": round(summary[m]["rtf_median"] / base, 3), "goal": goal}
    out["ratios"] = ratios
    if floor:
        plan, compiled = plans[modes[0]]
        out["render_floor"] = render_floor(plan, compiled)
        out["render_floor"]["goal_over_floor"] = GOAL_OVER_FLOOR
    # The fields of the single-mode bench this replaces (the serial run's).
    if "serial" in summary:
        s = summary["serial"]
        out.update(rtf=s["rtf_median"], rtf_all_runs=s["rtf_all_runs"], sim_s=s["sim_s"],
                   wall_s=s["wall_s"], build_s=s["build_s"], components=s["components"],
                   recall_found=s["recall_found"])
    return out


def _text(out: dict[str, Any]) -> list[str]:
    lb = ", ".join(f"{x:.2f}" for x in out["load_before"])
    la = ", ".join(f"{x:.2f}" for x in out["load_after"])
    modes: dict[str, Any] = out["modes"]
    lines = [f"README main run ({out['robot']}), {out['duration_s']:g} s sim x "
             f"{out['repeats']} repeats per mode, {out['cpus']} cpus; load average "
             f"(1, 5, 15 min) {lb} before, {la} after"]
    if out.get("pipeline_latency_s") is not None:
        lines.append(f"pipelined: perception in a worker process, results "
                     f"{out['pipeline_latency_s']:g} s later in sim time")
    lines.append(f"{'mode':<11}{'rtf median':>11}{'min':>7}{'max':>7}{'build s':>9}"
                 f"{'wall ms/sim s':>15}  mug  runs")
    for m, s in modes.items():
        runs = ", ".join(f"{r:.2f}" for r in s["rtf_all_runs"])
        lines.append(f"{m:<11}{s['rtf_median']:>11.2f}{s['rtf_min']:>7.2f}"
                     f"{s['rtf_max']:>7.2f}{s['build_s']:>9.2f}{s['wall_ms_per_sim_s']:>15.1f}"
                     f"  {'yes' if s['recall_found'] else 'NO ':<4} [{runs}]")
    for name, r in out["ratios"].items():
        verdict = "meets" if r["ratio"] >= r["goal"] else "below"
        lines.append(f"{name.replace('_over_', ' / ')}: {r['ratio']:.2f} ({verdict} the "
                     f"goal >= {r['goal']:g})")
    names = list(next(iter(modes.values()))["components"])
    lines.append("ms of step wall time per sim s (median run of each mode; pipelined "
                 "perception is timed in its worker):")
    lines.append(f"  {'component':<20}" + "".join(f"{m:>11}" for m in modes))
    for name in names:
        lines.append(f"  {name:<20}" + "".join(
            f"{s['components'].get(name, {}).get('ms_per_sim_s', 0.0):>11.1f}"
            for s in modes.values()))
    if "pipelined" in modes and "pipeline_main_ms_per_sim_s" in modes["pipelined"]:
        lines.append(f"  {'(main loop at stage)':<20}"
                     + "".join(f"{s.get('pipeline_main_ms_per_sim_s', 0.0):>11.1f}"
                               if m == "pipelined" else f"{'-':>11}"
                               for m, s in modes.items()))
    piped = modes.get("pipelined", {})
    if "worker_render_ms_per_sim_s" in piped:
        lines.append(f"  {'(worker render)':<20}" + "".join(
            f"{s.get('worker_render_ms_per_sim_s', 0.0):>11.1f}" if m == "pipelined"
            else f"{'-':>11}" for m, s in modes.items()))
        lines.append(f"  pipelined: {', '.join(piped['worker_cameras'])} rendered in the "
                     f"worker ({piped['worker_render_ms_per_frame']:.2f} ms per frame there); "
                     "sim_sensor_bridge above is the main loop's share")
    floor = out.get("render_floor")
    if floor:
        lines.append(f"render floor (sensor bridge per frame vs a bare mujoco.Renderer, same "
                     f"camera, size and process, every camera on one loop as in the serial "
                     f"run; goal <= {floor['goal_over_floor']:g}x):")
        lines.append(f"  {'camera':<16}{'modality':<9}{'size':<9}{'frames':>7}"
                     f"{'bridge ms':>11}{'floor ms':>10}{'x floor':>9}"
                     f"{'same-out ms':>13}{'x same':>8}")
        for name, c in floor["cameras"].items():
            lines.append(f"  {name:<16}{c['modality']:<9}{c['size']:<9}{c['frames']:>7}"
                         f"{c['ms_per_frame']:>11.2f}{c['floor_ms_per_frame']:>10.2f}"
                         f"{c['over_floor']:>9.2f}{c['floor_same_outputs_ms']:>13.2f}"
                         f"{c['over_same_outputs']:>8.2f}")
    return lines


def register(bench_app: typer.Typer) -> None:
    @bench_app.command("run")
    def bench_run(
        robots_dir: RobotsDirOpt = None,
        scenes_dir: ScenesDirOpt = None,
        sets: SetOpt = None,
        robot: Annotated[str, typer.Option("--robot")] = "panda_mobile",
        duration: Annotated[float, typer.Option("--duration", min=0.1)] = 4.0,
        repeats: Annotated[int, typer.Option("--repeats", min=1)] = 2,
        modes: Annotated[list[str] | None, typer.Option(
            "--mode", help="serial, pipelined, dds (repeatable; default: all three)")] = None,
        floor: Annotated[bool, typer.Option(
            "--floor/--no-floor", help="measure the render floor too")] = True,
        as_json: Annotated[bool, typer.Option("--json")] = False,
    ) -> None:
        """RTF of the README main run serial, pipelined and over DDS; per-component cost;
        the render floor."""
        chosen = tuple(modes or MODES)
        unknown = sorted(set(chosen) - set(MODES))
        if unknown:
            raise typer.BadParameter(f"unknown mode(s) {', '.join(unknown)}",
                                     param_hint="--mode")
        out = run_bench(robots_dir, scenes_dir, robot, duration, repeats, tuple(sets or ()),
                        modes=tuple(m for m in MODES if m in chosen), floor=floor)
        if as_json:
            typer.echo(json.dumps(out, indent=2, sort_keys=True))
            return
        typer.echo("\n".join(_text(out)))
