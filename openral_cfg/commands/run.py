"""`openral run [PLAN_FILE] --robot NAME ...`: run a plan's components on MuJoCo.

Either a plan file (validated OR503, hash OR501, posture OR502; nothing starts on
failure) or ``--robot`` (compiled exactly as `openral plan` does:
compose.compile_robot). Exit 0 the run completed (an E-stop is an outcome), 1 rejected, 2 usage,
3 runtime fault. ``--format json`` puts the report, and nothing else, on stdout.
"""

from __future__ import annotations

import re
import sys
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer
from pydantic import ValidationError

from openral_cfg.compiler.options import LaunchOptions, Override
from openral_cfg.compiler.overrides import parse_set_flag
from openral_cfg.compose import DEFAULT_SCENE, compile_robot, scene_problem
from openral_cfg.description.models import ROS_NAME_PATTERN
from openral_cfg.diagnostics import Diagnostic, render_json, render_text

GRAB_MAX_DURATION_S = 60.0  # --grab stops when the task ends; this bounds a stuck task


class RunFormat(StrEnum):
    text = "text"
    json = "json"


class _Progress:
    """A one-line progress bar on stderr, only when stderr is a terminal."""

    def __init__(self, duration_s: float) -> None:
        self.duration = max(duration_s, 1e-9)
        self.last = -1

    def __call__(self, t: float) -> None:
        filled = int(30 * min(t / self.duration, 1.0))
        if filled != self.last:
            self.last = filled
            sys.stderr.write(f"\r[{'#' * filled}{' ' * (30 - filled)}] "
                             f"{t:5.2f}/{self.duration:.2f} s sim")
            sys.stderr.flush()

    def done(self) -> None:
        sys.stderr.write("\n")
        sys.stderr.flush()


def _reject(found: list[Diagnostic], fmt: RunFormat, code: int = 1) -> typer.Exit:
    if fmt is RunFormat.json:
        typer.echo(render_json(found, files=1))
    else:
        typer.echo(render_text(found), err=True)
    return typer.Exit(code)


def run_command(
    plan_file: Annotated[Path | None, typer.Argument(
        help="a plan written by `openral plan --format json`", show_default=False)] = None,
    robot: Annotated[str | None, typer.Option(
        "--robot", help="compile this robot (NAME in --robots-dir) and run it",
        show_default=False)] = None,
    robots_dir: Annotated[Path | None, typer.Option(
        "--robots-dir", help="folder of robot folders (default: robots/)",
        show_default=False)] = None,
    scenes_dir: Annotated[Path | None, typer.Option(
        "--scenes-dir", help="folder of scenes (default: scenes/ beside the robots dir)",
        show_default=False)] = None,
    enable_octomap: Annotated[bool | None, typer.Option(
        "--enable-octomap/--no-enable-octomap", help="build a world voxel map [default: off]",
        show_default=False)] = None,
    enable_octomap_kernel_check: Annotated[bool | None, typer.Option(
        "--enable-octomap-kernel-check/--no-enable-octomap-kernel-check",
        help="let the kernel check capsules against the voxel map [default: on]",
        show_default=False)] = None,
    enable_object_detector: Annotated[bool | None, typer.Option(
        "--enable-object-detector/--no-enable-object-detector",
        help="run the detector and world state [default: off]", show_default=False)] = None,
    sets: Annotated[list[str] | None, typer.Option(
        "--set", help="component.param=value, repeatable", show_default=False)] = None,
    scene: Annotated[str | None, typer.Option(
        "--scene", help="scene for a simulated robot (default: kitchen)",
        show_default=False)] = None,
    duration: Annotated[float | None, typer.Option(
        "--duration", min=0.0, max=3600.0,
        help="sim seconds to run [default: 4, or up to 60 with --grab]",
        show_default=False)] = None,
    recall: Annotated[str | None, typer.Option(
        "--recall", help="recall_object(LABEL) at the end of the run",
        show_default=False)] = None,
    seed: Annotated[int, typer.Option("--seed", min=0, help="random seed")] = 0,
    # -- the grab (issue 12): compiled into the plan like the other plan flags ----------
    grab: Annotated[str | None, typer.Option(
        "--grab", help="grab the object recalled by LABEL (implies --recall LABEL)",
        show_default=False)] = None,
    start: Annotated[str | None, typer.Option(
        "--start", help="start at one of the scene's named start poses",
        show_default=False)] = None,
    out: Annotated[Path | None, typer.Option(
        "--out", help="write plan.json, report.json and detection.png here",
        show_default=False)] = None,
    output_format: Annotated[RunFormat, typer.Option("--format")] = RunFormat.text,
) -> None:
    """Run a plan's component graph in-process on MuJoCo and report what happened."""
    # Imported here: MuJoCo and the components load only when something runs.
    from openral_cfg.runtime.report import render_text as report_text
    from openral_cfg.runtime.run import (
        RunSettings,
        load_plan_file,
        report_to_json,
        run_plan,
        write_outputs,
    )

    flags = (enable_octomap, enable_octomap_kernel_check, enable_object_detector, scene, grab,
             start)
    if (plan_file is None) == (robot is None):
        raise typer.BadParameter("give either PLAN_FILE or --robot NAME (exactly one)")
    if plan_file is not None and (any(f is not None for f in flags) or sets):
        raise typer.BadParameter("plan flags (--enable-*, --set, --scene, --grab, --start) only "
                                 "apply with "
                                 "--robot; a plan file is run as compiled")
    if out is not None and out.exists() and not out.is_dir():
        raise typer.BadParameter(f"{out} exists and is not a folder", param_hint="--out")

    for flag, value in (("--grab", grab), ("--start", start)):
        if value is not None and not re.fullmatch(ROS_NAME_PATTERN, value):
            raise typer.BadParameter(f"{value!r} is not a name ([A-Za-z][A-Za-z0-9_]*)",
                                     param_hint=flag)
    if robot is not None:
        try:
            overrides: tuple[Override, ...] = tuple(parse_set_flag(s) for s in sets or ())
            options = LaunchOptions(
                enable_octomap=bool(enable_octomap),
                enable_octomap_kernel_check=enable_octomap_kernel_check is not False,
                octomap_kernel_check_explicit=enable_octomap_kernel_check is not None,
                enable_object_detector=bool(enable_object_detector),
                scene=scene if scene is not None else DEFAULT_SCENE,
                overrides=overrides,
                grab=grab,
                start=start,
            )
        except (ValueError, ValidationError) as exc:
            raise typer.BadParameter(str(exc).splitlines()[0]) from exc
        compiled = compile_robot(robot, robots_dir, options, scene_given=scene is not None,
                                 scenes_dir=scenes_dir, require_scene=True)
        plan, shown, resolved_dir = compiled.plan, robot, compiled.robots_dir
        if plan is None:
            raise _reject(list(compiled.diagnostics), output_format)
        if compiled.diagnostics and output_format is RunFormat.text:
            typer.echo(render_text(list(compiled.diagnostics)), err=True)
    else:
        assert plan_file is not None
        loaded = load_plan_file(plan_file)
        if isinstance(loaded, Diagnostic):
            raise _reject([loaded], output_format)
        plan, shown = loaded, str(plan_file)
        resolved_dir = robots_dir or Path("robots")
        missing = scene_problem(plan.scene, scenes_dir or resolved_dir.parent / "scenes",
                                shown, required=True)
        if missing is not None:
            raise _reject([missing], output_format)

    # A plan compiled with --grab (from the flag, or in a plan file) grabs its label, which
    # implies recalling it, and runs until the task ends (bounded).
    if plan.options.grab is not None and recall is None:
        recall = plan.options.grab
    if duration is None:
        duration = GRAB_MAX_DURATION_S if plan.options.grab is not None else 4.0
    settings = RunSettings(robots_dir=resolved_dir,
                           scenes_dir=scenes_dir or resolved_dir.parent / "scenes",
                           duration_s=duration, seed=seed, recall=recall)
    progress = (_Progress(duration) if output_format is RunFormat.text and sys.stderr.isatty()
                else None)
    try:
        outcome = run_plan(plan, settings, progress, shown=shown)
    finally:
        if progress is not None:
            progress.done()
    if outcome.report is None:
        raise _reject(outcome.diagnostics, output_format, outcome.exit_code)
    if output_format is RunFormat.json:
        typer.echo(report_to_json(outcome.report), nl=False)
    else:
        typer.echo(report_text(outcome.report))
    if outcome.diagnostics:
        typer.echo(render_text(outcome.diagnostics), err=True)
    if out is not None:
        try:
            write_outputs(out, plan, outcome)
        except OSError as exc:
            typer.echo(f"error: cannot write outputs to {out}: {exc}", err=True)
            raise typer.Exit(outcome.exit_code or 1) from None
    if outcome.exit_code:
        raise typer.Exit(outcome.exit_code)


def register(app: typer.Typer) -> None:
    app.command("run")(run_command)
