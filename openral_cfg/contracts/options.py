"""LaunchOptions: the flags a plan is compiled with."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

from openral_cfg.description.models import RosName
from openral_cfg.resources import DEFAULT_SCENE


class Override(BaseModel):
    """One `--set component.param=value`; the value is kept as the user's text and parsed
    against the component's parameter model at compile time."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    component: str
    param: str
    value: str


class LaunchOptions(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    enable_octomap: bool = False
    enable_octomap_kernel_check: bool = True
    # True when the user typed --enable-octomap-kernel-check: a robot without capsules is
    # then rejected instead of warned about (the check was asked for and cannot run).
    octomap_kernel_check_explicit: bool = False
    enable_object_detector: bool = False
    scene: RosName | None = Field(default=DEFAULT_SCENE)
    overrides: tuple[Override, ...] = ()
    # `run --grab LABEL`: the task controller grabs the object recalled by this label.
    grab: RosName | None = None
    # `run --start NAME`: one of the scene's named start poses (None: the scene default).
    start: RosName | None = None
    # `--pipeline on|off`: the in-process run steps the perception components (the kinds
    # declared ``pipelined``) in a worker process, on the previous frames, and delivers
    # their results ``perception_latency_s`` later in sim time (docs/runtime.md,
    # "Pipelined run"). Off: every component on the main loop, the serial reference.
    pipeline: bool = False
    # `--perception-latency SECONDS`: the declared latency of the pipelined perception
    # results; None = one period of the perception stage. A whole number >= 1 of base
    # ticks (OR456), and within the kernel's voxel deadline with the sensor period (OR457).
    perception_latency_s: Annotated[float, Field(gt=0, le=10, allow_inf_nan=False)] | None = None
