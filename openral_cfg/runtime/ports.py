"""Typed ports: the only way a component reaches the bus.

A component's ``Ports`` is built from its own plan node: it can open a publisher only on
a topic the node ``publishes`` and subscribe only to a topic the node ``subscribes``
(anything else raises ``PortError`` with OR506 / OR507, at construction or start, where
components open their ports). A publisher also refuses a message whose ROS 2 wire type
is not the topic's declared type. Every port opened is recorded (``opened``), so a test
can compare what each component really does with what the plan says.

TF is a topic like any other: ``tf_listener()`` subscribes to ``/tf`` and ``/tf_static``
into the component's own ``TfBuffer``; ``tf_broadcaster(static)`` publishes on one of
them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from openral_cfg.compiler.plan import ComponentNode
from openral_cfg.contracts.messages import WIRE_TYPE, TFMessage
from openral_cfg.runtime.bus import MessageBus, Subscription
from openral_cfg.runtime.tf import TfBuffer
from openral_cfg.topics import TF, TF_STATIC


class PortError(RuntimeError):
    """A component used a topic its plan node does not give it."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(message)
        self.code = code


@dataclass
class Opened:
    publishes: set[str] = field(default_factory=set)
    subscribes: set[str] = field(default_factory=set)


class Publisher:
    def __init__(self, bus: MessageBus, topic: str, msg_type: str | None, owner: str) -> None:
        self._bus = bus
        self.topic = topic
        self.msg_type = msg_type
        self.owner = owner

    def publish(self, msg: Any) -> None:
        if self.msg_type is not None and WIRE_TYPE.get(type(msg)) != self.msg_type:
            raise PortError("OR506", f"{self.owner} published a {type(msg).__name__} on "
                            f"{self.topic}, which carries {self.msg_type}")
        self._bus.publish(self.topic, msg)


class TfListener:
    """The component's own TF buffer, fed from /tf and /tf_static as messages arrive."""

    def __init__(self, ports: Ports, history_s: float = 10.0, tolerance_s: float = 0.05
                 ) -> None:
        self.buffer = TfBuffer(history_s=history_s, tolerance_s=tolerance_s)
        ports.subscribe(TF, callback=self._dynamic)
        ports.subscribe(TF_STATIC, callback=self._static)

    def _dynamic(self, msg: TFMessage) -> None:
        for ts in msg.transforms:
            self.buffer.set_transform(ts)

    def _static(self, msg: TFMessage) -> None:
        for ts in msg.transforms:
            self.buffer.set_transform(ts, static=True)

    def lookup(self, target: str, source: str, stamp: float) -> Any:
        return self.buffer.lookup(target, source, stamp)

    def can_transform(self, target: str, source: str, stamp: float) -> bool:
        return self.buffer.can_transform(target, source, stamp)


class Ports:
    def __init__(self, bus: MessageBus, node: ComponentNode,
                 types: Mapping[str, str] | None = None) -> None:
        self._bus = bus
        self.node = node
        self.owner = node.name
        self._types = dict(types or {})
        self.opened = Opened()

    def publisher(self, topic: str) -> Publisher:
        if topic not in self.node.publishes:
            raise PortError("OR506", f"{self.owner} opened a publisher on {topic}, which its "
                            f"plan node does not publish (it publishes: "
                            f"{', '.join(self.node.publishes) or 'nothing'})")
        self.opened.publishes.add(topic)
        return Publisher(self._bus, topic, self._types.get(topic), self.owner)

    def subscribe(self, topic: str, callback: Any = None) -> Subscription:
        if topic not in self.node.subscribes:
            raise PortError("OR507", f"{self.owner} subscribed to {topic}, which its plan "
                            f"node does not subscribe to (it subscribes to: "
                            f"{', '.join(self.node.subscribes) or 'nothing'})")
        self.opened.subscribes.add(topic)
        return self._bus.subscribe(topic, self.owner, callback)

    def has_subscribers(self, topic: str) -> bool:
        """Whether anyone reads ``topic`` (a renderer skips frames nobody reads)."""
        return self._bus.has_subscribers(topic)

    def tf_listener(self, history_s: float = 10.0, tolerance_s: float = 0.05) -> TfListener:
        return TfListener(self, history_s, tolerance_s)

    def tf_broadcaster(self, static: bool = False) -> Publisher:
        return self.publisher(TF_STATIC if static else TF)
