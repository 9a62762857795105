"""The component kinds: one declaration module each (``kinds/<kind>.py``, see
``kinds/spec.py``), listed here once, in plan order. Plan order is start/step order at
run time: the simulator first (it owns the world the bridge renders), perception in
data-flow order, then the controller, and the kernel last so it filters the command the
controller produced in the same tick.

Adding a kind: write ``kinds/<kind>.py`` (params model, presence, builder, ports, runtime
class path) and its runtime class, then add its name to ``_MODULES``. Nothing else
names kinds: the plan's kind enum, the params table, the compiler's builder loop, the
wiring and the runtime registry are all derived from this tuple.
"""

from __future__ import annotations

import importlib
from typing import Literal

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

# Kinds that run inside another kind's process when components are processes (`openral
# node`, the launch file): the sensor bridge renders the simulator's MjData (SimHost).
HOSTED_BY: dict[str, str] = {"sim_sensor_bridge": "mujoco_sim"}

KINDS: tuple[KindSpec, ...] = tuple(
    importlib.import_module(f"{__name__}.{m}").KIND for m in _MODULES
)
BY_NAME: dict[str, KindSpec] = {k.name: k for k in KINDS}
KIND_NAMES: tuple[str, ...] = tuple(k.name for k in KINDS)
PARAMS_BY_KIND: dict[str, type[Params]] = {k.name: k.params for k in KINDS}
# The plan's kind field (an enum in plan.schema.json), in plan order.
ComponentKind = Literal[KIND_NAMES]  # type: ignore[valid-type]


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
