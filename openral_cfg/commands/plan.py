"""`openral plan --robot NAME_OR_PATH ...`: lint, compile and render one robot's plan.

The command only composes stages: compose.compile_robot (resolve the robot, lint,
compile), then render. Exit 0 compiled (written to stdout or, atomically, to -o FILE),
1 rejected (diagnostics on stderr, nothing written), 2 usage.
"""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer
from pydantic import ValidationError

from openral_cfg.atomic import write_atomically
from openral_cfg.compiler.options import LaunchOptions, Override
from openral_cfg.compiler.overrides import parse_set_flag
from openral_cfg.compose import DEFAULT_SCENE, compile_robot
from openral_cfg.diagnostics import Diagnostic, diag, render_text
from openral_cfg.render import FORMATS, render
from openral_cfg.ros2.urdf import Ros2RenderError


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


# The CLI's choices and the renderer's formats must be the same set.
assert {f.value for f in PlanFormat} == set(FORMATS)


def _fail(diagnostics: list[Diagnostic] | tuple[Diagnostic, ...]) -> typer.Exit:
    typer.echo(render_text(list(diagnostics)), err=True)
    return typer.Exit(1)


def plan_command(
    robot: Annotated[
        str,
        typer.Option(
            "--robot", help="robot NAME in --robots-dir, or a robot.yaml PATH", show_default=False
        ),
    ],
    robots_dir: Annotated[
        Path | None,
        typer.Option(
            "--robots-dir", help="folder of robot folders (default: robots/)", show_default=False
        ),
    ] = None,
    scene: Annotated[
        str | None,
        typer.Option(
            "--scene",
            help="scene to place a simulated robot into (default: kitchen)",
            show_default=False,
        ),
    ] = None,
    enable_octomap: Annotated[
        bool, typer.Option("--enable-octomap/--no-enable-octomap", help="build a world voxel map")
    ] = False,
    enable_octomap_kernel_check: Annotated[
        bool | None,
        typer.Option(
            "--enable-octomap-kernel-check/--no-enable-octomap-kernel-check",
            help="let the kernel check capsules against the voxel map [default: on]",
            show_default=False,
        ),
    ] = None,
    enable_object_detector: Annotated[
        bool,
        typer.Option(
            "--enable-object-detector/--no-enable-object-detector",
            help="run the detector and world state (needs --enable-octomap)",
        ),
    ] = False,
    sets: Annotated[
        list[str] | None,
        typer.Option("--set", help="component.param=value, repeatable", show_default=False),
    ] = None,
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
            "-o", "--output", help="write here (atomically) instead of stdout", show_default=False
        ),
    ] = None,
) -> None:
    """Compile a robot and launch flags into a safety-checked RuntimePlan and render it."""
    try:
        overrides: tuple[Override, ...] = tuple(parse_set_flag(s) for s in sets or ())
    except ValueError as exc:
        raise typer.BadParameter(str(exc), param_hint="--set") from exc
    if output is not None and not output.parent.is_dir():
        raise typer.BadParameter(f"folder {output.parent} does not exist", param_hint="-o")

    try:
        options = LaunchOptions(
            enable_octomap=enable_octomap,
            # None = not typed: the default (on), and a robot without capsules is then
            # warned about instead of rejected.
            enable_octomap_kernel_check=enable_octomap_kernel_check is not False,
            octomap_kernel_check_explicit=enable_octomap_kernel_check is not None,
            enable_object_detector=enable_object_detector,
            scene=scene if scene is not None else DEFAULT_SCENE,
            overrides=overrides,
        )
    except ValidationError as exc:
        raise typer.BadParameter(exc.errors()[0]["msg"], param_hint="--scene") from exc

    compiled = compile_robot(robot, robots_dir, options, scene_given=scene is not None)
    if compiled.plan is None:
        raise _fail(compiled.diagnostics)
    try:
        text = render(compiled.plan, output_format.value)
    except Ros2RenderError as exc:  # a ROS 2 format this plan has no faithful form in
        path = compiled.plan.robot.description_path
        raise _fail([diag(exc.code, exc.message, path=path, hint=exc.hint)]) from exc
    if compiled.diagnostics:
        typer.echo(render_text(list(compiled.diagnostics)), err=True)
    if output is None:
        typer.echo(text, nl=False)
    else:
        try:
            write_atomically(output, text)
        except OSError as exc:
            typer.echo(f"openral plan: cannot write {output}: {exc}", err=True)
            raise typer.Exit(1) from exc


def register(app: typer.Typer) -> None:
    app.command("plan")(plan_command)
