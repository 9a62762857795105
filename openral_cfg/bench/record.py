"""`openral bench record`: what `--record` costs on the README main run.

The run is `openral run --robot panda_mobile --enable-octomap
--no-enable-octomap-kernel-check --enable-object-detector --recall mug` at default
settings (4 s sim), repeated with and without `--record` in alternation (so load drift
on a shared machine hits both alike). Two figures, medians over the repeats:

- end to end: `run_plan` from start to finish (recorder start, build, stepping, bag
  finish), the wall time a user waits;
- stepping: the run report's `timing.wall_s` (what the RTF is computed from).

Goal: end to end with recording <= 1.20 x without.
"""

from __future__ import annotations

import json
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path
from typing import Annotated

import typer

from openral_cfg.contracts.options import LaunchOptions

GOAL_RATIO = 1.20


def run_bench(robots_dir: Path, scenes_dir: Path, robot: str, duration: float,
              repeats: int) -> dict[str, object]:
    os.environ.setdefault("MUJOCO_GL", "egl")
    from openral_cfg.compose import compile_robot
    from openral_cfg.runner.inprocess import RunSettings, run_plan

    options = LaunchOptions(enable_octomap=True, enable_octomap_kernel_check=False,
                            enable_object_detector=True)
    compiled = compile_robot(robot, robots_dir, options)
    plan = compiled.plan
    if plan is None:
        raise typer.BadParameter("; ".join(d.message for d in compiled.diagnostics),
                                 param_hint="--robot")
    base = RunSettings(robots_dir=compiled.robots_dir, scenes_dir=scenes_dir,
                       duration_s=duration, recall="mug")
    tmp = Path(tempfile.mkdtemp(prefix="openral-bench-record-"))
    plain: dict[str, list[float]] = {"total": [], "stepping": []}
    recorded: dict[str, list[float]] = {"total": [], "stepping": []}
    bag_bytes = messages = 0
    try:
        # One warm-up of each (imports, rosbags' typestore, caches), not counted.
        for i in range(repeats + 1):
            for with_bag in (False, True):
                bag = tmp / f"run{i}" if with_bag else None
                settings = RunSettings(**{**base.__dict__, "record": bag})
                t0 = time.perf_counter()
                out = run_plan(plan, settings)
                total = time.perf_counter() - t0
                if out.report is None:
                    raise typer.BadParameter("; ".join(d.message for d in out.diagnostics))
                if i == 0:
                    continue
                into = recorded if with_bag else plain
                into["total"].append(total)
                into["stepping"].append(out.report.timing.wall_s)
                if out.report.recording is not None:
                    bag_bytes = out.report.recording.size_bytes
                    messages = sum(out.report.recording.messages.values())
                if bag is not None:
                    shutil.rmtree(bag, ignore_errors=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    med = {k: {name: statistics.median(v) for name, v in d.items()}
           for k, d in (("plain", plain), ("recorded", recorded))}
    ratio_total = med["recorded"]["total"] / med["plain"]["total"]
    ratio_step = med["recorded"]["stepping"] / med["plain"]["stepping"]
    return {
        "robot": robot, "duration_s": duration, "repeats": repeats,
        "plain_s": med["plain"], "recorded_s": med["recorded"],
        "all_runs": {"plain": plain, "recorded": recorded},
        "overhead_total": round(ratio_total - 1.0, 3),
        "overhead_stepping": round(ratio_step - 1.0, 3),
        "goal_overhead": round(GOAL_RATIO - 1.0, 2),
        "bag_bytes": bag_bytes, "bag_messages": messages,
        "cpus": os.cpu_count(), "load": os.getloadavg(),
    }


def register(bench_app: typer.Typer) -> None:
    @bench_app.command("record")
    def bench_record(
        robots_dir: Annotated[Path, typer.Option("--robots-dir")] = Path("robots"),
        scenes_dir: Annotated[Path, typer.Option("--scenes-dir")] = Path("scenes"),
        robot: Annotated[str, typer.Option("--robot")] = "panda_mobile",
        duration: Annotated[float, typer.Option("--duration", min=0.1)] = 4.0,
        repeats: Annotated[int, typer.Option("--repeats", min=1)] = 5,
        as_json: Annotated[bool, typer.Option("--json")] = False,
    ) -> None:
        """Wall time of the README main run with and without --record (goal <= +20 %)."""
        out = run_bench(robots_dir, scenes_dir, robot, duration, repeats)
        if as_json:
            typer.echo(json.dumps(out, indent=2, sort_keys=True))
            return
        p, r = out["plain_s"], out["recorded_s"]
        assert isinstance(p, dict) and isinstance(r, dict)
        typer.echo(f"end to end: {p['total']:.3f} s plain, {r['total']:.3f} s recorded "
                   f"({out['overhead_total']:+.1%}; goal <= +{out['goal_overhead']:.0%})")
        typer.echo(f"stepping  : {p['stepping']:.3f} s plain, {r['stepping']:.3f} s recorded "
                   f"({out['overhead_stepping']:+.1%})")
        typer.echo(f"bag: {out['bag_messages']} messages, {out['bag_bytes'] / 1e6:.1f} MB; "
                   f"medians of {out['repeats']} runs each; load {out['load']}")
