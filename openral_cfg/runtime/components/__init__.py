"""Component kinds, one module per kind; importing this package registers them all.

Modules are discovered rather than listed so a new kind needs only its own file (with
``@register("<kind>")``); ``load_all()`` imports every module here in name order.
"""

from __future__ import annotations

import importlib
import pkgutil


def load_all() -> tuple[str, ...]:
    """Import every component module (idempotent); returns their module names."""
    names = tuple(sorted(m.name for m in pkgutil.iter_modules(__path__) if not m.ispkg))
    for name in names:
        importlib.import_module(f"{__name__}.{name}")
    return names
