"""What a component kind declares, in one module per kind (``openral_cfg/kinds/<kind>.py``).

- ``params``: its typed params model (the compile/run contract for the node);
- ``present(inputs)``: whether a plan for these inputs has the component;
- ``build(inputs)``: its params, derived from the description, cameras and posture
  (``--set`` overrides are applied by the compiler afterwards);
- ``ports(params)``: what it publishes and subscribes, each port with its ROS 2 type,
  read from its own params (names and types from ``openral_cfg/topics.py``);
- ``runtime``: ``"module:Class"`` of its runtime implementation, imported only when a
  plan runs (the compiler never imports MuJoCo or a component).

The declaration modules import nothing heavy: the compiler, the plan model and the
runtime all read them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.contracts.params import Params
from openral_cfg.description.models import MjcfFacts, RobotDescription, SensorSpec
from openral_cfg.kinds import cameras as cam
from openral_cfg.kinds.cameras import TfBroadcast
from openral_cfg.safety.params import KernelPosture
from openral_cfg.topics import Port

Ports = tuple[tuple[Port, ...], tuple[Port, ...]]  # (publishes, subscribes)


@dataclass(frozen=True)
class NodeInputs:
    """What every builder reads; derived once so the builders cannot disagree."""

    description: RobotDescription
    mjcf: MjcfFacts | None
    options: LaunchOptions
    path: str
    cameras: cam.CameraDerivation
    cloud_source: SensorSpec | None
    tfs: tuple[TfBroadcast, ...]
    posture: KernelPosture


@dataclass(frozen=True)
class KindSpec:
    name: str
    params: type[Params]
    present: Callable[[NodeInputs], bool]
    build: Callable[[NodeInputs], Params]
    ports: Callable[[Any], Ports]
    runtime: str

    def runtime_class(self) -> type[Any]:
        import importlib

        module, _, cls = self.runtime.partition(":")
        return getattr(importlib.import_module(module), cls)
