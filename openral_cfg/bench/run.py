"""`openral bench run`: real-time factor of the README main run and where the time goes.

The run is `openral run --robot panda_mobile --enable-octomap
--no-enable-octomap-kernel-check --enable-object-detector --recall mug` (goal: >= 3 sim
seconds per wall second on a 2-core machine). Component construction (model
composition, renderer contexts) is timed separately from stepping; the RTF is over
stepping only, as in the run report.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Annotated

import typer

from openral_cfg.commands.flags import RobotsDirOpt, ScenesDirOpt, SetOpt

GOAL_RTF = 3.0


def run_bench(robots_dir: Path | None, scenes_dir: Path | None, robot: str, duration: float,
              repeats: int, sets: tuple[str, ...] = ()) -> dict[str, object]:
    os.environ.setdefault("MUJOCO_GL", "egl")
    from openral_cfg.commands.flags import LaunchFlags
    from openral_cfg.compose import compile_robot
    from openral_cfg.runner.inprocess import RunSettings, run_plan

    # The README main run: these three flags are what is measured, so they are fixed.
    options = LaunchFlags.of(enable_octomap=True, enable_octomap_kernel_check=False,
                             enable_object_detector=True, sets=list(sets)).options()
    compiled = compile_robot(robot, robots_dir, options, scenes_dir=scenes_dir)
    plan = compiled.plan
    if plan is None or compiled.scenes_dir is None:
        raise typer.BadParameter("; ".join(d.message for d in compiled.diagnostics),
                                 param_hint="--robot")
    settings = RunSettings(robots_dir=compiled.robots_dir, scenes_dir=compiled.scenes_dir,
                           duration_s=duration, recall="mug")
    runs = []
    for _ in range(repeats):
        outcome = run_plan(plan, settings)
        if outcome.report is None:
            raise typer.BadParameter("; ".join(d.message for d in outcome.diagnostics))
        runs.append(outcome.report)
    # The median run, not the best: on a shared VM the spread is the honest part.
    median = sorted(runs, key=lambda r: r.timing.rtf)[len(runs) // 2]
    t = median.timing
    components = {
        name: {"mean_ms": c.mean_ms, "calls": c.calls,
               "ms_per_sim_s": round(c.total_ms / max(t.sim_s, 1e-9), 2),
               "share": round(c.total_ms / max(t.wall_s * 1e3, 1e-9), 3)}
        for name, c in sorted(t.components.items(), key=lambda kv: -kv[1].total_ms)
    }
    return {
        "robot": robot, "sim_s": t.sim_s, "wall_s": t.wall_s, "build_s": t.build_s,
        "rtf": t.rtf, "rtf_all_runs": [r.timing.rtf for r in runs], "goal_rtf": GOAL_RTF,
        "cpus": os.cpu_count(), "components": components,
        "kernel_check_ms_mean": median.kernel.check_ms_mean,
        "recall_found": bool(median.recall and median.recall.found),
    }


def register(bench_app: typer.Typer) -> None:
    @bench_app.command("run")
    def bench_run(
        robots_dir: RobotsDirOpt = None,
        scenes_dir: ScenesDirOpt = None,
        sets: SetOpt = None,
        robot: Annotated[str, typer.Option("--robot")] = "panda_mobile",
        duration: Annotated[float, typer.Option("--duration", min=0.1)] = 4.0,
        repeats: Annotated[int, typer.Option("--repeats", min=1)] = 2,
        as_json: Annotated[bool, typer.Option("--json")] = False,
    ) -> None:
        """Real-time factor of the README main run, plus per-component cost."""
        out = run_bench(robots_dir, scenes_dir, robot, duration, repeats, tuple(sets or ()))
        if as_json:
            typer.echo(json.dumps(out, indent=2, sort_keys=True))
            return
        typer.echo(f"{out['robot']}: {out['sim_s']:.2f} s sim in {out['wall_s']:.2f} s wall "
                   f"-> rtf {out['rtf']:.2f} (goal >= {GOAL_RTF}; runs {out['rtf_all_runs']}; "
                   f"build {out['build_s']:.2f} s; {out['cpus']} cpus)")
        comps = out["components"]
        assert isinstance(comps, dict)
        typer.echo(f"{'component':<20}{'ms/step':>10}{'steps':>8}{'ms/sim s':>10}{'share':>8}")
        for name, c in comps.items():
            typer.echo(f"{name:<20}{c['mean_ms']:>10.3f}{c['calls']:>8}"
                       f"{c['ms_per_sim_s']:>10.1f}{c['share']:>8.1%}")
