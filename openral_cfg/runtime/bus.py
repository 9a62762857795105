"""In-process topics: publish/subscribe with per-subscriber queues and a latest value.

Components never call the bus directly: they reach it through the typed ports the plan
gives them (``runtime/ports.py``). The bus itself only moves messages.

``/tf_static`` is transient local, as in ROS 2: every message on it is kept and handed to
a subscriber that joins later (a fixed transform is published once).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import Any, Protocol

from openral_cfg import topics as T

QUEUE_DEPTH = 32  # bounded like a ROS QoS depth; oldest messages drop first
TRANSIENT_LOCAL = frozenset({T.TF_STATIC})
LATCH_DEPTH = 64  # /tf_static messages kept for late joiners (one per broadcaster in ROS)


class Subscription:
    """A queue of one subscriber, or (``callback``) a handler run at publish time, which
    is how a TF listener keeps its buffer as current as a shared one would be."""

    def __init__(self, topic: str, owner: str,
                 callback: Callable[[Any], None] | None = None) -> None:
        self.topic = topic
        self.owner = owner
        self._callback = callback
        self._queue: deque[Any] = deque(maxlen=QUEUE_DEPTH)

    def _push(self, msg: Any) -> None:
        if self._callback is not None:
            self._callback(msg)
        else:
            self._queue.append(msg)

    def drain(self) -> list[Any]:
        """All messages received since the last drain, oldest first."""
        out = list(self._queue)
        self._queue.clear()
        return out


class MessageBus(Protocol):
    """What ports, components and the runners need of a bus: this module's in-process
    ``Bus`` and the DDS ``transport.dds_bus.DdsBus`` both implement it."""

    def subscribe(self, topic: str, owner: str,
                  callback: Callable[[Any], None] | None = None) -> Subscription: ...

    def publish(self, topic: str, msg: Any) -> None: ...

    def latest(self, topic: str) -> Any | None: ...

    def count(self, topic: str) -> int: ...

    def has_subscribers(self, topic: str) -> bool: ...

    def add_tap(self, tap: Callable[[str, Any], None]) -> None: ...


class PublishedLog:
    """The bookkeeping both buses share: each topic's latest message and count, and the
    taps that observe every publish."""

    def __init__(self) -> None:
        self._latest: dict[str, Any] = {}
        self._counts: dict[str, int] = {}
        self._taps: list[Callable[[str, Any], None]] = []

    def _published(self, topic: str, msg: Any) -> None:
        self._latest[topic] = msg
        self._counts[topic] = self._counts.get(topic, 0) + 1
        for tap in self._taps:
            tap(topic, msg)

    def latest(self, topic: str) -> Any | None:
        return self._latest.get(topic)

    def count(self, topic: str) -> int:
        return self._counts.get(topic, 0)

    def add_tap(self, tap: Callable[[str, Any], None]) -> None:
        """Observe every message (recording, determinism checks); taps must not publish.
        A tap is not a subscriber: it never makes a publisher render a topic."""
        self._taps.append(tap)


class Bus(PublishedLog):
    """The in-process bus (the default transport, deterministic)."""

    def __init__(self) -> None:
        super().__init__()
        self._subs: dict[str, list[Subscription]] = {}
        self._latched: dict[str, deque[Any]] = {}

    def subscribe(self, topic: str, owner: str,
                  callback: Callable[[Any], None] | None = None) -> Subscription:
        sub = Subscription(topic, owner, callback)
        self._subs.setdefault(topic, []).append(sub)
        for msg in self._latched.get(topic, ()):
            sub._push(msg)
        return sub

    def publish(self, topic: str, msg: Any) -> None:
        if topic in TRANSIENT_LOCAL:
            self._latched.setdefault(topic, deque(maxlen=LATCH_DEPTH)).append(msg)
        # Latest and count first, then subscribers, then taps: the order the bus always had.
        self._latest[topic] = msg
        self._counts[topic] = self._counts.get(topic, 0) + 1
        for sub in self._subs.get(topic, ()):
            sub._push(msg)
        for tap in self._taps:
            tap(topic, msg)

    def has_subscribers(self, topic: str) -> bool:
        return bool(self._subs.get(topic))
