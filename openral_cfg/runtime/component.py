"""The component contract: built from one plan node plus the runtime context.

A component reads only its own node (``self.node`` / ``self.params``) and reaches the
world only through ``self.ports``, built from that node: publishers and subscriptions
on the node's declared topics, TF through its own listener on /tf and /tf_static. It
never sees robot.yaml or the CLI flags, and there is no shared bag of objects: the one
thing two components share is the MuJoCo world (``SimHost``), owned by mujoco_sim and
rendered by sim_sensor_bridge, a typed pairing the plan makes (the bridge exists only
when the simulator does).
"""

from __future__ import annotations

import zlib
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Generic, TypeVar

import numpy as np

from openral_cfg import topics as T
from openral_cfg.compiler.plan import ComponentNode
from openral_cfg.contracts.params import Params
from openral_cfg.kinds import typed_wiring
from openral_cfg.runtime.bus import MessageBus
from openral_cfg.runtime.ports import Ports
from openral_cfg.runtime.tf import TfBuffer
from openral_cfg.safety.verification import PlanVerification

P = TypeVar("P", bound=Params)


@dataclass
class SimHost:
    """The simulated world of a run: set by mujoco_sim when it is built (or beforehand by
    a test or benchmark that composes the world itself), read by sim_sensor_bridge, which
    renders the same MjData. ``world`` is a ``runtime.sim_world.SimWorld``.

    A pipelined run that renders cameras in its worker (runtime/render_offload.py) sets
    ``offload`` (a ``RenderOffload``) before any component is built; the simulator then
    keeps ``kinematics``, the ``KinematicState`` its MjData's kinematics were last
    computed from, which the bridge ships instead of rendering."""

    world: Any = None
    offload: Any = None
    kinematics: Any = None


@dataclass
class RuntimeContext:
    bus: MessageBus
    seed: int
    robots_dir: Path
    scenes_dir: Path
    plan_hash: str
    # An observer's TF buffer (the run report, the overlay, tests), fed from /tf and
    # /tf_static by a bus tap. No component reads it: each has its own listener.
    tf: TfBuffer = field(default_factory=TfBuffer)
    sim: SimHost = field(default_factory=SimHost)
    verification: PlanVerification | None = None

    def __post_init__(self) -> None:
        buffer = self.tf

        def observe(topic: str, msg: Any) -> None:
            if topic in (T.TF, T.TF_STATIC):
                for ts in msg.transforms:
                    buffer.set_transform(ts, static=topic == T.TF_STATIC)

        self.bus.add_tap(observe)


def port_types(params: Params) -> dict[str, str]:
    pubs, subs = typed_wiring(params)
    return dict((*subs, *pubs))


class Component(ABC, Generic[P]):
    kind: ClassVar[str]
    params_model: ClassVar[type[Params]]

    def __init__(self, node: ComponentNode, ctx: RuntimeContext) -> None:
        self.node = node
        self.name = node.name
        self.ctx = ctx
        self.params: P = node.typed(self.params_model)  # type: ignore[assignment]
        self.ports = Ports(ctx.bus, node, port_types(self.params))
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


# kind -> runtime class, filled from the kind declarations by load_registry().
REGISTRY: dict[str, type[Component[Any]]] = {}
# kind -> (the KindSpec, the class) load_registry() put into REGISTRY for it
_LOADED_FROM: dict[str, tuple[Any, type[Component[Any]]]] = {}


def load_registry() -> tuple[str, ...]:
    """Import every kind's runtime class into the registry (idempotent); returns the
    kind names in plan order. Which class implements a kind is declared by the kind
    (``openral_cfg/kinds/<kind>.py``, ``runtime = "module:Class"``), and a kind that has
    left the registry (``kinds.register(...).undo()``) leaves this one too."""
    from openral_cfg import kinds

    current = {k.name: k for k in kinds.KINDS}
    for name, (spec, loaded) in list(_LOADED_FROM.items()):
        if current.get(name) is not spec:
            del _LOADED_FROM[name]
            if REGISTRY.get(name) is loaded:  # not one a test put there itself
                del REGISTRY[name]
    for spec in kinds.KINDS:
        if spec.name not in REGISTRY:
            try:
                cls = spec.runtime_class()
            except (ImportError, AttributeError):
                continue  # no implementation: build() names the kind and component
            cls.kind = spec.name
            REGISTRY[spec.name] = cls
            _LOADED_FROM[spec.name] = (spec, cls)
    return kinds.KIND_NAMES
