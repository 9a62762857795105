"""The component contract: built from one plan node plus the shared runtime context.

A component reads only its own node (``self.node`` / ``self.params``) and the bus/TF;
it never sees robot.yaml or the CLI flags.
"""

from __future__ import annotations

import zlib
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Generic, TypeVar

import numpy as np

from openral_cfg.compiler.params import Params
from openral_cfg.compiler.plan import ComponentNode
from openral_cfg.runtime.bus import Bus
from openral_cfg.runtime.messages import TFMessage

P = TypeVar("P", bound=Params)


@dataclass
class RuntimeContext:
    bus: Bus
    tf: Any  # openral_cfg.runtime.tf.TfBuffer (typed loosely to avoid an import cycle)
    seed: int
    robots_dir: Path
    scenes_dir: Path
    plan_hash: str
    # Shared in-process handles (e.g. "sim_world" set by mujoco_sim for the sensor bridge).
    resources: dict[str, Any] = field(default_factory=dict)

    def broadcast(self, msg: TFMessage) -> None:
        """Put transforms into the TF buffer and on /tf (for observers and recordings)."""
        for ts in msg.transforms:
            self.tf.set_transform(ts)
        self.bus.publish("/tf", msg)


class Component(ABC, Generic[P]):
    kind: ClassVar[str]
    params_model: ClassVar[type[Params]]

    def __init__(self, node: ComponentNode, ctx: RuntimeContext) -> None:
        self.node = node
        self.name = node.name
        self.ctx = ctx
        self.params: P = node.typed(self.params_model)  # type: ignore[assignment]
        self.rng: np.random.Generator = component_rng(ctx.seed, node.name)

    @property
    def rate_hz(self) -> float:
        return float(self.params.rate_hz)  # type: ignore[attr-defined]

    def start(self) -> None:
        """Called once, in plan order, after every component is constructed."""

    @abstractmethod
    def step(self, t: float) -> None:
        """Advance to sim time ``t`` (called at ``rate_hz`` on the sim clock)."""

    def close(self) -> None:
        """Release resources; must not raise."""


def component_rng(seed: int, name: str) -> np.random.Generator:
    """A component's own stream: independent of plan order and of other components'
    draws, stable across runs and Python versions (crc32, unlike hash(), is unsalted)."""
    return np.random.default_rng([seed, zlib.crc32(name.encode("utf-8"))])


REGISTRY: dict[str, type[Component[Any]]] = {}


def register(kind: str) -> Callable[[type[Component[Any]]], type[Component[Any]]]:
    def deco(cls: type[Component[Any]]) -> type[Component[Any]]:
        if kind in REGISTRY:
            raise RuntimeError(f"component kind {kind!r} registered twice")
        cls.kind = kind
        REGISTRY[kind] = cls
        return cls

    return deco
