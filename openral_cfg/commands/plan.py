"""`openral plan --robot NAME_OR_PATH ...`: lint, compile and render one robot's plan.

The command only composes stages: resolve the robot, lint it (pipeline.lint_file),
compile_plan, render. Exit 0 compiled (written to stdout or, atomically, to -o FILE),
1 rejected (diagnostics on stderr, nothing written), 2 usage.
"""

from __future__ import annotations

import os
import re
import tempfile
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer
from pydantic import ValidationError

from openral_cfg.compiler.compile import compile_plan
from openral_cfg.compiler.options import LaunchOptions, Override
from openral_cfg.compiler.overrides import parse_set_flag
from openral_cfg.description.models import ROS_NAME_PATTERN
from openral_cfg.diagnostics import Diagnostic, diag, has_errors, render_text
from openral_cfg.lint import pipeline
from openral_cfg.render import FORMATS, render

ROBOT_FILE = "robot.yaml"
DEFAULT_ROBOTS_DIR = Path("robots")
DEFAULT_SCENE = "kitchen"
SCENE_SUFFIXES = (".xml", ".yaml")
_NAME = re.compile(ROS_NAME_PATTERN)


class PlanFormat(StrEnum):
    summary = "summary"
    yaml = "yaml"
    json = "json"
    launch = "launch"
    dot = "dot"
    mermaid = "mermaid"


# The CLI's choices and the renderer's formats must be the same set.
assert {f.value for f in PlanFormat} == set(FORMATS)


@dataclass(frozen=True)
class ResolvedRobot:
    file: Path
    robots_dir: Path
    description_path: str  # relative to robots_dir, "/"-separated: goes into the plan


def is_path_argument(robot: str) -> bool:
    return "/" in robot or "\\" in robot or robot.endswith(".yaml")


def resolve_robot(robot: str, robots_dir: Path | None) -> ResolvedRobot | Diagnostic:
    """A NAME is <robots-dir>/<NAME>/robot.yaml and must resolve inside robots-dir
    (after symlinks); a PATH names a robot.yaml, anchored at --robots-dir if given, else
    at the robot folder's parent, and must resolve inside that anchor too."""
    if is_path_argument(robot):
        file = Path(robot)
        if file.is_dir():  # a robot folder stands for its robot.yaml
            file = file / ROBOT_FILE
        root = robots_dir if robots_dir is not None else file.parent.parent
    else:
        root = robots_dir if robots_dir is not None else DEFAULT_ROBOTS_DIR
        if not _NAME.match(robot):
            return _not_found(robot, f"--robot {robot!r} is not a ROS name", root)
        file = root / robot / ROBOT_FILE
    resolved, anchor = file.resolve(), root.resolve()
    if not resolved.is_relative_to(anchor):
        return _not_found(robot, f"--robot {robot!r} resolves outside {root}", root)
    if not resolved.is_file():
        return _not_found(robot, f"no {ROBOT_FILE} for --robot {robot!r} in {root}", root)
    return ResolvedRobot(
        file=file, robots_dir=root, description_path=resolved.relative_to(anchor).as_posix()
    )


def _not_found(robot: str, message: str, root: Path) -> Diagnostic:
    known = sorted(p.parent.name for p in root.glob(f"*/{ROBOT_FILE}")) if root.is_dir() else []
    hint = f"robots in {root}: {', '.join(known)}" if known else "pass --robots-dir DIR"
    return diag("OR413", message, path=robot, hint=hint)


def scene_problem(scene: str | None, robots_dir: Path, path: str) -> Diagnostic | None:
    """OR415 for a scene that is not in the scenes/ folder beside robots/ (when there is
    one: fixture robot dirs have none, and run reports a missing scene file again)."""
    scenes = robots_dir.parent / "scenes"
    if scene is None or not scenes.is_dir():
        return None
    if any((scenes / f"{scene}{suffix}").is_file() for suffix in SCENE_SUFFIXES):
        return None
    known = sorted({p.stem for p in scenes.iterdir() if p.suffix in SCENE_SUFFIXES})
    return diag(
        "OR415",
        f"unknown scene {scene!r}",
        path=path,
        hint=f"scenes in {scenes}: {', '.join(known) or 'none'}",
    )


def write_atomically(target: Path, text: str) -> None:
    """Temp file in the target's folder + os.replace: a reader never sees half a plan,
    and a failed write leaves the previous file untouched."""
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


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
            "--format", help="summary for people; yaml/json the plan; launch, dot, mermaid"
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

    resolved = resolve_robot(robot, robots_dir)
    if isinstance(resolved, Diagnostic):
        raise _fail([resolved])
    linted = pipeline.lint_file(resolved.file, resolved.robots_dir)
    warnings = [d for d in linted.diagnostics if not d.is_error]
    if has_errors(linted.diagnostics) or linted.description is None:
        found = [
            *linted.diagnostics,
            diag(
                "OR414",
                f"{resolved.description_path} has lint errors; no plan compiled",
                path=resolved.description_path,
                hint=f"run `openral lint {resolved.file}`",
            ),
        ]
        raise _fail(found)

    description = linted.description
    chosen_scene = scene if scene is not None else (DEFAULT_SCENE if description.sim else None)
    try:
        options = LaunchOptions(
            enable_octomap=enable_octomap,
            # None = not typed: the default (on), and a robot without capsules is then
            # warned about instead of rejected.
            enable_octomap_kernel_check=enable_octomap_kernel_check is not False,
            octomap_kernel_check_explicit=enable_octomap_kernel_check is not None,
            enable_object_detector=enable_object_detector,
            scene=chosen_scene,
            overrides=overrides,
        )
    except ValidationError as exc:
        raise typer.BadParameter(exc.errors()[0]["msg"], param_hint="--scene") from exc

    result = compile_plan(description, linted.mjcf, options, resolved.description_path)
    problems = list(result.diagnostics)
    unknown_scene = scene_problem(options.scene, resolved.robots_dir, resolved.description_path)
    if unknown_scene is not None and description.sim is not None:
        problems.append(unknown_scene)
    if result.plan is None or has_errors(problems):
        raise _fail([*warnings, *problems])

    text = render(result.plan, output_format.value)
    if warnings or problems:
        typer.echo(render_text([*warnings, *problems]), err=True)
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
