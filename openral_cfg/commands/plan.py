"""`openral plan --robot NAME_OR_PATH ...`: lint, compile and render one robot's plan.

The command only composes stages: compose.compile_robot (resolve the robot, lint,
compile), then render. Exit 0 compiled (written to stdout or, atomically, to -o FILE),
1 rejected (diagnostics on stderr, nothing written; with ``--strict`` a warning rejects
too: an OR318 error beside each, as `lint --strict` does), 2 usage.
"""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from openral_cfg.commands.flags import (
    DetectorOpt,
    GrabOpt,
    KernelCheckOpt,
    LatencyOpt,
    LaunchFlags,
    OctomapOpt,
    PipelineOpt,
    RobotOpt,
    RobotsDirOpt,
    SceneOpt,
    ScenesDirOpt,
    SetOpt,
    StartOpt,
    check_names,
    pipeline_options,
)
from openral_cfg.commands.reporting import fail, note


class PlanFormat(StrEnum):
    summary = "summary"
    yaml = "yaml"
    json = "json"
    launch = "launch"
    dot = "dot"
    mermaid = "mermaid"
    # ROS 2 formats (issue 13)
    urdf = "urdf"
    ros2_params = "ros2-params"


def plan_command(
    robot: RobotOpt,
    robots_dir: RobotsDirOpt = None,
    scenes_dir: ScenesDirOpt = None,
    scene: SceneOpt = None,
    enable_octomap: OctomapOpt = None,
    enable_octomap_kernel_check: KernelCheckOpt = None,
    enable_object_detector: DetectorOpt = None,
    sets: SetOpt = None,
    grab: GrabOpt = None,
    start: StartOpt = None,
    pipeline: PipelineOpt = None,
    perception_latency: LatencyOpt = None,
    strict: Annotated[bool, typer.Option(
        "--strict", help="warnings fail too (exit 1, nothing written)")] = False,
    output_format: Annotated[
        PlanFormat,
        typer.Option(
            "--format",
            help="summary for people; yaml/json the plan; launch, dot, mermaid; "
            "urdf, ros2-params",
        ),
    ] = PlanFormat.summary,
    output: Annotated[
        Path | None,
        typer.Option(
            "-o", "--output", help="write here (atomically) instead of stdout",
            metavar="FILE", show_default=False
        ),
    ] = None,
    sign: Annotated[Path | None, typer.Option(
        "--sign", metavar="KEYFILE", help="sign the plan with this ed25519 private key "
        "(`openral keys generate`); --format json only", show_default=False)] = None,
) -> None:
    """Compile a robot and launch flags into a safety-checked RuntimePlan and render it."""
    flags = LaunchFlags.of(enable_octomap, enable_octomap_kernel_check,
                           enable_object_detector, sets, scene)
    check_names(grab=grab, start=start)
    options = flags.options(grab=grab, start=start,
                                **pipeline_options(pipeline, perception_latency))
    if output is not None and not output.parent.is_dir():
        raise typer.BadParameter(f"folder {output.parent} does not exist", param_hint="-o")
    if sign is not None and output_format is not PlanFormat.json:
        # The signature travels in the plan file; the other formats are renderings.
        raise typer.BadParameter("--sign writes a signed plan file: use --format json",
                                 param_hint="--sign")

    # Imported here, not at module level: `openral --help` should not pay for them.
    from openral_cfg.atomic import write_atomically
    from openral_cfg.compose import compile_robot
    from openral_cfg.diagnostics import diag
    from openral_cfg.render import render
    from openral_cfg.ros2 import Ros2RenderError

    private_key = None
    if sign is not None:
        from openral_cfg.compiler.signing import load_private_key
        from openral_cfg.diagnostics import Diagnostic

        private_key = load_private_key(sign)
        if isinstance(private_key, Diagnostic):
            raise fail([private_key])
    compiled = compile_robot(robot, robots_dir, options, scene_given=flags.scene_given,
                             scenes_dir=scenes_dir)
    if compiled.plan is None:
        raise fail(compiled.diagnostics)
    if private_key is not None:
        from dataclasses import replace

        from openral_cfg.compiler.signing import sign_plan

        compiled = replace(compiled, plan=sign_plan(compiled.plan, private_key))
    if strict and any(d.severity == "warning" for d in compiled.diagnostics):
        from openral_cfg.commands.lint import promote_warnings

        found = list(compiled.diagnostics)
        raise fail(found + promote_warnings(found))
    try:
        text = render(compiled.plan, output_format.value)
    except Ros2RenderError as exc:  # a ROS 2 format this plan has no faithful form in
        path = compiled.plan.robot.description_path
        raise fail([diag(exc.code, exc.message, path=path, hint=exc.hint)]) from exc
    note(compiled.diagnostics)
    if compiled.origin == "bundled":
        from openral_cfg.resources import BUNDLED_NOTE

        typer.echo(f"openral plan: {BUNDLED_NOTE}", err=True)
    if output is None:
        typer.echo(text, nl=False)
    else:
        try:
            write_atomically(output, text)
        except OSError as exc:
            typer.echo(f"openral plan: cannot write {output}: {exc}", err=True)
            raise typer.Exit(1) from exc


def register(app: typer.Typer) -> None:
    app.command("plan", short_help="Compile a robot and flags into a safety-checked plan.")(
        plan_command)
