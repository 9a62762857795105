"""Runtime implementations of the component kinds, one module per kind.

Which class implements a kind is declared by the kind (``openral_cfg/kinds/<kind>.py``,
``runtime = "module:Class"``); ``load_all()`` fills the runtime registry from those
declarations, so this package lists nothing itself.
"""

from __future__ import annotations


def load_all() -> tuple[str, ...]:
    """Import every kind's runtime class into the registry (idempotent); returns the
    kind names in plan order."""
    from openral_cfg import kinds
    from openral_cfg.runtime.component import REGISTRY

    for spec in kinds.KINDS:
        if spec.name not in REGISTRY:
            try:
                cls = spec.runtime_class()
            except (ImportError, AttributeError):
                continue  # no implementation: build() names the kind and component
            cls.kind = spec.name
            REGISTRY[spec.name] = cls
    return kinds.KIND_NAMES
