"""The component kinds: one declaration module each (``kinds/<kind>.py``, see
``kinds/spec.py``), listed here once, in plan order. Plan order is start/step order at
run time: the simulator first (it owns the world the bridge renders), perception in
data-flow order, then the controller, and the kernel last so it filters the command the
controller produced in the same tick.

Adding a kind: write ``kinds/<kind>.py`` (params model, presence rule, builder, ports,
runtime class path) and its runtime class, then add its name to ``_MODULES``. Nothing else
names kinds: the plan's kind field, the params table, the compiler's builder loop, the
``--set`` overrides, the wiring and the runtime registry are all derived from the
registry below.

The registry is the product's kinds plus any ``register``ed one (a kind defined outside
the package, e.g. in a test): ``KINDS``, ``KIND_NAMES``, ``BY_NAME``, ``PARAMS_BY_KIND``
and ``HOSTED_BY`` always describe it. The committed plan schema lists the product's kinds
only (``PRODUCT_KIND_NAMES``); a plan's kind is checked against the registry.
"""

from __future__ import annotations

import importlib
from typing import Annotated, Any, Literal

from pydantic import PlainValidator, WithJsonSchema
from pydantic_core import PydanticKnownError

from openral_cfg.contracts.params import Params
from openral_cfg.kinds.spec import KindSpec, Ports

_MODULES = (
    "mujoco_sim",
    "sim_sensor_bridge",
    "octomap_server",
    "voxel_bridge",
    "object_detector",
    "world_state",
    "task_controller",
    "safety_kernel",
)

PRODUCT_KINDS: tuple[KindSpec, ...] = tuple(
    importlib.import_module(f"{__name__}.{m}").KIND for m in _MODULES
)
PRODUCT_KIND_NAMES: tuple[str, ...] = tuple(k.name for k in PRODUCT_KINDS)
# The product's kinds as a type (the enum of the committed plan.schema.json).
ComponentKind = Literal[PRODUCT_KIND_NAMES]  # type: ignore[valid-type]

# The live registry, in plan order. The tuples are rebound and the dicts updated in place
# by register(), so `from openral_cfg.kinds import PARAMS_BY_KIND` stays current; read the
# tuples as `kinds.KINDS`.
KINDS: tuple[KindSpec, ...] = ()
KIND_NAMES: tuple[str, ...] = ()
BY_NAME: dict[str, KindSpec] = {}
PARAMS_BY_KIND: dict[str, type[Params]] = {}
# Kinds that run inside another kind's process when components are processes (`openral
# node`, the launch file), as each kind declares it (``KindSpec.hosted_by``).
HOSTED_BY: dict[str, str] = {}


def _install(specs: tuple[KindSpec, ...]) -> None:
    global KINDS, KIND_NAMES
    KINDS, KIND_NAMES = specs, tuple(k.name for k in specs)
    BY_NAME.clear()
    BY_NAME.update((k.name, k) for k in specs)
    PARAMS_BY_KIND.clear()
    PARAMS_BY_KIND.update((k.name, k.params) for k in specs)
    HOSTED_BY.clear()
    HOSTED_BY.update((k.name, k.hosted_by) for k in specs if k.hosted_by is not None)


_install(PRODUCT_KINDS)


class Registration:
    """One registered kind; ``undo()`` (or leaving the ``with`` block) removes it."""

    def __init__(self, spec: KindSpec) -> None:
        self.spec = spec

    def undo(self) -> None:
        if BY_NAME.get(self.spec.name) is self.spec:
            _install(tuple(k for k in KINDS if k is not self.spec))

    def __enter__(self) -> KindSpec:
        return self.spec

    def __exit__(self, *exc: object) -> None:
        self.undo()


def register(spec: KindSpec, *, before: str | None = None) -> Registration:
    """Add a kind to the registry: at the end of plan order, or just ``before`` a
    registered kind (e.g. the kernel's, which filters the same tick's command last)."""
    if spec.name in BY_NAME:
        raise ValueError(f"component kind {spec.name!r} is already registered")
    if any(k.params is spec.params for k in KINDS):
        raise ValueError(f"params {spec.params.__name__} already belong to a kind")
    if before is not None and before not in BY_NAME:
        raise ValueError(f"no component kind {before!r} to register {spec.name!r} before")
    at = KIND_NAMES.index(before) if before is not None else len(KINDS)
    _install((*KINDS[:at], spec, *KINDS[at:]))
    return Registration(spec)


def _registered_kind(value: Any) -> str:
    """A plan node's kind: any registered kind, refused exactly as the product's Literal
    enum refuses a stranger (same error type, message and context)."""
    if isinstance(value, str) and value in BY_NAME:
        return value
    *rest, last = (repr(n) for n in KIND_NAMES)
    expected = f"{', '.join(rest)} or {last}" if rest else last
    raise PydanticKnownError("literal_error", {"expected": expected})


# The plan's kind field: validated against the registry, while its JSON Schema (the
# committed plan.schema.json) is the product's enum.
KindName = Annotated[
    str,
    PlainValidator(_registered_kind),
    WithJsonSchema({"enum": list(PRODUCT_KIND_NAMES), "type": "string"}),
]


TypedTopics = Ports  # (publishes, subscribes), each port with its message type


def typed_wiring(params: Params) -> TypedTopics:
    """(publishes, subscribes) of a component with each port's message type, as its
    kind declares them (read from its own params). TF users subscribe to /tf and
    /tf_static (each into its own buffer)."""
    return spec_for(params).ports(params)




def spec_for(params: Params) -> KindSpec:
    for k in KINDS:
        if type(params) is k.params:
            return k
    raise TypeError(f"no component kind has params {type(params).__name__}")
