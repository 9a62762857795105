"""`openral bench grab`: the grab's success rate under detector noise, per object.

Each run is `openral run --robot panda_mobile --enable-octomap
--no-enable-octomap-kernel-check --enable-object-detector --grab LABEL` with
`--set object_detector.box_jitter_px=J --set object_detector.drop_probability=P` and its
own seed (optionally `--check-on --start clear`). Success is the report's (MuJoCo's):
lifted >= 5 cm, held 1 s, no forbidden contact, no E-stop. Goal: >= 9/10 for the mug.
"""

from __future__ import annotations

import json
import os
import statistics
from pathlib import Path
from typing import Annotated

import typer

from openral_cfg.commands.flags import RobotsDirOpt, ScenesDirOpt

GOAL = 0.9


def grab_bench(robots_dir: Path | None, scenes_dir: Path | None, labels: list[str], seeds: int,
               jitter_px: float, drop: float, check_on: bool,
               start: str | None) -> dict[str, object]:
    os.environ.setdefault("MUJOCO_GL", "egl")
    from openral_cfg.compose import compile_robot
    from openral_cfg.contracts.options import LaunchOptions, Override
    from openral_cfg.kinds import object_detector
    from openral_cfg.runner.inprocess import RunSettings, run_plan

    per_object: dict[str, dict[str, object]] = {}
    for label in labels:
        detector = object_detector.KIND.name
        overrides = [Override(component=detector, param="box_jitter_px", value=str(jitter_px))]
        if drop > 0:
            overrides.append(Override(component=detector, param="drop_probability",
                                      value=str(drop)))
        options = LaunchOptions(enable_octomap=True, enable_octomap_kernel_check=check_on,
                                enable_object_detector=True, grab=label, start=start,
                                overrides=tuple(overrides))
        compiled = compile_robot("panda_mobile", robots_dir, options, scenes_dir=scenes_dir)
        if compiled.plan is None or compiled.scenes_dir is None:
            raise typer.BadParameter("; ".join(d.message for d in compiled.diagnostics))
        runs = []
        for seed in range(seeds):
            settings = RunSettings(robots_dir=compiled.robots_dir,
                                   scenes_dir=compiled.scenes_dir,
                                   duration_s=60.0, seed=seed, recall=label)
            outcome = run_plan(compiled.plan, settings)
            report = outcome.report
            g = report.grab if report is not None else None
            runs.append({
                "seed": seed, "success": bool(g and g.success),
                "why": "" if g is None or g.success else "; ".join(g.failures)[:160],
                "time_to_grasp_s": g.time_to_grasp_s if g else None,
                "sim_s": report.timing.sim_s if report else None,
                "rtf": report.timing.rtf if report else None,
                "planning_ms": round(sum(p.planning_ms for p in g.phases), 1) if g else None,
            })
        ok = [r for r in runs if r["success"]]
        ttg = [float(r["time_to_grasp_s"]) for r in ok]  # type: ignore[arg-type]
        per_object[label] = {
            "successes": len(ok), "runs": len(runs),
            "time_to_grasp_s_median": round(statistics.median(ttg), 2) if ttg else None,
            "rtf_median": round(statistics.median(float(r["rtf"]) for r in runs  # type: ignore[arg-type]
                                                  if r["rtf"] is not None), 2),
            "planning_ms_median": round(statistics.median(
                float(r["planning_ms"]) for r in runs if r["planning_ms"] is not None), 1),  # type: ignore[arg-type]
            "failures": [f"seed {r['seed']}: {r['why']}" for r in runs if not r["success"]],
        }
    return {"jitter_px": jitter_px, "drop_probability": drop, "check_on": check_on,
            "start": start, "seeds": seeds, "goal": GOAL, "objects": per_object,
            "cpus": os.cpu_count()}


def register(bench_app: typer.Typer) -> None:
    @bench_app.command("grab")
    def bench_grab(
        robots_dir: RobotsDirOpt = None,
        scenes_dir: ScenesDirOpt = None,
        labels: Annotated[str, typer.Option("--objects", help="comma-separated labels")] = "mug",
        seeds: Annotated[int, typer.Option("--seeds", min=1, max=100)] = 10,
        jitter_px: Annotated[float, typer.Option("--jitter-px", min=0, max=50)] = 2.0,
        drop: Annotated[float, typer.Option("--drop", min=0, max=0.9)] = 0.1,
        check_on: Annotated[bool, typer.Option("--check-on/--check-off")] = False,
        start: Annotated[str | None, typer.Option("--start")] = None,
        as_json: Annotated[bool, typer.Option("--json")] = False,
    ) -> None:
        """Grab success over seeds with detector noise, per object."""
        out = grab_bench(robots_dir, scenes_dir,
                         [s.strip() for s in labels.split(",") if s.strip()], seeds,
                         jitter_px, drop, check_on, start)
        if as_json:
            typer.echo(json.dumps(out, indent=2, sort_keys=True))
            return
        typer.echo(f"grab, detector jitter {jitter_px} px, drop {drop}, voxel check "
                   f"{'on' if check_on else 'off'}, start {start or 'default'}, "
                   f"{seeds} seeds (goal >= {GOAL:.0%})")
        objects = out["objects"]
        assert isinstance(objects, dict)
        for label, o in objects.items():
            typer.echo(f"  {label:<8} {o['successes']}/{o['runs']}  time to grasp "
                       f"{o['time_to_grasp_s_median']} s sim  rtf {o['rtf_median']}  "
                       f"planning {o['planning_ms_median']} ms")
            for f in o["failures"]:
                typer.echo(f"      {f}")
