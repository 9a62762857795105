"""`openral bench grab`: the grab's success rate under detector noise, per object.

Each run is `openral run --robot panda_mobile --enable-octomap
--no-enable-octomap-kernel-check --enable-object-detector --grab LABEL` with
`--set object_detector.box_jitter_px=J --set object_detector.drop_probability=P` and its
own seed (optionally `--check-on --start clear`). Success is the report's (MuJoCo's):
lifted >= 5 cm, held 1 s, no forbidden contact, no E-stop. Goal: >= 9/10 for the mug.

`--placements N --seed S` (issue 17): each object instead at N seeded poses on the
scene's support surfaces, kept only where they clear the fixtures and the other objects
and lie within the arm's reach from a free base pose (bench/placements.py states the
rule); one run per placement in a copy of the scene with the object moved, the run's
seed S + its index. Per object: successes, failures by ``grab.cause_kind``, medians of
the time to grasp and the planning time, E-stops and forbidden contacts.
"""

from __future__ import annotations

import json
import os
import statistics
from collections import Counter
from pathlib import Path
from typing import Annotated, Any

import typer

from openral_cfg.commands.flags import RobotsDirOpt, ScenesDirOpt

GOAL = 0.9


def grab_bench(robots_dir: Path | None, scenes_dir: Path | None, labels: list[str], seeds: int,
               jitter_px: float, drop: float, check_on: bool,
               start: str | None) -> dict[str, object]:
    os.environ.setdefault("MUJOCO_GL", "egl")
    from openral_cfg.compose import compile_robot
    from openral_cfg.runner.inprocess import RunSettings, run_plan

    per_object: dict[str, dict[str, object]] = {}
    for label in labels:
        options = _options(label, jitter_px, drop, check_on, start)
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


def _options(label: str, jitter_px: float, drop: float, check_on: bool,
             start: str | None) -> Any:
    from openral_cfg.contracts.options import LaunchOptions, Override
    from openral_cfg.kinds import object_detector

    detector = object_detector.KIND.name
    overrides = [Override(component=detector, param="box_jitter_px", value=str(jitter_px))]
    if drop > 0:
        overrides.append(Override(component=detector, param="drop_probability", value=str(drop)))
    return LaunchOptions(enable_octomap=True, enable_octomap_kernel_check=check_on,
                         enable_object_detector=True, grab=label, start=start,
                         overrides=tuple(overrides))


def _median(values: list[float], digits: int) -> float | None:
    return round(statistics.median(values), digits) if values else None


def placement_bench(robots_dir: Path | None, scenes_dir: Path | None, labels: list[str],
                    placements: int, seed: int, jitter_px: float, drop: float,
                    check_on: bool, start: str | None,
                    on_run: Any = None) -> dict[str, object]:
    """Each label at ``placements`` seeded poses (bench/placements.py), one grab each."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    import tempfile
    import zlib

    from openral_cfg.bench import placements as pl
    from openral_cfg.compose import compile_robot
    from openral_cfg.description.scene import load_scene, scene_path
    from openral_cfg.kinds.mujoco_sim import MujocoSimParams
    from openral_cfg.runner.inprocess import RunSettings, run_plan
    from openral_cfg.runner.report import unmet_goal

    per_object: dict[str, dict[str, object]] = {}
    for label in labels:
        options = _options(label, jitter_px, drop, check_on, start)
        compiled = compile_robot("panda_mobile", robots_dir, options, scenes_dir=scenes_dir)
        if compiled.plan is None or compiled.scenes_dir is None:
            raise typer.BadParameter("; ".join(d.message for d in compiled.diagnostics))
        sim = compiled.plan.component("mujoco_sim")
        assert sim is not None
        scene_name = sim.typed(MujocoSimParams).scene
        assert scene_name is not None
        scene = load_scene(scene_path(compiled.scenes_dir, scene_name))
        body = next((o.body for o in scene.objects if o.label == label), None)
        if body is None:
            raise typer.BadParameter(f"scene {scene_name} has no object {label!r}")
        checker = pl.Checker(pl.load_layout(scene_path(compiled.scenes_dir, scene_name)),
                             pl.ReachModel.from_plan(compiled.plan, compiled.robots_dir,
                                                     compiled.scenes_dir))
        # Each label its own stream: adding an object never moves another's placements.
        sampled = pl.sample(checker, label, placements, [seed, zlib.crc32(label.encode())])
        runs = []
        with tempfile.TemporaryDirectory(prefix="openral-placements-") as tmp:
            for i, place in enumerate(sampled.kept):
                moved = pl.write_scene(compiled.scenes_dir, Path(tmp) / f"p{i}", scene_name,
                                       body, place)
                one = compile_robot("panda_mobile", compiled.robots_dir, options,
                                    scenes_dir=moved)
                row: dict[str, Any] = {"placement": i, **pl.json_of(place), "seed": seed + i}
                if one.plan is None:
                    row.update(success=False, cause_kind="compile",
                               why="; ".join(d.message for d in one.diagnostics)[:200])
                    runs.append(row)
                    continue
                outcome = run_plan(one.plan, RunSettings(
                    robots_dir=one.robots_dir, scenes_dir=moved, duration_s=60.0,
                    seed=seed + i, recall=label))
                report = outcome.report
                g = report.grab if report is not None else None
                fault = report is None or report.fault is not None or g is None
                row.update({
                    # What `openral run` would exit with: 4 for a run that completed
                    # without doing what it was asked (commands/run.py).
                    "success": bool(g and g.success),
                    "exit_code": 4 if outcome.exit_code == 0 and report is not None
                    and unmet_goal(report) is not None else outcome.exit_code,
                    "cause_kind": "fault" if fault and not (g and g.success)
                    else (g.cause_kind if g else None),
                    "why": "" if g is not None and g.success else
                    ("; ".join(g.failures) if g else "; ".join(
                        d.message for d in outcome.diagnostics))[:200],
                    "estop": bool(g and g.kernel_estop),
                    "forbidden_contacts": sum(not c.allowed for c in g.contacts) if g else 0,
                    "time_to_grasp_s": g.time_to_grasp_s if g else None,
                    "planning_ms": round(sum(p.planning_ms for p in g.phases), 1) if g else None,
                    "sim_s": report.timing.sim_s if report else None,
                })
                runs.append(row)
                if on_run is not None:
                    on_run(label, row)
        ok = [r for r in runs if r["success"]]
        by_support: dict[str, list[int]] = {}
        for r in runs:
            by_support.setdefault(r["support"], [0, 0])
            by_support[r["support"]][0] += int(r["success"])
            by_support[r["support"]][1] += 1
        per_object[label] = {
            "successes": len(ok), "runs": len(runs), "placements_asked": placements,
            "draws": sampled.draws, "rejected": dict(sorted(sampled.rejected.items())),
            "causes": dict(sorted(Counter(str(r["cause_kind"]) for r in runs
                                          if not r["success"]).items())),
            "by_support": {k: f"{v[0]}/{v[1]}" for k, v in sorted(by_support.items())},
            "time_to_grasp_s_median": _median([float(r["time_to_grasp_s"]) for r in ok], 2),
            # Over the runs that planned: a run that never found its object has 0 ms.
            "planning_ms_median": _median([float(r["planning_ms"]) for r in runs
                                           if r["planning_ms"]], 1),
            "estops": sum(bool(r.get("estop")) for r in runs),
            "forbidden_contacts": sum(int(r.get("forbidden_contacts", 0)) for r in runs),
            "runs_detail": runs,
        }
    return {"mode": "placements", "placements": placements, "seed": seed,
            "jitter_px": jitter_px, "drop_probability": drop, "check_on": check_on,
            "start": start, "objects": per_object, "cpus": os.cpu_count()}


def print_placements(out: dict[str, Any]) -> None:
    typer.echo(f"grab at placements, {out['placements']} per object, seed {out['seed']}, "
               f"detector jitter {out['jitter_px']} px, drop {out['drop_probability']}, "
               f"voxel check {'on' if out['check_on'] else 'off'}, "
               f"start {out['start'] or 'default'}")
    for label, o in out["objects"].items():
        causes = ", ".join(f"{k} {v}" for k, v in o["causes"].items()) or "none"
        rejected = ", ".join(f"{k} {v}" for k, v in o["rejected"].items()) or "none"
        short = "" if o["runs"] == o["placements_asked"] else \
            f" (only {o['runs']} of {o['placements_asked']} kept)"
        typer.echo(f"  {label:<8} {o['successes']}/{o['runs']}{short}  failures: {causes}  "
                   f"time to grasp {o['time_to_grasp_s_median']} s sim  planning "
                   f"{o['planning_ms_median']} ms  E-stops {o['estops']}  forbidden "
                   f"contacts {o['forbidden_contacts']}")
        typer.echo("      by support: " + ", ".join(f"{k} {v}" for k, v in
                                                  o["by_support"].items()))
        typer.echo(f"      draws {o['draws']}, rejected: {rejected}")
        for r in o["runs_detail"]:
            if not r["success"]:
                typer.echo(f"      placement {r['placement']} ({r['support']} "
                           f"{r['x']:.3f}, {r['y']:.3f}, yaw {r['yaw_deg']:.0f} deg): "
                           f"{r['cause_kind']}: {r['why'][:140]}")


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
        placements: Annotated[int, typer.Option(
            "--placements", min=0, max=200,
            help="N > 0: each object at N seeded poses on the scene's support surfaces "
                 "(bench/placements.py) instead of --seeds runs at its home place")] = 0,
        seed: Annotated[int, typer.Option("--seed", min=0,
                                          help="the placements' seed")] = 0,
        as_json: Annotated[bool, typer.Option("--json")] = False,
    ) -> None:
        """Grab success over seeds with detector noise, per object (or at --placements)."""
        names = [s.strip() for s in labels.split(",") if s.strip()]
        if placements > 0:
            def progress(label: str, row: dict[str, Any]) -> None:  # stderr: --json stays clean
                typer.echo(f"{label} placement {row['placement']} on {row['support']}: "
                           f"{'lifted' if row['success'] else row['cause_kind']}", err=True)

            out_p = placement_bench(robots_dir, scenes_dir, names, placements, seed,
                                    jitter_px, drop, check_on, start, on_run=progress)
            if as_json:
                typer.echo(json.dumps(out_p, indent=2, sort_keys=True))
            else:
                print_placements(out_p)
            return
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
