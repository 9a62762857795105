"""Test helper: transforms a test wants components to know, published as TF messages.

Components read TF only through their own listeners on /tf and /tf_static, so a test
records transforms here (``set_transform``, the TfBuffer call it used to make) and
``feed(bus)`` publishes them after the components have subscribed. Feeding twice is
harmless: a transform re-sent at the same stamp replaces itself.
"""

from __future__ import annotations

from openral_cfg.contracts.messages import TFMessage, TransformStamped
from openral_cfg.runtime.bus import Bus
from openral_cfg.runtime.tf import TfBuffer


class TfScript(TfBuffer):
    """A TfBuffer (the test can look up what it set) that remembers what to publish."""

    def __init__(self, history_s: float = 10.0, tolerance_s: float = 0.05) -> None:
        super().__init__(history_s, tolerance_s)
        self.entries: list[tuple[TransformStamped, bool]] = []

    def set_transform(self, ts: TransformStamped, static: bool = False) -> None:
        super().set_transform(ts, static)
        self.entries.append((ts, static))

    def feed(self, bus: Bus) -> None:
        for ts, static in self.entries:
            bus.publish("/tf_static" if static else "/tf",
                        TFMessage(stamp=ts.stamp, transforms=(ts,)))


class BusTf:
    """``set_transform`` that publishes at once, for components already listening."""

    def __init__(self, bus: Bus) -> None:
        self.bus = bus

    def set_transform(self, ts: TransformStamped, static: bool = False) -> None:
        self.bus.publish("/tf_static" if static else "/tf",
                         TFMessage(stamp=ts.stamp, transforms=(ts,)))
