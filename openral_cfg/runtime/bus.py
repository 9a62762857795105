"""In-process topics: publish/subscribe with per-subscriber queues and a latest value."""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import Any

QUEUE_DEPTH = 32  # bounded like a ROS QoS depth; oldest messages drop first


class Subscription:
    def __init__(self, topic: str, owner: str) -> None:
        self.topic = topic
        self.owner = owner
        self._queue: deque[Any] = deque(maxlen=QUEUE_DEPTH)

    def _push(self, msg: Any) -> None:
        self._queue.append(msg)

    def drain(self) -> list[Any]:
        """All messages received since the last drain, oldest first."""
        out = list(self._queue)
        self._queue.clear()
        return out


class Bus:
    def __init__(self) -> None:
        self._subs: dict[str, list[Subscription]] = {}
        self._latest: dict[str, Any] = {}
        self._counts: dict[str, int] = {}
        self._taps: list[Callable[[str, Any], None]] = []

    def subscribe(self, topic: str, owner: str) -> Subscription:
        sub = Subscription(topic, owner)
        self._subs.setdefault(topic, []).append(sub)
        return sub

    def publish(self, topic: str, msg: Any) -> None:
        self._latest[topic] = msg
        self._counts[topic] = self._counts.get(topic, 0) + 1
        for sub in self._subs.get(topic, ()):
            sub._push(msg)
        for tap in self._taps:
            tap(topic, msg)

    def latest(self, topic: str) -> Any | None:
        return self._latest.get(topic)

    def count(self, topic: str) -> int:
        return self._counts.get(topic, 0)

    def has_subscribers(self, topic: str) -> bool:
        return bool(self._subs.get(topic))

    def add_tap(self, tap: Callable[[str, Any], None]) -> None:
        """Observe every message (recording, determinism checks); taps must not publish."""
        self._taps.append(tap)
