"""LaunchOptions: the flags a plan is compiled with."""

from __future__ import annotations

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
