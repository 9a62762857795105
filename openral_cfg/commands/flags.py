"""The launch flags, declared once for every command that compiles a robot.

`plan`, `run` and the benchmarks take a parameter typed with one of these aliases, so a
flag has one spelling, one help text and one default everywhere. A command's own
options (``run --duration``) are declared in that command, next to these. To add a
shared flag: one alias here, one field in ``LaunchFlags``, and the commands that take it.

Tri-state booleans: ``None`` means "not typed", so ``run PLAN_FILE`` can refuse a
launch flag (the plan is run as compiled) and the kernel check can tell an explicit
``--enable-octomap-kernel-check`` from its default.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from openral_cfg.resources import DEFAULT_SCENE

if TYPE_CHECKING:  # pydantic models: imported when options are built, not for --help
    from openral_cfg.contracts.options import LaunchOptions

def complete_robot(ctx: typer.Context, incomplete: str) -> list[str]:
    """Shell completion of --robot: the robot folders of --robots-dir (or its default)."""
    from openral_cfg.resources import robots_dir

    root = robots_dir(ctx.params.get("robots_dir")).path
    return sorted(p.parent.name for p in root.glob("*/robot.yaml")
                  if p.parent.name.startswith(incomplete or ""))


def complete_scene(ctx: typer.Context, incomplete: str) -> list[str]:
    """Shell completion of --scene: the scene files of --scenes-dir (or its default)."""
    from openral_cfg.resources import robots_dir, scenes_dir

    root = scenes_dir(ctx.params.get("scenes_dir"), robots_dir(ctx.params.get("robots_dir")).path)
    return sorted(p.stem for p in root.glob("*.yaml") if p.stem.startswith(incomplete or ""))


RobotOpt = Annotated[str, typer.Option(
    "--robot", help="robot NAME in --robots-dir, or a robot.yaml PATH", metavar="NAME|PATH",
    autocompletion=complete_robot, show_default=False)]
RobotsDirOpt = Annotated[Path | None, typer.Option(
    "--robots-dir", metavar="DIR",
    help="folder of robot folders (default: ./robots if it exists, else the "
    "bundled examples)", show_default=False)]
RequireSignatureOpt = Annotated[Path | None, typer.Option(
    "--require-signature", metavar="PUBKEY",
    help="run only a plan signed by this ed25519 public key (`openral plan --sign`); "
    "needed where the plan's robot description is not", show_default=False)]
ScenesDirOpt = Annotated[Path | None, typer.Option(
    "--scenes-dir", metavar="DIR",
    help="folder of scenes (default: scenes/ beside the robots dir, or "
    "./scenes, if it exists; else the bundled scenes)", show_default=False)]
SceneOpt = Annotated[str | None, typer.Option(
    "--scene", metavar="NAME",
    help=f"scene to place a simulated robot into (default: {DEFAULT_SCENE})",
    autocompletion=complete_scene, show_default=False)]
OctomapOpt = Annotated[bool | None, typer.Option(
    "--enable-octomap/--no-enable-octomap", help="build a world voxel map [default: off]",
    show_default=False)]
KernelCheckOpt = Annotated[bool | None, typer.Option(
    "--enable-octomap-kernel-check/--no-enable-octomap-kernel-check",
    help="let the kernel check capsules against the voxel map [default: on]",
    show_default=False)]
DetectorOpt = Annotated[bool | None, typer.Option(
    "--enable-object-detector/--no-enable-object-detector",
    help="run the detector and world state (needs --enable-octomap) [default: off]",
    show_default=False)]
SetOpt = Annotated[list[str] | None, typer.Option(
    "--set", help="override a component parameter (repeatable)",
    metavar="COMPONENT.PARAM=VALUE", show_default=False)]
# -- the grab (issue 12) and the start pose: plan options that `plan` and `run` share ------
GrabOpt = Annotated[str | None, typer.Option(
    "--grab", help="grab the object recalled by LABEL (implies --recall LABEL)",
    metavar="LABEL", show_default=False)]
StartOpt = Annotated[str | None, typer.Option(
    "--start", help="start at one of the scene's named start poses", metavar="NAME",
    show_default=False)]

# -- the pipelined in-process run (issue 20): plan options that `plan` and `run` share --
class PipelineMode(StrEnum):
    on = "on"
    off = "off"


PipelineOpt = Annotated[PipelineMode | None, typer.Option(
    "--pipeline", help="on: the in-process run steps perception in a worker process and "
    "delivers its results --perception-latency later in sim time; off: the serial "
    "reference [default: off]", show_default=False)]
LatencyOpt = Annotated[float | None, typer.Option(
    "--perception-latency", metavar="SECONDS", min=0.0, max=10.0,
    help="declared latency of pipelined perception results, a whole number of base ticks "
    "[default: one perception period]", show_default=False)]


def pipeline_options(pipeline: PipelineMode | None, latency: float | None
                     ) -> dict[str, object]:
    """The LaunchOptions fields of --pipeline/--perception-latency (only those typed)."""
    out: dict[str, object] = {}
    if pipeline is not None:
        out["pipeline"] = pipeline is PipelineMode.on
    if latency is not None:
        out["perception_latency_s"] = latency
    return out


def check_names(**flags: str | None) -> None:
    """A usage error (exit 2) for a --grab/--start value that is not a ROS name."""
    import re

    from openral_cfg.description.models import ROS_NAME_PATTERN

    for flag, value in flags.items():
        if value is not None and not re.fullmatch(ROS_NAME_PATTERN, value):
            raise typer.BadParameter(f"{value!r} is not a name ([A-Za-z][A-Za-z0-9_]*)",
                                     param_hint="--" + flag)


@dataclass(frozen=True)
class LaunchFlags:
    """What the user typed of the launch flags (None / empty = not typed)."""

    enable_octomap: bool | None = None
    enable_octomap_kernel_check: bool | None = None
    enable_object_detector: bool | None = None
    sets: tuple[str, ...] = ()
    scene: str | None = None

    @classmethod
    def of(cls, enable_octomap: bool | None = None,
           enable_octomap_kernel_check: bool | None = None,
           enable_object_detector: bool | None = None, sets: list[str] | None = None,
           scene: str | None = None) -> LaunchFlags:
        return cls(enable_octomap, enable_octomap_kernel_check, enable_object_detector,
                   tuple(sets or ()), scene)

    @property
    def any_typed(self) -> bool:
        return bool(self.sets) or any(
            v is not None for v in (self.enable_octomap, self.enable_octomap_kernel_check,
                                    self.enable_object_detector, self.scene))

    @property
    def scene_given(self) -> bool:
        return self.scene is not None

    def options(self, **extra: object) -> LaunchOptions:
        """The LaunchOptions these flags mean, plus ``extra`` LaunchOptions fields that
        one command adds (a run-only plan option); a malformed value is a usage error
        (typer.BadParameter naming the flag of the field, exit 2)."""
        from pydantic import ValidationError

        from openral_cfg.compiler.overrides import parse_set_flag
        from openral_cfg.contracts.options import LaunchOptions

        try:
            overrides = tuple(parse_set_flag(s) for s in self.sets)
        except ValueError as exc:
            raise typer.BadParameter(str(exc), param_hint="--set") from exc
        try:
            return LaunchOptions(
                enable_octomap=bool(self.enable_octomap),
                # None = not typed: the default (on), and a robot without capsules is
                # then warned about instead of rejected.
                enable_octomap_kernel_check=self.enable_octomap_kernel_check is not False,
                octomap_kernel_check_explicit=self.enable_octomap_kernel_check is not None,
                enable_object_detector=bool(self.enable_object_detector),
                scene=self.scene if self.scene is not None else DEFAULT_SCENE,
                overrides=overrides,
                **extra,
            )
        except ValidationError as exc:
            first = exc.errors()[0]
            field = str(first["loc"][0]) if first["loc"] else "scene"
            raise typer.BadParameter(first["msg"], param_hint="--" + field.replace("_", "-")
                                     ) from exc
