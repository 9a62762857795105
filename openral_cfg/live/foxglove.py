"""``openral run ... --foxglove [HOST:]PORT``: the in-process run, live, to Foxglove.

A Foxglove WebSocket server (the ``foxglove-sdk`` package: ``foxglove.start_server``, one
channel per topic with its ``ros2msg`` schema and ``cdr`` messages) fed by a bus tap. What
it streams is exactly what ``--record`` writes into a bag, converted by the same code
(``runtime.record.RosStream``: every plan topic in its declared ROS 2 type, ``/clock``,
CameraInfo, the voxel / object / detection markers), so a layout made for the bag
(``docs/foxglove/openral-run.json``) opens the live view too. Sim time goes out with the
``time`` capability (the protocol's Time message, once per base tick), and every message's
log time is the sim time of the tick that published it, as in the bag.

The run never waits for a viewer:
- the tap, inside ``Bus.publish``, only checks whether any client subscribed to the topic
  (or to a marker made from it) and queues a reference; bus messages are immutable once
  published (the octree's live tree is snapshotted first, as the recorder does);
- a worker thread converts, serialises and hands the bytes to the SDK, whose own threads
  send them; the queue is bounded and drops its oldest entry when full, and the SDK drops
  a slow client's oldest data (``message_backlog_size``), never blocking a caller;
- nothing is converted for a topic nobody subscribed to, so with no client the run does
  almost nothing more than without ``--foxglove``.
Because the worker only reads, the in-process run's results are those of a run without
``--foxglove`` (``tests/sim/test_foxglove.py`` compares the reports).

``/tf_static`` is transient local on the bus; the WebSocket has no latching, so each new
subscription to it gets the static transforms sent so far again (a viewer that connects
mid-run still sees the camera frames).

The server listens on 127.0.0.1 unless the user names another interface; it has no
authentication, so anyone who can reach the port can watch the run (not steer it: the
server advertises no client-publish, parameter or service capability).
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import foxglove
from foxglove import Channel, Schema, StatusLevel
from foxglove.websocket import Capability

from openral_cfg import msgs
from openral_cfg.compiler.plan import RuntimePlan
from openral_cfg.msgs import convert as cv
from openral_cfg.runtime import messages as m
from openral_cfg.runtime import wire
from openral_cfg.runtime.bus import LATCH_DEPTH
from openral_cfg.runtime.record import CLOCK, RosStream, select_topics

INBOX_MAX = 512  # queued bus messages; beyond this the oldest is dropped (never blocks)
FLUSH_S = 2.0  # at the end, how long the worker may take to send what is still queued
# Per client, data messages the SDK buffers before dropping the oldest (its default 1024
# would be ~250 MB of camera frames for a stalled viewer).
CLIENT_BACKLOG = 256
_REPLAY_STATIC = "__replay_tf_static__"
_REPLAY_STATUS = "__replay_status__"
_TF = ("/tf", "/tf_static")


class LiveViewError(RuntimeError):
    """The server could not start (OR511): the address is taken, or not this host's."""


@dataclass
class LiveStats:
    """What the live view did, for one line on stderr (never in the report)."""

    url: str
    sent: Counter[str] = field(default_factory=Counter)
    dropped: int = 0
    subscriptions: int = 0  # subscriptions made over the whole run
    errors: int = 0
    first_error: str = ""

    def error(self, text: str) -> None:
        self.errors += 1
        self.first_error = self.first_error or text

    def summary(self) -> str:
        total = sum(self.sent.values())
        line = (f"live view {self.url}: {total} message{'s' * (total != 1)} sent on "
                f"{len(self.sent)} topic{'s' * (len(self.sent) != 1)}, "
                f"{self.subscriptions} subscription{'s' * (self.subscriptions != 1)}")
        if self.dropped:
            line += f", {self.dropped} queued message(s) dropped (the viewer fell behind)"
        if self.errors:
            line += f"; {self.errors} conversion error(s), first: {self.first_error}"
        return line


class _Listener:
    """Server callbacks (run on the SDK's threads): count subscriptions, and ask the
    worker to resend what is not latched otherwise (the static transforms, an E-stop's
    status) to a new subscriber."""

    def __init__(self, view: LiveView) -> None:
        self._view = view

    def on_subscribe(self, client: Any, channel: Any) -> None:
        self._view._subscribed(channel.topic, +1, client.id)

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        self._view._subscribed(channel.topic, -1, client.id)


class LiveView:
    """The bus tap of ``--foxglove``; ``tick(t)`` after each base tick, ``close()`` once."""

    def __init__(self, plan: RuntimePlan, host: str, port: int,
                 clock: Callable[[], float]) -> None:
        from openral_cfg.live.address import url

        self._clock = clock  # () -> sim time of the tick being run
        self._stream = RosStream(plan, select_topics(plan))
        self.stats = LiveStats(url=url(host, port))
        self._ctx = foxglove.Context()
        try:
            self._server = foxglove.start_server(
                name=f"openral run: {plan.robot.name}", host=host, port=port,
                capabilities=[Capability.Time], server_listener=_Listener(self),
                message_backlog_size=CLIENT_BACKLOG, context=self._ctx)
        except RuntimeError as exc:  # FoxgloveError: bind failed, unknown host
            raise LiveViewError(f"cannot serve {self.stats.url}: {exc}") from None
        self._channels: dict[str, Channel] = {}
        # Per bus topic, the channels a message on it feeds (its own and its markers'),
        # filled by the worker once the channels exist; until then the tap skips.
        self._feeds: dict[str, tuple[Channel, ...]] = {}
        self._active = 0  # current subscriptions, all channels
        self._lock = threading.Lock()  # for _active (the SDK calls back on its threads)
        self._static: deque[Any] = deque(maxlen=LATCH_DEPTH)  # for late subscribers
        self._inbox: deque[tuple[str, Any, float]] = deque(maxlen=INBOX_MAX)
        self._wake = threading.Event()
        self._closing = False
        self._flush_until = 0.0
        self._estop_seen = False  # the tap queued the first E-stop status
        self._estop_text: str | None = None  # what the server status says (worker)
        self._clients: set[int] = set()
        self._worker = threading.Thread(target=self._work, name="openral-foxglove",
                                        daemon=True)
        self._worker.start()

    # -- the run's thread -------------------------------------------------------------
    def __call__(self, topic: str, msg: Any) -> None:
        """Bus tap: runs synchronously inside ``publish``; only hands the message on."""
        if topic == "/tf_static":
            self._static.append(msg)  # kept even with no viewer (a later one needs it)
        elif topic == "/tf":
            if not self._active:
                return
        elif self._first_estop(msg):
            self._estop_seen = True  # queued even with no viewer: a later one is told
        elif not any(ch.has_sinks() for ch in self._feeds.get(topic, ())):
            return
        if isinstance(msg, m.OctreeHandle):  # the tree is live: snapshot it now
            msg = replace(msg, tree=wire.octree_snapshot(msg.tree))
        self._push((topic, msg, float(self._clock())))

    def _first_estop(self, msg: Any) -> bool:
        # The E-stop goes to Foxglove's problems list even if no panel shows the status.
        return isinstance(msg, m.KernelStatus) and msg.state in ("estop", "refused") \
            and not self._estop_seen

    def tick(self, t: float) -> None:
        """After each base tick: the sim clock (Time message and /clock)."""
        if self._active:
            self._push((CLOCK, None, t))

    def _push(self, item: tuple[str, Any, float]) -> None:
        if len(self._inbox) == INBOX_MAX:
            self.stats.dropped += 1
        self._inbox.append(item)
        self._wake.set()

    def close(self) -> LiveStats:
        """Send what is queued (at most FLUSH_S), then stop the server."""
        if not self._closing:
            self._flush_until = time.monotonic() + FLUSH_S
            self._closing = True
            self._wake.set()
            self._worker.join(timeout=FLUSH_S + 1.0)
            self._server.stop()
            for ch in self._channels.values():
                ch.close()
        return self.stats

    # -- the SDK's threads ------------------------------------------------------------
    def _subscribed(self, topic: str, delta: int, client: int) -> None:
        with self._lock:
            self._active = max(self._active + delta, 0)
            first = delta > 0 and client not in self._clients
            if delta > 0:
                self.stats.subscriptions += 1
                self._clients.add(client)
        if first:
            self._push((_REPLAY_STATUS, None, 0.0))
        if delta > 0 and topic == "/tf_static":
            self._push((_REPLAY_STATIC, None, 0.0))

    # -- the worker thread ------------------------------------------------------------
    def _work(self) -> None:
        try:
            self._advertise()
        except Exception as exc:  # a schema the SDK refused: the run goes on without us
            self.stats.error(f"{type(exc).__name__}: {exc}")
            return
        while True:
            self._wake.clear()
            while self._inbox:
                if self._closing and time.monotonic() > self._flush_until:
                    self.stats.dropped += len(self._inbox)  # the run is over: stop here
                    return
                self._handle(*self._inbox.popleft())
            if self._closing:
                return
            self._wake.wait(0.1)

    def _advertise(self) -> None:
        """One channel per output topic, with its full ``ros2msg`` schema (the text
        rosbag2 writes into MCAP). Built here, while the run builds, not in its thread."""
        for topic, (msg_type, _qos) in self._stream.outputs().items():
            self._channels[topic] = Channel(
                topic, schema=Schema(name=msg_type, encoding="ros2msg",
                                     data=msgs.msgdef(msg_type).encode()),
                message_encoding="cdr", context=self._ctx)
        self._feeds = {t: tuple(self._channels[o] for o in (t, *self._stream.derived(t))
                                if o in self._channels) for t in self._channels}

    def _wanted(self, topic: str) -> bool:
        ch = self._channels.get(topic)
        return ch is not None and ch.has_sinks()

    def _handle(self, topic: str, msg: Any, now: float) -> None:
        try:
            if topic == _REPLAY_STATIC:
                # The subscription is live once the callback returned; these go to every
                # /tf_static subscriber (a repeat of a static transform is harmless).
                for static in list(self._static):
                    self._send(self._stream.convert("/tf_static", static, static.stamp,
                                                    self._wanted), static.stamp)
                return
            if topic == _REPLAY_STATUS:
                self._publish_status()
                return
            if topic == CLOCK:
                self._server.broadcast_time(cv.time_ns(now))
            self._send(self._stream.convert(topic, msg, now, self._wanted), now)
            if isinstance(msg, m.KernelStatus):
                self._kernel_status(msg)
        except Exception as exc:  # never into the run: count it, say it at the end
            self.stats.error(f"{topic}: {type(exc).__name__}: {exc}")

    def _send(self, outputs: Any, now: float) -> None:
        for out_topic, msg_type, ros, _qos in outputs:
            self._channels[out_topic].log(msgs.serialize(ros, msg_type),
                                          log_time=cv.time_ns(now))
            self.stats.sent[out_topic] += 1

    def _kernel_status(self, status: m.KernelStatus) -> None:
        """An E-stop or refusal also shows in Foxglove's problems list (the protocol's
        status message) with the kernel's own words: at once, and to each client that
        connects later (the protocol does not latch it)."""
        if status.state in ("estop", "refused") and self._estop_text is None:
            self._estop_text = (f"safety kernel {status.state} at step {status.step} "
                                f"(t = {status.stamp:.2f} s): {status.kind}; {status.detail}")
            self._publish_status()

    def _publish_status(self) -> None:
        if self._estop_text is not None:
            with contextlib.suppress(Exception):
                self._server.publish_status(self._estop_text, StatusLevel.Error,
                                            id="openral-kernel")
