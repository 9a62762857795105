"""What a component kind declares, in one module per kind (``openral_cfg/kinds/<kind>.py``).

- ``params``: its typed params model (the compile/run contract for the node);
- ``presence(description, options)``: whether a plan for this robot and these flags has
  the component, readable before anything is built (``--set`` is checked against it);
- ``requires(inputs)``: what its builder needs beyond that (a depth sensor, a liftable
  camera), false only for a compile already refused for it (OR402, OR403);
- ``build(inputs)``: its params, derived from the description, cameras and posture
  (``--set`` overrides are applied by the compiler afterwards);
- ``ports(params)``: what it publishes and subscribes, each port with its ROS 2 type,
  read from its own params (names and types from ``openral_cfg/topics.py``);
- ``runtime``: ``"module:Class"`` of its runtime implementation, imported only when a
  plan runs (the compiler never imports MuJoCo or a component);
- ``added_by``: what brings it into a plan, the hint of a ``--set`` on it when absent;
- ``hosted_by``: the kind whose process it runs in when components are processes;
- ``pipelined``: it may run in the in-process run's perception worker (``--pipeline on``,
  docs/runtime.md): it reaches the world through its topics only (no ``SimHost``), so its
  inputs can be handed over as a snapshot and its outputs delivered later in sim time.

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
Presence = Callable[[RobotDescription, LaunchOptions], bool]


def always(description: RobotDescription, options: LaunchOptions) -> bool:
    """The presence rule of a kind every plan has."""
    return True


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
    presence: Presence
    build: Callable[[NodeInputs], Params]
    ports: Callable[[Any], Ports]
    runtime: str
    requires: Callable[[NodeInputs], bool] | None = None
    added_by: str = "the robot"
    hosted_by: str | None = None
    pipelined: bool = False

    def present(self, inputs: NodeInputs) -> bool:
        """Whether the plan being built has the component (and its builder its inputs)."""
        return self.presence(inputs.description, inputs.options) and (
            self.requires is None or self.requires(inputs))

    def runtime_class(self) -> type[Any]:
        import importlib

        module, _, cls = self.runtime.partition(":")
        return getattr(importlib.import_module(module), cls)
